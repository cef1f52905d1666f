"""The pads' loads on a body the Teensy's two pads alone hold follow Newton's laws (``emulators.grip_balance``):
on the table the solver's impulses stand; lifted, the two pads together push with twice the drive's force and their
difference is what the body's momentum needs (its mean rate over a few steps), also while the wrist rolls; at rest
both accounts agree."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as pb

from touchstack.apps.liquid import roll_points
from touchstack.emulators import grip_balance
from touchstack.emulators.rig import Rig

from liquid_rig import grasp_and_lift


def _momentum(body: int, cl: int) -> np.ndarray:
    n = pb.getNumJoints(body, physicsClientId=cl)
    kg = np.array([pb.getDynamicsInfo(body, i, physicsClientId=cl)[0] for i in range(-1, n)])
    v = [pb.getBaseVelocity(body, physicsClientId=cl)[0]]
    v += [s[6] for s in pb.getLinkStates(body, list(range(n)), computeLinkVelocity=1, physicsClientId=cl)]
    return np.asarray(kg @ np.asarray(v))


def test_held_body_pad_loads_follow_newton(tmp_path: Path) -> None:
    with Rig("liquid-teensy", seed=0, manual=True, device_dir=tmp_path / "dev") as rig:
        rig.advance(0.05)
        rig.scene_command("place", object="juice_bottle_a", state="half_closed", instance=0, yaw_rad=0.0)
        g = rig.scene.gripper
        assert g.balance is not None
        rig.advance(0.2)
        assert g.balance.loads_n() is None  # standing on the table, touching no pad
        emu = grasp_and_lift(rig, "juice_bottle_a", grip_s=3.0, state="half_closed")
        body, cl = rig.scene.object.body, rig.world.client
        pads = [g.pads["left"], g.pads["right"]]
        # lifted and still: Newton's loads and the solver's agree
        rig.advance(0.01)
        held = g.balance.loads_n()
        assert held is not None and held[0] == body
        solver = [pd.solver_normal_force_n() for pd in pads]
        assert np.allclose([held[1][pd.name] for pd in pads], [pd.normal_force_n() for pd in pads], rtol=1e-12)
        assert np.allclose([held[1][pd.name] for pd in pads], solver, rtol=0.03)
        assert sum(solver) > 30.0  # the 20 N probe on each side
        # rolling: each step, the pads' sum is twice the drive's push, their difference the body's net force
        rig.scene_command("wrist_trajectory", points=roll_points(1.5, rig.scene.arm.wrist_angle_rad))
        mass = sum(pb.getDynamicsInfo(body, i, physicsClientId=cl)[0]
                   for i in range(-1, pb.getNumJoints(body, physicsClientId=cl)))
        window = grip_balance.RATE_WINDOW_STEPS  # read every step: the rate is the mean over the window
        momenta, sums, diffs, solver_sums = [_momentum(body, cl)] * window, [], [], []
        for _ in range(1500):
            rig.advance(rig.world.dt_s)
            p1 = _momentum(body, cl)
            loads = [pd.normal_force_n() for pd in pads]
            taxels = [float(pd.taxel_forces_n().sum()) for pd in pads]
            axis = pads[1].pose()[0] - pads[0].pose()[0]
            net = (p1 - momenta[-window]) / (window * rig.world.dt_s) - mass * rig.world.gravity_m_s2
            momenta.append(p1)
            sums.append(sum(loads) - 2.0 * g.jaw.effort)
            diffs.append(loads[0] - loads[1] - float(net @ axis) / float(np.linalg.norm(axis)))
            solver_sums.append(sum(pd.solver_normal_force_n() for pd in pads) - 2.0 * g.jaw.effort)
            assert taxels[0] <= loads[0] + 1e-9 and taxels[1] <= loads[1] + 1e-9  # the taxels sense part of it
        assert g.balance.loads_n() is not None  # held throughout
        assert np.abs(sums).max() < 1e-9
        assert np.abs(diffs[window:]).max() < 1e-6  # once the test's own momentum history is real
        # what the balance replaces: the solver's squeeze wanders from the drive's while the hand rolls
        assert np.sqrt(np.mean(np.square(solver_sums))) > 0.1
        assert emu.fw.sample().taxels_mn  # the stream still reads the pads


def test_a_new_object_under_a_reused_body_id_is_weighed_afresh(tmp_path: Path) -> None:
    # pybullet gives a swapped-in object the id of the one removed: the balance must not keep the old one's links
    with Rig("liquid-teensy", seed=0, manual=True, device_dir=tmp_path / "dev") as rig:
        g = rig.scene.gripper
        ids = []
        for obj, state in (("juice_bottle_a", "full_closed"), ("dummy", None), ("juice_bottle_a", "empty_closed")):
            emu = grasp_and_lift(rig, obj, grip_s=3.0, state=state)
            rig.advance(0.01)
            held = g.balance.loads_n() if g.balance is not None else None
            assert held is not None and held[0] == rig.scene.object.body
            ids.append(held[0])
            solver = [g.pads[n].solver_normal_force_n() for n in ("left", "right")]
            assert np.allclose([held[1]["left"], held[1]["right"]], solver, rtol=0.03)
            assert not emu.fw.fault
            emu.on_bytes(b"POS 100\n", rig.time_s)
            rig.advance(1.0)
        assert len(set(ids)) < len(ids)  # the case this guards: an id came back
