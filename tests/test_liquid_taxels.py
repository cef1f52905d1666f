"""Seed 000 §III on the Teensy rig, in lockstep simulation time: a rigid dummy of a full bottle's weight, grasped,
lifted and rolled at 0.6 Hz. Its rigid contact with the pads must not make taxel noise of its own: the share of the
pad's load the taxels see does not jump as the solver moves load among its contact points, no step-to-step force
impulses (a finger on its stop), and the streamed taxels' high-pass feature stays far below what that chatter made
(0.6 N, as high as full bottles)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from touchstack.apps.liquid import roll_points
from touchstack.emulators.rig import Rig
from touchstack.perception.container import highpass_feature

from liquid_rig import grasp_and_lift


def test_rolled_dummy_taxels_follow_the_pad_force(tmp_path: Path) -> None:
    with Rig("liquid-teensy", seed=0, manual=True, device_dir=tmp_path / "dev") as rig:
        emu = grasp_and_lift(rig, "dummy", grip_s=3.0)
        pts = roll_points(2.0, rig.scene.arm.wrist_angle_rad)  # the app's roll
        rig.scene_command("wrist_trajectory", points=pts)
        t_roll = rig.time_s
        pads = rig.scene.gripper.pads
        share, total, t_s, frames = [], [], [], []
        for k in range(int(round(pts[-1][0] / 0.001))):
            rig.advance(0.001)
            f = [pads[n].normal_force_n() for n in ("left", "right")]
            s = [float(pads[n].taxel_forces_n().sum()) for n in ("left", "right")]
            total.append(f)
            share.append([si / max(fi, 1e-9) for si, fi in zip(s, f)])
            if k % 5 == 0:  # the apps' 200 Hz stream
                t_s.append(rig.time_s)
                frames.append(np.asarray(emu.fw.sample().taxels_mn, dtype=float) / 1000.0)
    share_a, total_a = np.array(share), np.array(total)
    assert total_a.min() > 5.0  # held throughout
    assert np.abs(np.diff(share_a, axis=0)).max() < 0.03
    assert np.abs(np.diff(total_a, axis=0)).max() < 3.0
    t, x = np.array(t_s), np.array(frames)
    w = (t >= t_roll) & (t <= t_roll + 2.0)  # the app's window
    _, sigma = highpass_feature(t[w], x[w])
    assert sigma < 0.15
