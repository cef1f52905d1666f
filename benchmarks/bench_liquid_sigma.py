"""How much of the liquid app's tactile feature σ the liquid makes: seed 000 §III's roll on the ``liquid-teensy``
rig, in lockstep simulation time, each subject rolled with its sloshing mode and, as the baseline in the same run,
with the mode removed (``objects.slosh_mode`` returning no pendulum: the liquid then moves rigidly with the bottle,
its weight unchanged). A ratio near 1 means σ does not come from the liquid's motion but from what the bottle and
the rigid contact do anyway; the rigid dummy and the empty bottles show that floor.

Per trial: the Teensy's wire commands grasp (the switching grasp's slow approach, then its 20 N probe), the arm lifts
8 cm, the wrist follows the app's roll (``apps.liquid.roll_points``, 5 s), and σ is eq. 16-18 on the 200 Hz taxel
frames over the roll (``perception.container.highpass_feature``), also after its first 0.3 s (where a roll that
started at speed, or away from the wrist's angle, jolted the grip). Instances 0..n-1, each placed at its own turn
(``--yaws``).

    python benchmarks/bench_liquid_sigma.py [--subjects OBJ[/STATE] ...] [--yaws 0 1.3 2.6 4.0]
                                            [--roll sine|back_and_forth] [--json]

``--roll back_and_forth``: the app's roll amplitude and rate, but at a constant rate reversing at the Panda joint 7's
20 rad/s² (``control.grasp.WristRoll``, the limit from ``scene.ArmModel``) instead of the app's sinusoid.

Lockstep: no bus, no wall-clock timing in the signal, so a run is deterministic; the app's trials over the bus differ
from these by their command timing (its σ for the same subject spreads wider).

A second table looks at the pads' physical taxel forces (no sensor chain) every frame: "pads" as the scene's pads
report them (on a lifted body, the loads ``emulators.grip_balance`` derives from Newton's laws: twice the drive's
push between the two, and their difference the body's net force along the grip axis); "drive only" the same taxel
shapes carrying the drive's push alone (the jaw's applied force), the difference between the pads left out: what the
line contact's split among taxels makes, plus what of the body's motion reaches the drive through the fingers.

Measured with it (December 2026): with the pads' loads from pybullet's contact impulses, and the roll starting at
speed 0.24 rad away from the wrist's angle, the dummy read 0.053 N, the empties 0.024 N and the sloshing mode made
no difference (ratios 0.69-1.04); the solver's impulses and the start's jolt were the floor.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))  # the liquid tests' grasp-and-lift

DEFAULT_SUBJECTS = ("dummy", "juice_bottle_a/full_closed", "juice_bottle_a/half_closed", "water_bottle/half_closed",
                    "juice_bottle_a/empty_closed")
ROLL_S = 5.0
FRAME_S = 0.005  # the main job's 200 Hz taxel stream


def trial(subject: str, yaw_rad: float, instance: int, slosh: bool, profile: str = "sine",
          ramp_s: float = 0.0) -> dict[str, Any]:
    from touchstack.emulators import objects

    obj, _, state = subject.partition("/")
    with_mode = objects.slosh_mode
    if not slosh:  # the baseline: the liquid's first sloshing mode removed, its mass kept on the bottle
        objects.slosh_mode = lambda *a: (0.0, 0.0, 0.0)  # type: ignore[assignment]
    try:
        return _roll(obj, state, yaw_rad, instance, slosh, profile, ramp_s)
    finally:
        objects.slosh_mode = with_mode


def _roll(obj: str, state: str, yaw_rad: float, instance: int, slosh: bool, profile: str,
          ramp_s: float) -> dict[str, Any]:
    from dataclasses import replace

    from liquid_rig import grasp_and_lift

    from touchstack.apps.grasp_trial import TrialConfig
    from touchstack.apps.liquid import ROLL, _held_throughout, roll_points
    from touchstack.emulators.scene import ArmModel
    from touchstack.emulators.rig import Rig
    from touchstack.perception.container import highpass_feature

    subject = f"{obj}/{state}" if state else obj
    with tempfile.TemporaryDirectory() as tmp, Rig("liquid-teensy", seed=0, manual=True,
                                                   device_dir=Path(tmp) / "dev") as rig:
        emu = grasp_and_lift(rig, obj, grip_s=3.0, yaw_rad=yaw_rad, state=state or None, instance=instance)
        jaw, mass = rig.scene.gripper.jaw, float(rig.scene.object.mass_kg)
        pads = [rig.scene.gripper.pads[n] for n in ("left", "right")]

        roll = replace(ROLL, profile=profile, max_acceleration_rad_s2=ArmModel.MAX_ACCELERATION_RAD_S2[6],
                       ramp_s=ramp_s)
        rig.scene_command("wrist_trajectory", points=roll_points(ROLL_S, rig.scene.arm.wrist_angle_rad, roll=roll))
        t, frames, physical, drive = [], [], [], []
        steps = int(round(FRAME_S / rig.world.dt_s))
        for _ in range(int(round(ROLL_S / FRAME_S))):
            rig.advance(steps * rig.world.dt_s)
            t.append(rig.time_s)
            frames.append(np.asarray(emu.fw.sample().taxels_mn, dtype=float) / 1000.0)
            squeeze = jaw.effort  # each finger's push from the drive (grip_balance's half of the pads' sum)
            tax = [pd.taxel_forces_n() for pd in pads]
            unit = [f / max(pd.normal_force_n(), 1e-9) for f, pd in zip(tax, pads)]  # taxel shape per newton
            physical.append(np.concatenate(tax))
            drive.append(np.concatenate([unit[0] * squeeze, unit[1] * squeeze]))
    ta = np.array(t)
    late = ta - ta[0] > 0.3
    sig = {name: highpass_feature(ta[late], np.array(x)[late])[1] for name, x in (("pads", physical), ("drive", drive))}
    fa = np.array(frames)
    return {"subject": subject, "yaw_rad": yaw_rad, "instance": instance, "slosh": slosh, "mass_kg": mass,
            "sigma_n": highpass_feature(ta, fa)[1], "sigma_after_start_n": highpass_feature(ta[late], fa[late])[1],
            "physical_sigma_after_start_n": sig,
            "held": _held_throughout(fa, TrialConfig().contact_threshold_n)}


def _run(args: tuple[str, float, int, bool, str, float]) -> dict[str, Any]:
    return trial(*args)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--subjects", nargs="+", default=list(DEFAULT_SUBJECTS), help="OBJECT or OBJECT/STATE")
    ap.add_argument("--yaws", nargs="+", type=float, default=[0.0, 1.3, 2.6, 4.0],
                    help="placement turns (rad), one instance each")
    ap.add_argument("--roll", choices=("sine", "back_and_forth"), default="sine", help="the wrist's roll profile")
    ap.add_argument("--ramp-s", type=float, default=None,
                    help="the roll's swing grows from rest over this long (WristRoll.ramp_s; default the app's)")
    ap.add_argument("--jobs", type=int, default=2, help="trials run in parallel (processes)")
    ap.add_argument("--json", action="store_true", help="print the trials as JSON")
    a = ap.parse_args()
    from touchstack.apps.liquid import ROLL

    ramp_s = ROLL.ramp_s if a.ramp_s is None else a.ramp_s
    cases = [(s, y, i, slosh, a.roll, ramp_s) for s in a.subjects for i, y in enumerate(a.yaws)
             for slosh in (True, False)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        rows = list(tqdm(pool.map(_run, cases), total=len(cases), unit="trial", desc="liquid sigma"))
    wall = time.perf_counter() - t0
    if a.json:
        print(json.dumps({"trials": rows, "wall_s": wall}, indent=1))
        return 0
    print(f"{len(rows)} lockstep trials ({a.roll} roll) in {wall:.0f} s wall; sigma in N, mean ± sd over "
          f"{len(a.yaws)} instances")
    print(f"{'subject':30s} {'kg':>6s} {'with slosh':>14s} {'slosh removed':>14s} {'ratio':>6s} "
          f"{'after 0.3 s: with / removed':>28s}")
    for s in a.subjects:
        on = [r for r in rows if r["subject"] == s and r["slosh"]]
        off = [r for r in rows if r["subject"] == s and not r["slosh"]]
        m_on, m_off = np.mean([r["sigma_n"] for r in on]), np.mean([r["sigma_n"] for r in off])
        late = (np.mean([r["sigma_after_start_n"] for r in on]), np.mean([r["sigma_after_start_n"] for r in off]))
        dropped = sum(not r["held"] for r in on + off)
        print(f"{s:30s} {on[0]['mass_kg']:6.3f} {m_on:7.3f} ± {np.std([r['sigma_n'] for r in on]):.3f} "
              f"{m_off:7.3f} ± {np.std([r['sigma_n'] for r in off]):.3f} {m_on / m_off:6.2f} "
              f"{late[0]:13.3f} / {late[1]:.3f}" + (f"  ({dropped} not held)" if dropped else ""))
    print("ratio: sigma with the sloshing mode over sigma with it removed (the baseline), same instances and turns")
    print("\non the pads' physical taxel forces after 0.3 s (mean over instances; slosh on / removed):")
    print(f"{'subject':30s} {'pads':>15s} {'drive only':>15s}")
    for s in a.subjects:
        cols = []
        for name in ("pads", "drive"):
            on, off = (np.mean([r["physical_sigma_after_start_n"][name] for r in rows
                                if r["subject"] == s and r["slosh"] is flag]) for flag in (True, False))
            cols.append(f"{on:.3f} / {off:.3f}")
        print(f"{s:30s} " + " ".join(f"{c:>15s}" for c in cols))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
