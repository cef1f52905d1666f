"""``touchstack run liquid``: seed 000 §III — is there liquid inside? Grasp a container, lift it with the arm, roll
the wrist side to side at 0.6 Hz, and look at the high-frequency energy of the tactile signal.

Per trial the app grasps with the switching controller, asks the rig's arm (its stage) to lift and then to follow a
wrist-roll trajectory planned by ``control.grasp.WristRoll``, records the taxels meanwhile, and computes σ of the
5 Hz-high-passed, taxel-combined signal (eq. 16–18) over the roll; a trial whose object is not held throughout it
fails (excluded, listed in the report). Decision trees classify with σ alone and with σ plus the weight a scale
reports, by 10-fold CV and, with ``--holdout-seed``, on fresh instances.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from typing import TYPE_CHECKING

import numpy as np

from touchstack.control.grasp import WristRoll

if TYPE_CHECKING:  # the heavy modules (sklearn, zenoh) load when the app runs, not when the CLI starts
    import threading

    from .grasp_profiles import GripperProfile
    from .gripper_client import GripperClient
    from .lab import EmulatedLab

#: (object, state, has liquid): containers with and without liquid, a rigid dummy of a full bottle's weight, and
#: the seed's heavy object that slips in the grasp (§III-E: its slip looks like sloshing to σ).
SUBJECTS = (("juice_bottle_a", "full_closed", True), ("juice_bottle_a", "empty_closed", False),
            ("juice_bottle_b", "full_closed", True), ("juice_bottle_b", "empty_closed", False),
            ("water_bottle", "full_closed", True), ("water_bottle", "empty_closed", False),
            ("dummy", "", False), ("tape_dispenser", "", False))
SEED_RESULTS = {"liquid_recognition_sigma": 0.919, "liquid_recognition_sigma_weight": 0.985}
#: 0.6 Hz, ±0.6 rad, the swing growing from rest over its first second (an arm starts from rest)
ROLL = WristRoll(frequency_hz=0.6, amplitude_rad=0.6, ramp_s=1.0)
LIFT_M = 0.08


def roll_points(roll_s: float, centre_rad: float, dt_s: float = 0.01, roll: WristRoll = ROLL) -> list[list[float]]:
    """Wrist set points [[t_s, angle_rad], ...] for ``roll_s``: ``roll`` (the app's ``ROLL``) about ``centre_rad``,
    the wrist's angle when the roll starts (give the angle the arm reports). The lift's inverse kinematics leaves
    joint 7 wherever it holds the hand's orientation (-0.24 rad on the liquid rig); a roll about any other angle
    first jerks the wrist there at full speed, a jolt the grip feels for 0.3 s (the rigid dummy's σ 0.037 N against
    0.012 N without it), and then swings the grip axis off-centre.

    Before ``contact.ContactMemory``, a roll faded in from rest left the rigid dummy's load stepping between taxels
    (σ 0.24-0.37 N): the contact region collapsed with pybullet's manifold."""
    r = replace(roll, centre_rad=centre_rad)
    return [[float(t), r.angle_rad(float(t))] for t in np.arange(0.0, roll_s + dt_s / 2, dt_s)]


@dataclass
class LiquidTrial:
    obj: str
    state: str
    liquid: bool
    instance: int
    sigma: float
    mu: float
    weight_kg: float
    sim_s: float
    t_s: np.ndarray
    combined: np.ndarray
    error: str = ""

    def row(self) -> dict[str, Any]:
        return {"object": self.obj, "state": self.state, "liquid": self.liquid, "instance": self.instance,
                "sigma_n": self.sigma, "mu_n": self.mu, "weight_kg": self.weight_kg, "sim_s": self.sim_s,
                "error": self.error}


def liquid_trial(lab: "EmulatedLab", client: "GripperClient", profile: "GripperProfile", obj: str, state: str,
                 liquid: bool, instance: int, rng: np.random.Generator, roll_s: float = 5.0) -> LiquidTrial:
    from touchstack.perception.container import highpass_feature, highpass_norm

    from .grasp_trial import TrialConfig, open_fully, run_trial

    open_fully(client, profile.open_m)
    placed = lab.scene("place", object=obj, state=state or None, instance=instance,
                       yaw_rad=float(rng.uniform(0, 2 * np.pi)))
    weight = float(placed.get("object_mass_kg", 0.0))
    cfg = TrialConfig(force_n=20.0, hold_s=0.2)
    grasp = run_trial(client, cfg, profile.open_m, keep_grip=True)
    if grasp.error:
        return LiquidTrial(obj, state, liquid, instance, float("nan"), float("nan"), weight, grasp.sim_s,
                           np.zeros(0), np.zeros(0), f"grasp: {grasp.error}")
    # the switching controller's last command, hold the probing force, stays active while the arm moves
    t_lift = client.wait_update().t_s
    lab.scene("lift", height_m=LIFT_M, duration_s=1.0)
    client.wait_until(lambda s: s.t_s >= t_lift + 1.5)
    points = roll_points(roll_s, centre_rad=float(lab.scene("describe")["wrist_angle_rad"]))
    rec = client.start_recording()
    t_roll = client.wait_update().t_s
    lab.scene("wrist_trajectory", points=points)
    client.wait_until(lambda s: s.t_s >= t_roll + points[-1][0] + 0.2, timeout_s=120.0)
    client.stop_recording()
    client.call("stop")
    open_fully(client, profile.open_m)  # put it down: the next placement starts from an empty hand
    lab.scene("home")
    sig = rec.arrays()
    t, tax = sig["t_s"], sig.get("taxels", np.zeros((0, 0)))
    window = (t >= t_roll) & (t <= t_roll + roll_s)
    if window.sum() < 20 or tax.ndim != 2 or tax.shape[1] == 0:
        return LiquidTrial(obj, state, liquid, instance, float("nan"), float("nan"), weight, roll_s, t, np.zeros(0),
                           "too few tactile samples in the rolling window")
    mu, sigma = highpass_feature(t[window], tax[window])
    # a dropped object was not rolled: its σ (the taxels' noise) would pass for an empty bottle
    contact_n = cfg.contact_threshold_n  # what the grasp took for contact
    dropped = "" if _held_throughout(tax[window], contact_n) else \
        f"the object was not held throughout the roll (a finger's taxels < {contact_n:g} N)"
    return LiquidTrial(obj, state, liquid, instance, sigma, mu, weight, float(t[-1] - t[0]), t[window] - t_roll,
                       highpass_norm(t[window], tax[window]), dropped)


def _held_throughout(taxels: np.ndarray, contact_n: float) -> bool:
    """Both fingers' taxels carry load in every sample (finger A's taxels are the first half)."""
    half = taxels.shape[1] // 2
    return bool(np.all(taxels[:, :half].sum(axis=1) > contact_n) and np.all(taxels[:, half:].sum(axis=1) > contact_n))


def liquid_experiment(profile: "GripperProfile", *, seed: int, trials_per_subject: int, holdout_seed: int | None,
                      fast: bool = True, bar: Any = None, stop: "threading.Event | None" = None) -> dict[str, Any]:
    """``stop``: set it to end the experiment after the running trial (the lab is torn down; raises
    KeyboardInterrupt) — how an app running this beside other work cancels it."""
    from .gripper_client import GripperClient
    from .lab import EmulatedLab

    rng = np.random.default_rng(seed + 1)
    sets = 2 if holdout_seed is not None else 1
    results: list[list[LiquidTrial]] = []
    with EmulatedLab(profile.liquid_rig, seed=seed, fast=fast, device_options=profile.options,
                     serve_only=list(profile.serve_only) if profile.serve_only else None) as lab:
        assert lab.session is not None
        client = GripperClient(lab.session, lab.rig, profile.gripper, profile.force, cancel=stop)
        try:
            for k in range(sets):
                first = 0 if k == 0 else int(np.random.default_rng(holdout_seed).integers(10_000, 1_000_000))
                trials = []
                for obj, state, liquid in SUBJECTS:
                    for i in range(trials_per_subject):
                        if stop is not None and stop.is_set():
                            raise KeyboardInterrupt("liquid experiment cancelled")
                        trials.append(liquid_trial(lab, client, profile, obj, state, liquid, first + i, rng))
                        if bar is not None:
                            bar.update(1)
                            bar.set_postfix_str(f"{obj}/{state or '-'}")
                results.append(trials)
        finally:
            client.close()
    return evaluate(results[0], results[1] if sets == 2 else None)


def _xy(trials: list[LiquidTrial], with_weight: bool) -> tuple[np.ndarray, list[str]]:
    ok = [t for t in trials if not t.error]
    x = np.array([[t.sigma, t.weight_kg] if with_weight else [t.sigma] for t in ok])
    return x, ["liquid" if t.liquid else "no liquid" for t in ok]


def evaluate(train: list[LiquidTrial], test: list[LiquidTrial] | None) -> dict[str, Any]:
    from touchstack.perception.decision_tree import cross_validate, holdout_evaluate

    out: dict[str, Any] = {}
    for key, ww in (("liquid_recognition_sigma", False), ("liquid_recognition_sigma_weight", True)):
        x, y = _xy(train, ww)
        cv = cross_validate(x, y)
        ev = cv
        if test:
            xt, yt = _xy(test, ww)
            ev = holdout_evaluate(x, y, xt, yt)
        out[key] = ev.recognition_rate
        out[key + "_confusion"] = {"labels": ev.labels, "confusion": ev.confusion.tolist(),
                                   "cv_recognition_rate": cv.recognition_rate}
    table: dict[str, dict[str, Any]] = {}
    for t in train:
        row = table.setdefault(f"{t.obj}/{t.state or '-'}", {"liquid": t.liquid, "sigma": [], "weight_kg": []})
        if not t.error:
            row["sigma"].append(t.sigma)
            row["weight_kg"].append(t.weight_kg)
    out["table_vii"] = {k: {"liquid": v["liquid"], "weight_kg": float(np.mean(v["weight_kg"])) if v["weight_kg"]
                            else None, "trials": len(v["sigma"]),
                            "sigma_mean_n": float(np.mean(v["sigma"])) if v["sigma"] else None,
                            "sigma_std_n": float(np.std(v["sigma"])) if v["sigma"] else None}
                        for k, v in table.items()}
    out["liquid_trials"] = [t.row() for t in train + (test or [])]
    out["liquid_failed_trials"] = sum(1 for t in train + (test or []) if t.error)
    out["evaluation_liquid"] = "holdout" if test else "10-fold stratified cross-validation"
    out["_plot"] = _pick_examples(train)
    return out


def _pick_examples(trials: list[LiquidTrial]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    ex: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for t in trials:
        if t.error or t.obj != "juice_bottle_a":
            continue
        key = "with liquid" if t.liquid else "no liquid"
        ex.setdefault(key, (t.t_s, t.combined))
    return ex


def plot_examples(ex: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, max(1, len(ex)), figsize=(10, 3.2), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, (name, (t, y)) in zip(axes, sorted(ex.items())):
        ax.plot(t, y)
        ax.set_title(f"Odwalla-class bottle, {name}")
        ax.set_xlabel("time in the roll (s)")
    axes[0].set_ylabel("‖5 Hz high-passed taxels‖ (N)")
    fig.suptitle("Combined high-frequency tactile signal while rolling at 0.6 Hz (seed 000 Fig. 10)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report_lines(r: dict[str, Any]) -> list[str]:
    s = SEED_RESULTS
    lines = ["## Liquid detection by rolling (seed 000 §III)", "",
             f"Evaluation: {r['evaluation_liquid']}.", "",
             "| result | touchstack | seed 000 |", "|---|---|---|",
             f"| σ alone (Table VI) | {r['liquid_recognition_sigma']:.1%} | {s['liquid_recognition_sigma']:.1%} |",
             f"| σ + weight | {r['liquid_recognition_sigma_weight']:.1%} | {s['liquid_recognition_sigma_weight']:.1%} |",
             "", "Table VII: average tactile feature σ (N) per object", "",
             "| object/state | liquid | weight (kg) | trials | σ (N) |", "|---|---|---|---|---|"]
    for k, v in r["table_vii"].items():
        sig = "n/a" if v["sigma_mean_n"] is None else f"{v['sigma_mean_n']:.4f} ± {v['sigma_std_n']:.4f}"
        w = "n/a" if v["weight_kg"] is None else f"{v['weight_kg']:.3f}"
        lines.append(f"| {k} | {'yes' if v['liquid'] else 'no'} | {w} | {v['trials']} | {sig} |")
    failed = [t for t in r["liquid_trials"] if t["error"]]
    if failed:
        lines += ["", f"Excluded (failed) trials: {len(failed)}: " + "; ".join(
            f"{t['object']}/{t['state'] or '-'} #{t['instance']}: {t['error']}" for t in failed)]
    lines += ["", "![liquid](liquid.png)", ""]
    return lines


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .grasp_profiles import load_profile

    if args.trials_per_subject < 2:
        raise SystemExit("touchstack run liquid: --trials-per-subject must be at least 2 (cross-validation)")
    profile = load_profile(args.gripper)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sets = 2 if args.holdout_seed is not None else 1
    wall0 = time.perf_counter()
    with tqdm(total=sets * len(SUBJECTS) * args.trials_per_subject, unit="trial", desc="liquid") as bar:
        r = liquid_experiment(profile, seed=args.seed, trials_per_subject=args.trials_per_subject,
                              holdout_seed=args.holdout_seed, fast=not args.realtime, bar=bar)
    r["wall_s"] = time.perf_counter() - wall0
    r["trials"] = len(r["liquid_trials"])
    r["sim_s"] = sum(t["sim_s"] for t in r["liquid_trials"])
    plot_examples(r.pop("_plot"), out / "liquid.png")
    (out / "report.md").write_text("\n".join(["# Liquid detection (seed 000)", ""] + report_lines(r)))
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2, default=float))
    print(f"σ alone {r['liquid_recognition_sigma']:.1%} (seed 91.9 %), σ + weight "
          f"{r['liquid_recognition_sigma_weight']:.1%} (seed 98.5 %); {r['trials']} trials in {r['wall_s']:.0f} s; "
          f"report {out / 'report.md'}")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("liquid", help="seed 000 §III: liquid detection by rolling the wrist",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gripper", default="teensy", help="gripper profile (apps/grippers.toml) or a TOML file")
    p.add_argument("--seed", type=int, default=0, help="rig and placement seed (default 0)")
    p.add_argument("--trials-per-subject", type=int, default=3, help="trials per object and state (default 3)")
    p.add_argument("--holdout-seed", type=int, help="also test on fresh instances never seen in training")
    p.add_argument("--realtime", action="store_true", help="run the rig at real time instead of as fast as it can")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    p.add_argument("--out", default="out/liquid", help="report directory (default out/liquid)")
    p.set_defaults(func=run)
