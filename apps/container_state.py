"""``touchstack run container-state``: seed 000 §II — container class and internal state by squeezing.

The whole experiment over the bus against the emulated lab: the gripper's device node and this app meet on zenoh;
the app re-places (fresh instance, random turn) every container between trials through the rig's stage, closes with
the velocity→force switching controller, extracts the six generic features, and evaluates pruned entropy decision
trees by stratified 10-fold cross-validation — and, with ``--holdout-seed``, on container instances never seen in
training. Also: the impact comparison on a rigid block (Fig. 6 vs Fig. 7) and the probing-force sweep (Table III).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .results import jsonable

if TYPE_CHECKING:  # the heavy modules (sklearn, zenoh) load when the app runs, not when the CLI starts
    from touchstack.perception.decision_tree import Evaluation

    from .grasp_profiles import GripperProfile
    from .grasp_trial import TrialConfig, TrialOutcome
    from .gripper_client import GripperClient
    from .lab import EmulatedLab

CLASSES = ("juice_bottle_a", "juice_bottle_b", "soda_can", "water_bottle")
SEED_NAMES = {"juice_bottle_a": "Odwalla", "juice_bottle_b": "Naked", "soda_can": "soda can",
              "water_bottle": "water bottle"}
STATES = {"juice_bottle_a": ("full_closed", "full_open", "empty_closed", "empty_open"),
          "juice_bottle_b": ("full_closed", "full_open", "empty_closed", "empty_open"),
          "soda_can": ("full_closed", "full_open", "empty_open"),
          "water_bottle": ("full_closed", "full_open", "empty_closed", "empty_open")}
#: seed 000 §II-E: trials and instances per class at 20 N
SEED_COUNTS = {"juice_bottle_a": (66, 12), "water_bottle": (80, 16), "soda_can": (42, 12), "juice_bottle_b": (41, 10)}
SEED_SWEEP_TRIALS_PER_STATE = 24
SEED_RESULTS: dict[str, Any] = {
    "class_recognition": 0.939, "combined_recognition": 0.638,
    "state_recognition_by_probing_force": {"17": 0.698, "20": 0.833, "23": 0.948}}
PROBING_FORCES_N = (17.0, 20.0, 23.0)
#: seed 000 §III: 136 trials of 15 containers
LIQUID_SEED_TRIALS = 136
#: rigid-block grasps per controller for the impact comparison (Fig. 6 vs Fig. 7)
IMPACT_TRIALS = 3


@dataclass
class Trial:
    obj: str
    state: str
    instance: int
    force_n: float
    outcome: "TrialOutcome"

    def row(self) -> dict[str, Any]:
        f = self.outcome.features
        return {"object": self.obj, "state": self.state, "instance": self.instance, "force_n": self.force_n,
                "features": f.as_dict() if f else None, "peak_force_n": self.outcome.peak_force_n,
                "sim_s": self.outcome.sim_s, "error": self.outcome.error}


@dataclass
class Runner:
    lab: "EmulatedLab"
    client: "GripperClient"
    profile: "GripperProfile"
    rng: np.random.Generator
    trials: list[Trial] = field(default_factory=list)
    bar: Any = None

    def trial(self, obj: str, state: str, instance: int, cfg: "TrialConfig", yaw_rad: float | None = None) -> Trial:
        from .grasp_trial import open_fully, run_trial

        # open before the object goes in; then a fresh placement: re-placed and turned at random, as the seed
        # rotated its containers between trials
        open_fully(self.client, self.profile.open_m)
        self.lab.scene("place", object=obj, state=state, instance=instance,
                       yaw_rad=float(self.rng.uniform(0, 2 * np.pi)) if yaw_rad is None else yaw_rad)
        out = run_trial(self.client, cfg, self.profile.open_m)
        t = Trial(obj, state, instance, cfg.force_n, out)
        self.trials.append(t)
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"{obj}/{state} {cfg.force_n:g} N")
        return t


def _plan(per_state: int | None, instances: int | None, full: bool) -> dict[str, tuple[int, int]]:
    """(trials per state, instances) per class."""
    out = {}
    for c in CLASSES:
        n_states = len(STATES[c])
        if full:
            trials, inst = SEED_COUNTS[c]
            out[c] = (int(np.ceil(trials / n_states)), inst)
        else:
            out[c] = (per_state or 2, instances or 2)
    return out


def _instances(first: int, count: int) -> list[int]:
    return list(range(first, first + count))


def _matrix(trials: list[Trial], label: Any) -> tuple[np.ndarray, list[str]]:
    ok = [t for t in trials if t.outcome.features is not None]
    x = np.array([t.outcome.features.vector() for t in ok])  # type: ignore[union-attr]
    return x, [label(t) for t in ok]


def _evaluate(train: list[Trial], test: list[Trial] | None, label: Any) -> dict[str, Any]:
    from touchstack.perception.decision_tree import cross_validate, holdout_evaluate

    x, y = _matrix(train, label)
    cv = cross_validate(x, y)
    out: dict[str, Any] = {"cv": cv}
    if test:
        xt, yt = _matrix(test, label)
        out["holdout"] = holdout_evaluate(x, y, xt, yt)
    return out


def _ev_json(ev: "Evaluation") -> dict[str, Any]:
    return {"recognition_rate": ev.recognition_rate, "labels": ev.labels, "confusion": ev.confusion.tolist()}


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .grasp_profiles import load_profile

    if args.trials_per_state is not None and args.trials_per_state < 2:
        raise SystemExit("touchstack run container-state: --trials-per-state must be at least 2 "
                         "(cross-validation needs two trials of every class)")
    profile = load_profile(args.gripper)
    plan = _plan(args.trials_per_state, args.instances, args.full)
    sweep_per_state = SEED_SWEEP_TRIALS_PER_STATE if args.full else (args.trials_per_state or 2)
    sets = 2 if args.holdout_seed is not None else 1
    total = IMPACT_TRIALS * 2 + sets * (sum(p[0] * len(STATES[c]) for c, p in plan.items())
                                        + sweep_per_state * 4 * len(PROBING_FORCES_N))
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    print(f"container-state on {profile.name} ({profile.rig}), seed {args.seed}: {total} trials", flush=True)
    liquid: dict[str, Any] = {}
    liquid_job: _Background | None = None
    if not profile.liquid_rig and not args.no_liquid:
        liquid["liquid_skipped"] = f"gripper profile {profile.name!r} has no liquid rig (no arm to roll the wrist)"
        print(liquid["liquid_skipped"], flush=True)
    elif not args.no_liquid:
        from .liquid import SUBJECTS, liquid_experiment

        # §III runs on its own lab (the arm's rig) beside §II's: the two rigs use a laptop's two cores
        per_subject = (-(-LIQUID_SEED_TRIALS // len(SUBJECTS)) if args.full  # at least the seed's 136 in all
                       else max(2, args.trials_per_state or 2))
        liquid_bar = tqdm(total=sets * len(SUBJECTS) * per_subject, unit="trial", desc="liquid", position=1)
        liquid_job = _Background(lambda stop: liquid_experiment(
            profile, seed=args.seed, trials_per_subject=per_subject, holdout_seed=args.holdout_seed,
            fast=not args.realtime, bar=liquid_bar, stop=stop), on_exit=liquid_bar.close)
    try:
        sets_trials, impact, runner, loop_rtt, gaps = _container_trials(args, profile, plan, sets, sweep_per_state,
                                                                        total)
        if liquid_job is not None:
            liquid = liquid_job.result()
    finally:
        if liquid_job is not None:
            liquid_job.cancel()
    wall = time.perf_counter() - wall0
    train = sets_trials[0]
    test = sets_trials[1] if sets == 2 else None
    results = evaluate(train, test, impact)
    results.update({
        "trials": len(runner.trials), "failed_trials": sum(1 for t in runner.trials if t.outcome.error),
        "wall_s": wall, "sim_s": sum(t.outcome.sim_s for t in runner.trials), "gripper": profile.name,
        "seed": args.seed, "holdout_seed": args.holdout_seed,
        "bus_loop": {"command_rtt_ms_median": 1e3 * float(np.median(loop_rtt)) if loop_rtt else None,
                     "command_rtt_ms_p95": 1e3 * float(np.percentile(loop_rtt, 95)) if loop_rtt else None,
                     "switch_latency_device_ms_median": _median_ms(
                         [t.outcome.switch_latency_s for t in impact["hybrid"]]),
                     "stream_gaps": gaps},
        "seed_paper": SEED_RESULTS,
        "trial_rows": [t.row() for t in runner.trials],
    })
    liquid_plot = liquid.pop("_plot", None)
    results.update(liquid)
    results["liquid_recognition_sigma"] = liquid.get("liquid_recognition_sigma")
    results["liquid_recognition_sigma_weight"] = liquid.get("liquid_recognition_sigma_weight")
    results["trials"] += len(liquid.get("liquid_trials", []))
    results["failed_trials"] += int(liquid.get("liquid_failed_trials", 0))
    results["sim_s"] += sum(t["sim_s"] for t in liquid.get("liquid_trials", []))
    from .container_report import write_report

    write_report(results, impact, train, out_dir)
    if liquid_plot:
        from .liquid import plot_examples, report_lines

        plot_examples(liquid_plot, out_dir / "liquid.png")
        with open(out_dir / "report.md", "a") as f:
            f.write("\n".join(report_lines(results)))
    if args.json:
        Path(args.json).write_text(json.dumps(jsonable(results), indent=2))
    _print_summary(results, out_dir)
    return 0


def _container_trials(args: argparse.Namespace, profile: "GripperProfile", plan: dict[str, tuple[int, int]],
                      sets: int, sweep_per_state: int, total: int
                      ) -> tuple[list[dict[str, list[Trial]]], dict[str, list[Trial]], Runner, list[float], Any]:
    """§II on the gripper's lab: the impact comparison, then per set the class trials and the probing-force sweep."""
    from tqdm import tqdm

    from .grasp_trial import TrialConfig
    from .gripper_client import GripperClient
    from .lab import EmulatedLab

    rng = np.random.default_rng(args.seed)
    with EmulatedLab(profile.rig, seed=args.seed, fast=not args.realtime,
                     device_options=profile.options,
                     serve_only=list(profile.serve_only) if profile.serve_only else None) as lab:
        assert lab.session is not None
        client = GripperClient(lab.session, lab.rig, profile.gripper, profile.force)
        runner = Runner(lab, client, profile, rng, bar=tqdm(total=total, unit="trial", desc="container-state"))
        try:
            base = TrialConfig(force_n=20.0)
            # impact on a rigid block: hybrid vs pure force (Fig. 7 vs Fig. 6)
            # the block square to the fingers, as in the seed's Fig. 6/7
            impact = {name: [runner.trial("rigid_block", "", 0, TrialConfig(controller=name, force_n=20.0), 0.0)
                             for _ in range(IMPACT_TRIALS)] for name in ("hybrid", "force")}
            sets_trials: list[dict[str, list[Trial]]] = []
            for k in range(sets):
                # training instances count from 0; held-out instances are drawn fresh from the holdout seed
                first = 0 if k == 0 else int(np.random.default_rng(args.holdout_seed).integers(10_000, 1_000_000))
                cls: list[Trial] = []
                for c, (per_state, n_inst) in plan.items():
                    inst = _instances(first, n_inst)
                    for st in STATES[c]:
                        for i in range(per_state):
                            cls.append(runner.trial(c, st, inst[i % n_inst], base))
                sweep: list[Trial] = []
                for force in PROBING_FORCES_N:
                    cfg = TrialConfig(force_n=force)
                    inst = _instances(first, plan["juice_bottle_a"][1])
                    for st in STATES["juice_bottle_a"]:
                        for i in range(sweep_per_state):
                            sweep.append(runner.trial("juice_bottle_a", st, inst[i % len(inst)], cfg))
                sets_trials.append({"class": cls, "sweep": sweep})
        finally:
            runner.bar.close()
            client.close()
        loop_rtt = client.command_rtt_s
        gaps = client.gaps.summary()
    return sets_trials, impact, runner, loop_rtt, gaps


class _Background:
    """``fn(stop_event)`` in a thread: :meth:`result` joins it and re-raises its exception; :meth:`cancel` asks it
    to stop (it tears its lab down after the running trial) and waits for it."""

    def __init__(self, fn: Any, on_exit: Any = None) -> None:
        import threading

        self.stop = threading.Event()
        self._value: Any = None
        self._error: BaseException | None = None

        def body() -> None:
            try:
                self._value = fn(self.stop)
            except BaseException as e:  # handed to the caller's thread by result()
                self._error = e
            finally:
                if on_exit is not None:
                    on_exit()

        self._thread = threading.Thread(target=body, name="background-experiment", daemon=True)
        self._thread.start()

    def result(self) -> Any:
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value

    def cancel(self) -> None:
        self.stop.set()
        self._thread.join()


def _median_ms(xs: list[float | None]) -> float | None:
    v = [x for x in xs if x is not None]
    return 1e3 * float(np.median(v)) if v else None


def evaluate(train: dict[str, list[Trial]], test: dict[str, list[Trial]] | None,
             impact: dict[str, list[Trial]]) -> dict[str, Any]:
    """Recognition rates as the JSON reports them: on held-out instances when there are any, else by 10-fold CV."""
    def rate(ev: dict[str, Any]) -> float:
        return float((ev.get("holdout") or ev["cv"]).recognition_rate)

    cls = _evaluate(train["class"], test["class"] if test else None, lambda t: t.obj)
    by_force: dict[str, Any] = {}
    for f in PROBING_FORCES_N:
        tr = [t for t in train["sweep"] if t.force_n == f]
        te = [t for t in test["sweep"] if t.force_n == f] if test else None
        by_force[f"{f:g}"] = _evaluate(tr, te, lambda t: t.state)
    combo_tr = [t for t in train["class"] if t.obj != "water_bottle"]
    combo_te = [t for t in test["class"] if t.obj != "water_bottle"] if test else None
    combined = _evaluate(combo_tr, combo_te, lambda t: f"{t.obj}/{t.state}")
    # peak over the probe as the same sensors read it at rest, so sensor calibration cancels
    ratios = {k: float(np.mean([t.outcome.peak_force_n / max(t.outcome.steady_force_n, 1e-9) for t in v]))
              for k, v in impact.items()}
    return {
        "class_recognition": rate(cls),
        "state_recognition_by_probing_force": {k: rate(v) for k, v in by_force.items()},
        "combined_recognition": rate(combined),
        "impact_peak_force_ratio": ratios,
        "evaluation": "holdout" if test else "10-fold stratified cross-validation",
        "cv": {"class": _ev_json(cls["cv"]), "combined": _ev_json(combined["cv"]),
               "state_by_force": {k: _ev_json(v["cv"]) for k, v in by_force.items()}},
        "holdout": ({"class": _ev_json(cls["holdout"]), "combined": _ev_json(combined["holdout"]),
                     "state_by_force": {k: _ev_json(v["holdout"]) for k, v in by_force.items()}} if test else None),
    }


def _print_summary(r: dict[str, Any], out_dir: Path) -> None:
    s = SEED_RESULTS
    print(f"\n{r['trials']} trials ({r['failed_trials']} failed), {r['sim_s']:.0f} s simulated in {r['wall_s']:.0f} s "
          f"wall; evaluation: {r['evaluation']}")
    print(f"  class recognition        {r['class_recognition']:.1%}   (seed 000: {s['class_recognition']:.1%})")
    for k, v in r["state_recognition_by_probing_force"].items():
        print(f"  Odwalla state @ {k} N     {v:.1%}   (seed 000: "
              f"{s['state_recognition_by_probing_force'][k]:.1%})")
    print(f"  combined class+state     {r['combined_recognition']:.1%}   (seed 000: {s['combined_recognition']:.1%})")
    ip = r["impact_peak_force_ratio"]
    print(f"  impact peak / probe      hybrid {ip['hybrid']:.2f}, pure force {ip['force']:.2f}")
    if r.get("liquid_recognition_sigma") is not None:
        print(f"  liquid, σ alone          {r['liquid_recognition_sigma']:.1%}   (seed 000: 91.9%)")
        print(f"  liquid, σ + weight       {r['liquid_recognition_sigma_weight']:.1%}   (seed 000: 98.5%)")
    print(f"report: {out_dir / 'report.md'}")


def register(sub: Any) -> None:
    p = sub.add_parser("container-state", help="seed 000: container class and internal state by squeezing",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gripper", default="teensy", help="gripper profile (apps/grippers.toml) or a TOML file")
    p.add_argument("--seed", type=int, default=0, help="rig and placement seed (default 0)")
    p.add_argument("--trials-per-state", type=int, help="trials per container state (default 2)")
    p.add_argument("--instances", type=int, help="container instances per class (default 2)")
    p.add_argument("--full", action="store_true", help="the seed's trial and instance counts (§II-E)")
    p.add_argument("--holdout-seed", type=int,
                   help="also test on freshly drawn container instances never seen in training")
    p.add_argument("--fast", action="store_true", default=True, help="run the rig as fast as it can (default)")
    p.add_argument("--realtime", action="store_true", help="run the rig at real time instead")
    p.add_argument("--no-liquid", action="store_true", help="skip the liquid-detection experiment (§III)")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    p.add_argument("--out", default="out/container-state", help="report directory (default out/container-state)")
    p.set_defaults(func=run)
