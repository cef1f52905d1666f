"""The Teensy drive's rotor inertia, carried by the scene's fingers: a force-limited close that arrives fast hits a
rigid block harder than its force limit (seed 000 Fig. 6), one that arrives slowly barely does, and both settle at
the limit. Measured on the pad's contact force in the physics, in lockstep simulation time."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from touchstack.emulators.rig import Rig

FORCE_N = 15.0


def _close_on_block(tmp_path: Path, speed_mm_s: float) -> tuple[float, float]:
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
        f = []
        for _ in range(1500):
            rig.advance(0.001)
            f.append(pad.normal_force_n())
    a = np.array(f)
    return float(a.max()), float(np.median(a[-300:]))


def test_fast_arrival_overshoots_the_force_limit_slow_does_not(tmp_path: Path) -> None:
    fast_peak, fast_rest = _close_on_block(tmp_path, 50.0)
    slow_peak, slow_rest = _close_on_block(tmp_path, 5.0)
    assert fast_peak > 1.3 * FORCE_N  # the rotor's momentum on top of the current limit
    assert slow_peak < 1.1 * FORCE_N
    assert abs(fast_rest - FORCE_N) < 0.05 * FORCE_N and abs(slow_rest - FORCE_N) < 0.05 * FORCE_N
