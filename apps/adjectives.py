"""``touchstack run adjectives``: seed 001 on the rig — haptic adjectives from a BioTac-equipped parallel gripper.

Over the bus against the emulated lab (rig ``biotac-explore``: two BioTacs, an MX-28 jaw served as a
``dynamixel-gripper``, the gripper on a Panda): every object of ``emulators/assets/objects/haptic_materials.toml`` is
placed between the fingers with a small random offset and turn (the seed's repositionings), and the EP controller
(``control.exploration``) runs the centring step, Tap, Squeeze, Hold, Slow Slide and Fast Slide. Then, per adjective,
the seed's object-wise split (eq. 1) holds objects out; the static features (§5.1; electrode PCAs fitted on the
training trials) and the dynamic HMM features (§5.2; HMMs on the training positives) are computed, the four
classifiers (static, dynamic, combined, MKL) trained with every hyperparameter by object-wise CV inside the training
objects, and scored on the held-out objects. The report (``--out``): report.md with P/R/F1 tables per adjective and
means beside the seed's Table 8, the PCA plot of the objects in the static feature space (Fig. 8, fig8_static_pca.png),
the trials' static features in the PHAC-2 key layout (features.npz; its dynamic block is empty, since the HMM
features depend on each adjective's training split) and the raw trials (recordings.npz; ``--from-recordings`` reruns the learning on them without the rig).

Default: 2 trials per object, a 3 s Hold and a small HMM grid (a few minutes on 2 cores); ``--full`` is the seed's
protocol (10 trials per object, the 10 s Hold, the HMM grid of Table 6).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .results import jsonable

if TYPE_CHECKING:  # heavy modules (zenoh, sklearn, hmmlearn, matplotlib) load when the app runs
    from .adjective_trial import ExploreRecording

RIG = "biotac-explore"
OBJECT_FILE = "haptic_materials.toml"
#: the jaw: servo angle 0 (raw 2048) fully open at 0.10 m, 2 rad closed; grip force = torque / 0.05 m (both jaws
#: on 0.025 m/rad); the emulator's biotac-explore rig is built to these numbers
JAW_OPTIONS: dict[str, Any] = {"type": "dynamixel-gripper", "jaw_id": 1, "open_position_rad": 0.0,
                               "closed_position_rad": 2.0, "max_opening_m": 0.10, "max_velocity_m_s": 0.1,
                               "effort_lever_m": 0.05, "max_effort_n": 40.0, "stream_rate_hz": 100.0}
#: world x of BioTac 0's finger from the gripper centre on this rig (jaw_l closes along +x from the -x side)
FINGER0_WORLD_X = -1.0
PLACEMENT_OFFSET_M = 0.006  # the seed's "small random perturbation in pose"
PLACEMENT_YAW_RAD = 0.05
SMALL_HMM_GRID = {"h": (3, 5), "m": (10, 20), "s": (4, 6)}


@dataclass
class Trial:
    obj: str
    index: int
    labels: tuple[str, ...]
    offset_m: float
    rec: "ExploreRecording"

    @property
    def ok(self) -> bool:
        return not self.rec.failures


def haptic_objects() -> dict[str, list[str]]:
    """name -> adjective labels of the objects in haptic_materials.toml."""
    import tomllib

    from touchstack.emulators.objects import OBJECT_DIR

    raw = tomllib.loads((OBJECT_DIR / OBJECT_FILE).read_text())
    return {n: list(t.get("labels", [])) for n, t in raw.items()}


def usable_adjectives(objects: dict[str, list[str]]) -> list[str]:
    """Adjectives the nested object-wise evaluation can score: at least two positive objects (one held out, the
    other's trials split by the inner CV) and three negative ones (one held out, two left for the inner CV's rule)."""
    names = sorted({a for labels in objects.values() for a in labels})
    return [a for a in names if 2 <= sum(a in v for v in objects.values()) <= len(objects) - 3]


def save_recordings(path: Path, trials: list[Trial]) -> None:
    """The raw trials (BioTac counts, states, aperture, height) so learning can be rerun without the rig."""
    arrays: dict[str, Any] = {}
    meta = []
    for i, t in enumerate(trials):
        r = t.rec
        arrays.update({f"t{i}__t_s": r.t_s, f"t{i}__frames": r.frames, f"t{i}__state": r.state.astype(str),
                       f"t{i}__aperture_m": r.aperture_m, f"t{i}__height_m": r.height_m})
        meta.append({"obj": t.obj, "index": t.index, "labels": list(t.labels), "offset_m": t.offset_m,
                     "n_precontact": r.n_precontact, "centre_tries": r.centre_tries, "centred": r.centred,
                     "squeeze_depth_m": r.squeeze_depth_m, "failures": r.failures, "sim_s": r.sim_s,
                     "bt_clock_ratio": r.bt_clock_ratio})
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(path, **arrays)


def load_recordings(path: Path) -> list[Trial]:
    from .adjective_trial import ExploreRecording

    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        out = []
        for i, m in enumerate(meta):
            rec = ExploreRecording(z[f"t{i}__t_s"], z[f"t{i}__frames"], z[f"t{i}__state"], z[f"t{i}__aperture_m"],
                                   z[f"t{i}__height_m"], int(m["n_precontact"]), int(m["centre_tries"]),
                                   bool(m["centred"]), float(m["squeeze_depth_m"]), list(m["failures"]),
                                   float(m["sim_s"]), float(m["bt_clock_ratio"]))
            out.append(Trial(m["obj"], int(m["index"]), tuple(m["labels"]), float(m["offset_m"]), rec))
    return out


# ---------------------------------------------------------------- recording

def record(args: argparse.Namespace, objects: dict[str, list[str]]) -> tuple[list[Trial], dict[str, Any]]:
    from tqdm import tqdm

    from touchstack.control.exploration import ExploreConfig

    from .adjective_trial import BioTacStream, run_exploration
    from .gripper_client import ForceSource, GripperClient
    from .lab import EmulatedLab

    rng = np.random.default_rng(args.seed)
    cfg = ExploreConfig(hold_s=args.hold_s, slide_m=args.slide_m)
    plan = [(o, k) for k in range(args.trials_per_object) for o in objects]
    trials: list[Trial] = []
    info: dict[str, Any] = {}
    with EmulatedLab(RIG, seed=args.seed, fast=not args.realtime, device_options={"dxl": dict(JAW_OPTIONS)}) as lab:
        assert lab.session is not None
        client = GripperClient(lab.session, lab.rig, "dxl", ForceSource(kind="effort"))
        stream = BioTacStream(lab.session, lab.rig, "biotac")
        bar = tqdm(total=len(plan), unit="trial", desc="adjectives")
        try:
            client.wait_update(10.0)
            for obj, k in plan:
                # as an experimenter would: a trial the controller gave up on is re-placed and run again
                for attempt in range(1 + args.retries):
                    client.call("position", cfg.open_m)
                    client.wait_until(lambda s: s.position_m >= cfg.open_m - 0.002, 30.0)
                    off = float(rng.uniform(-PLACEMENT_OFFSET_M, PLACEMENT_OFFSET_M))
                    lab.scene("place", object=obj, instance=k, offset_m=[off, 0.0],
                              yaw_rad=float(rng.uniform(-PLACEMENT_YAW_RAD, PLACEMENT_YAW_RAD)))
                    rec = run_exploration(client, stream, lab, cfg, FINGER0_WORLD_X)
                    if not rec.failures:
                        break
                    info.setdefault("repeated_trials", []).append({"object": obj, "index": k, "attempt": attempt,
                                                                   "failures": list(rec.failures)})
                trials.append(Trial(obj, k, tuple(objects[obj]), off, rec))
                bar.update(1)
                bar.set_postfix_str(f"{obj} #{k}" + (" FAILED" if rec.failures else ""))
        finally:
            bar.close()
            info["stream_gaps"] = {"biotac": stream.gaps.summary(), "dxl": client.gaps.summary()}
            info["command_rtt_ms_median"] = 1e3 * float(np.median(client.command_rtt_s)) if client.command_rtt_s \
                else None
            stream.close()
            client.close()
    return trials, info


# ---------------------------------------------------------------- features, training, evaluation

def _recordings(trials: list[Trial]) -> tuple[list[Any], list[dict[str, slice]]]:
    from touchstack.perception import haptic_static as hs

    from .adjective_trial import to_trial_recording

    recs = [to_trial_recording(t.rec, {"object": t.obj, "trial": str(t.index)}) for t in trials]
    segs = [hs.segment_by_state(r.state, hs.PHAC2_PHASES) for r in recs]
    return recs, segs


def evaluate_adjectives(trials: list[Trial], adjectives: list[str], seed: int, hmm_grid: dict[str, Any],
                        repeats: int, progress: Any = None) -> dict[str, Any]:
    """Per adjective and repeat: the seed's object-wise split, features fitted on the training side only, the four
    classifiers trained by object-wise CV inside it, scored on the held-out objects."""
    from touchstack.perception import adjectives as adj
    from touchstack.perception import haptic_static as hs
    from touchstack.perception.haptic_dynamic import DynamicFeatureModel

    recs, segs = _recordings(trials)
    names = sorted({t.obj for t in trials})
    obj_ids = np.array([names.index(t.obj) for t in trials])
    trial_names = np.array([f"{t.obj}_{t.index:02d}" for t in trials])
    runs = []
    for r in range(repeats):
        rng = np.random.default_rng([seed, r])
        per: dict[str, Any] = {}
        hyper: dict[str, Any] = {}
        for a in adjectives:
            y = np.array([int(a in t.labels) for t in trials])
            tr, te = adj.seed_split(y, obj_ids, rng)
            itr, ite = np.flatnonzero(tr), np.flatnonzero(te)
            ex = hs.StaticFeatureExtractor(hs.PHAC2_PHASES).fit([recs[i] for i in itr], [segs[i] for i in itr])
            static = ex.transform(recs, segs)
            dyn_model = DynamicFeatureModel(hs.PHAC2_PHASES, grid=hmm_grid, seed=seed)
            dyn_model.fit([recs[i] for i in itr], [segs[i] for i in itr], {a: y[itr]}, obj_ids[itr])
            dynamic = dyn_model.transform(a, recs, segs)
            data = adj.AdjectiveData(static, dynamic, y.astype(np.int64), obj_ids.astype(np.int64), trial_names)
            model = adj.train_adjective(a, data.subset(tr), adj.TrainConfig(seed=seed))
            res = adj.evaluate({a: model}, {a: data.subset(te)})
            per[a] = res["per_adjective"][a]
            per[a]["test_objects"] = sorted({names[i] for i in obj_ids[ite]})
            hyper[a] = {k: m.hyperparameters() for k, m in model.models.items()}
            if progress is not None:
                progress.update(1)
        runs.append({"per_adjective": per, "means": adj.mean_scores(per), "hyperparameters": hyper})
    kinds = list(runs[0]["means"])
    means = {k: {m: float(np.mean([rr["means"][k][m] for rr in runs])) for m in ("precision", "recall", "f1")}
             for k in kinds}
    return {"means": means, "repeats": runs}


def static_object_pca(trials: list[Trial]) -> dict[str, Any]:
    """Fig. 8: static features of every trial (PCAs fitted on all), standardised, averaged per object, first two
    principal components of the object means."""
    from touchstack.perception import adjectives as adj
    from touchstack.perception import haptic_static as hs

    recs, segs = _recordings(trials)
    x = hs.StaticFeatureExtractor(hs.PHAC2_PHASES).fit(recs, segs).transform(recs, segs)
    z = adj.Scaler.fit(x, True)(x)
    names = sorted({t.obj for t in trials})
    means = np.stack([z[[t.obj == n for t in trials]].mean(axis=0) for n in names])
    c = means - means.mean(axis=0)
    _, s, vt = np.linalg.svd(c, full_matrices=False)
    pcs = c @ vt[:2].T
    evr = (s ** 2 / max(float((s ** 2).sum()), 1e-300))[:2]
    return {"objects": names, "pc": pcs.tolist(), "explained_variance_ratio": evr.tolist(), "static": x}


def plot_pca(pca: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pc = np.asarray(pca["pc"])
    evr = pca["explained_variance_ratio"]
    fig, ax = plt.subplots(figsize=(6.5, 5.0))
    ax.scatter(pc[:, 1], pc[:, 0], s=30)
    for (y0, x0), n in zip(pc, pca["objects"]):
        ax.annotate(n.replace("_", " "), (x0, y0), textcoords="offset points", xytext=(4, 3), fontsize=8)
    ax.set_xlabel(f"2nd component, {100 * evr[1]:.1f}%")
    ax.set_ylabel(f"1st component, {100 * evr[0]:.1f}%")
    ax.set_title("Objects in the static feature space (rig recordings; cf. seed 001 Fig. 8)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------- report

def _fmt(v: float) -> str:
    return f"{v:.2f}"


def write_report(res: dict[str, Any], trials: list[Trial], objects: dict[str, list[str]], out: Path,
                 args: argparse.Namespace) -> None:
    from touchstack.perception.adjectives import KINDS, seed_reference

    ref = seed_reference()["table8"]
    how = (f"learning on the recordings {args.from_recordings} (recorded by an earlier run), --seed {args.seed} "
           f"--repeats {args.repeats}" if args.from_recordings else
           f"`touchstack run adjectives --seed {args.seed} --trials-per-object {args.trials_per_object} "
           f"--hold-s {args.hold_s:g} --slide-m {args.slide_m:g} --repeats {args.repeats}`")
    repeated = "; ".join(f"{r['object']} #{r['index']}: {r['failures']}" for r in res["bus"].get("repeated_trials", []))
    L = ["# Haptic adjectives on the rig (seed 001)", "", how + "  ", f"rig `{RIG}`, {len(objects)} objects, "
         f"{len(trials)} trials ({sum(not t.ok for t in trials)} with controller failures), "
         f"{res['sim_s']:.0f} s of device time in {res['wall_s']:.0f} s wall "
         f"(recording {res['record_wall_s']:.0f} s, learning {res['learn_wall_s']:.0f} s).", "",
         "Evaluation: per adjective, the seed's object-wise split (eq. 1: ceil(10 %) of the positive and of the "
         f"negative objects held out), {args.repeats} repeat(s); static-feature PCAs and the HMMs are fitted on the "
         "training objects only; every classifier hyperparameter by object-wise CV inside them.", "",
         "## Means over the adjectives (cf. Table 8)", "",
         "| classifier | precision | recall | F1 | seed P | seed R | seed F1 |", "|---|---|---|---|---|---|---|"]
    for k in KINDS:
        m, s = res["means"][k], ref[k]
        L.append(f"| {k} | {_fmt(m['precision'])} | {_fmt(m['recall'])} | {_fmt(m['f1'])} | "
                 f"{_fmt(s['precision'])} | {_fmt(s['recall'])} | {_fmt(s['f1'])} |")
    L += ["", "Seed figures are for 60 real objects and 600 trials; ours for the emulated objects below, so they "
          "compare the pipeline, not the numbers.", "", "## Per adjective (P/R/F1 on the held-out objects, mean over repeats)", "",
          "| adjective | positive objects | " + " | ".join(f"{k} P/R/F1" for k in KINDS) + " |",
          "|---|---|" + "---|" * len(KINDS)]
    for a in res["adjectives"]:
        pos = sum(a in v for v in objects.values())
        cells = []
        for k in KINDS:
            vals = [np.mean([r["per_adjective"][a][k][m] for r in res["repeats"]]) for m in ("precision", "recall",
                                                                                               "f1")]
            cells.append("/".join(_fmt(v) for v in vals))
        L.append(f"| {a} | {pos} | " + " | ".join(cells) + " |")
    L += ["", "## Objects and trials", "",
          "| object | labels | trials | centring tries (mean) | squeeze depth mm (mean) | failures |",
          "|---|---|---|---|---|---|"]
    for o, labels in objects.items():
        ts = [t for t in trials if t.obj == o]
        if not ts:
            continue
        fails = sorted({f for t in ts for f in t.rec.failures})
        L.append(f"| {o} | {', '.join(labels)} | {len(ts)} | {np.mean([t.rec.centre_tries for t in ts]):.1f} | "
                 f"{1e3 * np.mean([t.rec.squeeze_depth_m for t in ts]):.2f} | {'; '.join(fails) or '-'} |")
    L += ["", "## Static feature space (Fig. 8)", "", "![objects in the static feature space](fig8_static_pca.png)",
          "", f"First two principal components of the per-object mean static features: "
          f"{100 * res['pca']['explained_variance_ratio'][0]:.1f} % and "
          f"{100 * res['pca']['explained_variance_ratio'][1]:.1f} % of the variance.", "",
          "## Timing and bus", "",
          f"- BioTac driver clock per second of servo (physics) time, median over trials: "
          f"{res['bt_clock_ratio_median']:.2f} (below 1: the host did not keep up with the rig; the trials are timed "
          "and resampled on the servo's clock, see apps/adjective_trial.py)",
          f"- command round trip (median): {res['bus'].get('command_rtt_ms_median') or float('nan'):.1f} ms",
          f"- stream gaps: {json.dumps(res['bus'].get('stream_gaps'))}",
          f"- trials run again after a controller failure (--retries): {repeated or 'none'}", ""]
    (out / "report.md").write_text("\n".join(L))


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from touchstack.perception import adjectives as adj

    full = {"trials_per_object": 10, "hold_s": 10.0, "hmm_grid": "seed"}
    quick = {"trials_per_object": 2, "hold_s": 3.0, "hmm_grid": "small"}
    for k, v in (full if args.full else quick).items():
        if getattr(args, k) is None:
            setattr(args, k, v)

    if args.trials_per_object < 2:
        raise SystemExit("touchstack run adjectives: --trials-per-object must be at least 2 (an adjective whose only "
                         "training positive is one object splits that object's trials)")
    objects = haptic_objects()
    if args.objects:
        unknown = [o for o in args.objects if o not in objects]
        if unknown:
            raise SystemExit(f"touchstack run adjectives: unknown object(s) {unknown}; objects: {list(objects)}")
        objects = {o: objects[o] for o in args.objects}
    adjectives = usable_adjectives(objects)
    if args.adjectives:
        adjectives = [a for a in args.adjectives if a in adjectives]
    if not adjectives:
        raise SystemExit("touchstack run adjectives: no adjective has two positive and two negative objects among "
                         f"{list(objects)}; add objects")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"adjectives on {RIG}, seed {args.seed}: {len(objects)} objects x {args.trials_per_object} trials, "
          f"{len(adjectives)} adjectives ({', '.join(adjectives)})", flush=True)
    w0 = time.perf_counter()
    bus_info: dict[str, Any] = {}
    if args.from_recordings:
        trials = load_recordings(Path(args.from_recordings))
        trials = [t for t in trials if t.obj in objects]
    else:
        trials, bus_info = record(args, objects)
        save_recordings(out / "recordings.npz", trials)
    w1 = time.perf_counter()
    good = [t for t in trials if t.ok]
    if len(good) < len(trials):
        print(f"{len(trials) - len(good)} trial(s) failed and are left out: "
              + "; ".join(f"{t.obj} #{t.index}: {t.rec.failures}" for t in trials if not t.ok), flush=True)
    grid = SMALL_HMM_GRID if args.hmm_grid == "small" else None
    from touchstack.perception.haptic_dynamic import SEED_GRID

    bar = tqdm(total=len(adjectives) * args.repeats, unit="adjective", desc="train+evaluate")
    try:
        res = evaluate_adjectives(good, adjectives, args.seed, dict(grid or SEED_GRID), args.repeats, bar)
    finally:
        bar.close()
    pca = static_object_pca(good)
    w2 = time.perf_counter()
    plot_pca(pca, out / "fig8_static_pca.png")
    # the recorded features in the PHAC-2 key layout (static PCAs fitted on all trials; no dynamic features:
    # those are per split)
    names = sorted({t.obj for t in good})
    oid = np.array([names.index(t.obj) for t in good], dtype=np.int64)
    data = {a: adj.AdjectiveData(pca["static"], np.zeros((len(good), 0)),
                                 np.array([int(a in t.labels) for t in good], dtype=np.int64), oid,
                                 np.array([f"{t.obj}_{t.index:02d}" for t in good])) for a in adjectives}
    adj.save_feature_file(out / "features.npz", data, object_names=np.array(names))
    res.update({"adjectives": adjectives, "objects": objects, "trials": len(trials), "failed_trials": len(trials) -
                len(good), "sim_s": float(sum(t.rec.sim_s for t in trials)), "wall_s": w2 - w0,
                "record_wall_s": w1 - w0, "learn_wall_s": w2 - w1, "bus": bus_info,
                "bt_clock_ratio_median": float(np.median([t.rec.bt_clock_ratio for t in trials])),
                "pca": {k: v for k, v in pca.items() if k != "static"}, "seed_table8": adj.seed_reference()["table8"],
                "trial_rows": [{"object": t.obj, "index": t.index, "offset_m": t.offset_m,
                                "centre_tries": t.rec.centre_tries, "centred": t.rec.centred,
                                "squeeze_depth_m": t.rec.squeeze_depth_m, "sim_s": t.rec.sim_s,
                                "bt_clock_ratio": t.rec.bt_clock_ratio, "failures": t.rec.failures}
                               for t in trials]})
    write_report(res, trials, objects, out, args)
    if args.json:
        Path(args.json).write_text(json.dumps(jsonable(res), indent=1))
    print(f"\n{len(trials)} trials ({res['failed_trials']} failed, "
          f"{len(bus_info.get('repeated_trials', []))} run again), {res['sim_s']:.0f} s device time, "
          f"{res['wall_s']:.0f} s wall")
    ref = res["seed_table8"]
    for k, m in res["means"].items():
        print(f"  {k:9s} P {m['precision']:.2f}  R {m['recall']:.2f}  F1 {m['f1']:.2f}   "
              f"(seed 001: F1 {ref[k]['f1']:.2f})")
    print(f"report: {out / 'report.md'}")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("adjectives", help="seed 001: haptic adjectives from BioTac exploratory procedures",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=0, help="rig, placement and split seed (default 0)")
    p.add_argument("--trials-per-object", type=int, help="trials per object (default 2; --full: the seed's 10)")
    p.add_argument("--hold-s", type=float, help="Hold duration in s (default 3; --full: the seed's 10)")
    p.add_argument("--full", action="store_true",
                   help="the seed's protocol: 10 trials per object, a 10 s Hold, the seed's HMM grid (Table 6)")
    p.add_argument("--slide-m", type=float, default=0.04, help="length of each slide down the object (default 0.04)")
    p.add_argument("--repeats", type=int, default=1, help="object-wise splits per adjective (default 1)")
    p.add_argument("--retries", type=int, default=1,
                   help="times a trial the controller gave up on is re-placed and run again (default 1)")
    p.add_argument("--objects", nargs="+", metavar="NAME", help="a subset of haptic_materials.toml's objects")
    p.add_argument("--adjectives", nargs="+", metavar="ADJ", help="a subset of the adjectives")
    p.add_argument("--hmm-grid", choices=("seed", "small"),
                   help="HMM (h, m, s) grid: a small one (default) or the seed's Table 6 (--full)")
    p.add_argument("--from-recordings", metavar="FILE",
                   help="learn from a previous run's recordings.npz instead of recording on the rig")
    p.add_argument("--realtime", action="store_true", help="run the rig at real time (default: as fast as it can)")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    p.add_argument("--out", default="out/adjectives", help="report directory (default out/adjectives)")
    p.set_defaults(func=run)
