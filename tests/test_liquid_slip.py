"""Seed 000 §III-E's heavy object that slips in the grasp (the tape dispenser), on the liquid rig in lockstep
simulation time: held by the 20 N probe while lifted, it turns in the fingers when the wrist rolls (friction gives
way; nothing scripts the motion). Under the seed's roll it then works out of the fingers (the seed's dispenser stayed
held and its slip read like liquid: not reproduced yet), and the app's hold check says so from the taxels alone."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pybullet as pb

from touchstack.apps.liquid import ROLL, _held_throughout, roll_points
from touchstack.emulators import objects as O
from touchstack.emulators.rig import Rig
from touchstack.emulators.world import World

from liquid_rig import grasp_and_lift

PROBE_N = 20.0
PAD_FRICTION = tomllib.loads((Path(O.__file__).parent / "assets/grippers/teensy.toml").read_text())["build"]["friction"]


def test_the_data_holds_it_against_sliding_but_not_against_turning_when_rolled() -> None:
    w = World(seed=0)
    try:
        obj = O.build_object(w, "tape_dispenser")
        m = obj.mass_kg
        com_z = pb.getBasePositionAndOrientation(obj.body, physicsClientId=w.client)[0][2]  # base at z = 0
        i_crest = pb.getDynamicsInfo(obj.body, -1, physicsClientId=w.client)[2][1]  # about y, the crest's axis
    finally:
        w.close()
    prm = obj.params
    mu = O.MATERIALS[prm["material"]].friction * PAD_FRICTION  # pybullet multiplies the two surfaces' friction
    g = O.G_M_S2
    crest = next(q for q in prm["parts"] if q["shape"] == "cylinder")
    d = crest["centre_m"][2] - com_z  # crest axis above the centre of mass
    assert 2 * mu * PROBE_N > 2 * m * g  # no sliding down the pads, with a margin of 2
    torque_cap = 2 * mu * PROBE_N * crest["radius_m"]
    omega = 2 * math.pi * ROLL.frequency_hz
    a = ROLL.amplitude_rad

    def demand(theta: float) -> float:  # hand rolled to theta on the sinusoid: weight's lever + inertia about the crest
        return m * g * d * math.sin(theta) + (i_crest + m * d * d) * omega ** 2 * theta

    assert d > 0.03
    assert torque_cap > demand(0.5 * a)  # sticks through the roll's middle ...
    assert torque_cap < demand(a)  # ... and turns round the crest near its ends


def _relative_angle_deg(q0: tuple[float, ...], q1: tuple[float, ...]) -> float:
    w = abs(float(np.dot(q0, q1)))
    return math.degrees(2 * math.acos(min(1.0, w)))


def test_rolled_tape_dispenser_slips_and_the_app_sees_whether_it_stayed_held(tmp_path: Path) -> None:
    with Rig("liquid-teensy", seed=0, manual=True, device_dir=tmp_path / "dev") as rig:
        emu = grasp_and_lift(rig, "tape_dispenser", grip_s=9.5, yaw_rad=1.0)
        sc = rig.scene
        cl = rig.world.client
        pads = sc.gripper.pads

        def pose_in_hand() -> tuple[np.ndarray, tuple[float, ...]]:
            hp, ho = sc.arm.hand_pose()
            op, oo = pb.getBasePositionAndOrientation(sc.object.body, physicsClientId=cl)
            ip, io = pb.invertTransform(tuple(hp), tuple(ho))
            rp, ro = pb.multiplyTransforms(ip, io, op, oo)
            return np.asarray(rp), tuple(ro)

        _, q0 = pose_in_hand()
        hold = []
        for _ in range(200):  # lifted, held for 1 s before the roll
            rig.advance(0.005)
            hold.append(_relative_angle_deg(q0, pose_in_hand()[1]))
        _, q1 = pose_in_hand()
        pts = roll_points(5.0, rig.scene.arm.wrist_angle_rad)
        rig.scene_command("wrist_trajectory", points=pts)
        t_roll = rig.time_s
        turn, held, t_s, frames = [], [], [], []
        for k in range(int(round(pts[-1][0] / 0.001))):
            rig.advance(0.001)
            if k % 5 == 0:  # the apps' 200 Hz stream
                turn.append(_relative_angle_deg(q1, pose_in_hand()[1]))
                held.append(min(pads[n].normal_force_n() for n in ("left", "right")))
                t_s.append(rig.time_s)
                frames.append(np.asarray(emu.fw.sample().taxels_mn, dtype=float) / 1000.0)
    # hanging from its crest it still sways a little after the lift (the rigid solver grips a line contact weakly
    # against turning about the pad normal); rolling turns it far more
    assert max(turn) > 3 * max(hold)
    assert max(turn) > 2.0  # it turned in the fingers: slip, degrees of it
    t, x = np.array(t_s), np.array(frames)
    w = (t >= t_roll) & (t <= t_roll + 5.0)
    # the app's verdict from the streamed taxels agrees with the pads' contact forces in the physics
    assert _held_throughout(x[w], 0.3) == (min(np.array(held)[w]) > 0.3)
