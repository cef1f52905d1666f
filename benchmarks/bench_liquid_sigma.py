"""How much of the liquid app's tactile feature σ the liquid makes: seed 000 §III's roll on the ``liquid-teensy``
rig, in lockstep simulation time, each subject rolled with its sloshing mode and, as the baseline in the same run,
with the mode removed (``objects.slosh_mode`` returning no pendulum: the liquid then moves rigidly with the bottle,
its weight unchanged). A ratio near 1 means σ does not come from the liquid's motion but from what the bottle and
the rigid contact do anyway; the rigid dummy and the empty bottles show that floor.

Per trial: the Teensy's wire commands grasp (the switching grasp's slow approach, then its 20 N probe), the arm lifts
8 cm, the wrist follows the app's roll (``apps.liquid.roll_points``, 5 s), and σ is eq. 16-18 on the 200 Hz taxel
frames over the roll (``perception.container.highpass_feature``), also after its first 0.3 s (the roll starts at
speed). Instances 0..n-1, each placed at its own turn (``--yaws``).

    python benchmarks/bench_liquid_sigma.py [--subjects OBJ[/STATE] ...] [--yaws 0 1.3 2.6 4.0] [--json]

Lockstep: no bus, no wall-clock timing in the signal, so a run is deterministic; the app's trials over the bus differ
from these by their command timing (its σ for the same subject spreads wider).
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


def trial(subject: str, yaw_rad: float, instance: int, slosh: bool) -> dict[str, Any]:
    from liquid_rig import grasp_and_lift

    from touchstack.apps.liquid import roll_points
    from touchstack.emulators import objects
    from touchstack.emulators.rig import Rig
    from touchstack.perception.container import highpass_feature

    obj, _, state = subject.partition("/")
    if not slosh:  # the baseline: the liquid's first sloshing mode removed, its mass kept on the bottle
        objects.slosh_mode = lambda *a: (0.0, 0.0, 0.0)  # type: ignore[assignment]
    with tempfile.TemporaryDirectory() as tmp, Rig("liquid-teensy", seed=0, manual=True,
                                                   device_dir=Path(tmp) / "dev") as rig:
        emu = grasp_and_lift(rig, obj, grip_s=3.0, yaw_rad=yaw_rad, state=state or None, instance=instance)
        mass = float(rig.scene.object.mass_kg)
        rig.scene_command("wrist_trajectory", points=roll_points(ROLL_S))
        t, frames = [], []
        for _ in range(int(round(ROLL_S / FRAME_S))):
            rig.advance(FRAME_S)
            t.append(rig.time_s)
            frames.append(np.asarray(emu.fw.sample().taxels_mn, dtype=float) / 1000.0)
    ta, fa = np.array(t), np.array(frames)
    late = ta - ta[0] > 0.3
    return {"subject": subject, "yaw_rad": yaw_rad, "instance": instance, "slosh": slosh, "mass_kg": mass,
            "sigma_n": highpass_feature(ta, fa)[1], "sigma_after_start_n": highpass_feature(ta[late], fa[late])[1],
            "held": bool(fa[:, :7].sum(axis=1).min() > 0.3 and fa[:, 7:].sum(axis=1).min() > 0.3)}


def _run(args: tuple[str, float, int, bool]) -> dict[str, Any]:
    return trial(*args)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--subjects", nargs="+", default=list(DEFAULT_SUBJECTS), help="OBJECT or OBJECT/STATE")
    ap.add_argument("--yaws", nargs="+", type=float, default=[0.0, 1.3, 2.6, 4.0],
                    help="placement turns (rad), one instance each")
    ap.add_argument("--jobs", type=int, default=2, help="trials run in parallel (processes)")
    ap.add_argument("--json", action="store_true", help="print the trials as JSON")
    a = ap.parse_args()
    cases = [(s, y, i, slosh) for s in a.subjects for i, y in enumerate(a.yaws) for slosh in (True, False)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:  # a fresh process per trial: the baseline's patch
        rows = list(tqdm(pool.map(_run, cases), total=len(cases), unit="trial", desc="liquid sigma"))
    wall = time.perf_counter() - t0
    if a.json:
        print(json.dumps({"trials": rows, "wall_s": wall}, indent=1))
        return 0
    print(f"{len(rows)} lockstep trials in {wall:.0f} s wall; sigma in N, mean ± sd over {len(a.yaws)} instances")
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
