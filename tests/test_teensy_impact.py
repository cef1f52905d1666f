"""The Teensy drive's rotor inertia behind a compliant train (fingers, rack, gearhead): a force-limited close that
arrives fast hits a rigid block harder than its force limit (seed 000 Fig. 6), one that arrives slowly barely does,
and both settle at the limit. The impact lasts several milliseconds, as on a real gripper, so the taxels streamed at
200 Hz see it as the pad's contact force has it: the taxel-measured peak/rest ratio follows the physics'.
Measured in lockstep simulation time."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from touchstack.emulators.rig import Rig

FORCE_N = 15.0
STREAM_PERIOD_S = 0.005  # the apps stream the taxels at 200 Hz


def _close_on_block(tmp_path: Path, speed_mm_s: float) -> dict[str, float]:
    with Rig("container-teensy", seed=0, manual=True, device_dir=tmp_path / f"dev{speed_mm_s:g}") as rig:
        rig.advance(0.05)
        rig.scene_command("place", object="rigid_block", state=None, instance=0, yaw_rad=0.0)
        emu = rig.emulator("gripper")
        for line in ("VLIM 50", f"FLIM {FORCE_N:g}", "POS 56"):  # typed lines: no checksum needed
            emu.on_bytes((line + "\n").encode(), rig.time_s)
        rig.advance(1.5)
        emu.on_bytes(f"VLIM {speed_mm_s:g}\n".encode(), rig.time_s)
        emu.on_bytes(f"FORCE {FORCE_N:g}\n".encode(), rig.time_s)
        pad = rig.scene.gripper.pads["left"]
        f, sensed = [], []
        for k in range(1500):
            rig.advance(0.001)
            f.append(pad.normal_force_n())
            if k % round(STREAM_PERIOD_S / 0.001) == 0:  # what a 200 Hz frame carries: finger A's taxels, N
                sensed.append(emu.fw.sample().taxels_mn[:7])
    a = np.array(f)
    s = np.array(sensed, dtype=float).sum(axis=1) / 1000.0
    rest = float(np.median(a[-300:]))
    return {"peak": float(a.max()), "rest": rest, "over_s": float((a > 1.05 * rest).sum()) * 0.001,
            "ratio": float(a.max()) / rest, "taxel_ratio": float(s.max() / np.median(s[-60:]))}


def test_fast_arrival_overshoots_the_force_limit_slow_does_not(tmp_path: Path) -> None:
    fast = _close_on_block(tmp_path, 50.0)
    slow = _close_on_block(tmp_path, 5.0)
    assert fast["ratio"] > 1.12  # the rotor's momentum winds the train past the current limit
    assert slow["ratio"] < 1.08
    assert abs(fast["rest"] - FORCE_N) < 0.05 * FORCE_N and abs(slow["rest"] - FORCE_N) < 0.05 * FORCE_N
    # the impact lasts longer than a stream period, and the streamed taxels carry it
    assert fast["over_s"] >= 2 * STREAM_PERIOD_S
    assert abs(fast["taxel_ratio"] - fast["ratio"]) < 0.06 and abs(slow["taxel_ratio"] - slow["ratio"]) < 0.06
