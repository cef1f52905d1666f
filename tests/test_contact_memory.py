"""contact.ContactMemory: a rigid cylinder held across a pad keeps its line contact when pybullet's manifold drops one
of the line's ends (a few mrad of tilt). Without the memory the region collapsed to the remaining end and the taxel
under the line lost half its load in one step (6.6 N of 13 N in this trial, 2.45 s into the roll)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from touchstack.apps.liquid import roll_points
from touchstack.emulators.rig import Rig

from liquid_rig import grasp_and_lift


def test_a_rolled_dummys_line_contact_does_not_collapse_with_the_manifold(tmp_path: Path) -> None:
    with Rig("liquid-teensy", seed=0, manual=True, device_dir=tmp_path / "dev") as rig:
        grasp_and_lift(rig, "dummy", grip_s=2.37)
        rig.scene_command("wrist_trajectory", points=roll_points(2.6, rig.scene.arm.wrist_angle_rad))
        pads = [rig.scene.gripper.pads[n] for n in ("left", "right")]
        sums, region = [], []
        for _ in range(2600):
            rig.advance(0.001)
            sums.append([float(p.taxel_forces_n().sum()) for p in pads])
            # how far along v (across the pad) the contact's points reach: the line's length
            region.append([np.ptp([c.pad_uv_m[1] for c in p.contacts()]) if p.contacts() else 0.0 for p in pads])
    s = np.array(sums)
    assert s.min() > 5.0  # held throughout
    assert np.abs(np.diff(s, axis=0)).max() < 1.5
    assert np.array(region).min() > 0.008  # the line across the 14 mm pad stays a line
