"""Grippers as data and the scene API device emulators use: loading, actuators, pads, placement, the Panda."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from touchstack.emulators.grippers import GripperModel, gripper_names
from touchstack.emulators.scene import build_scene
from touchstack.emulators.world import World

TAXELS = {"pr2": {"left": 15, "right": 15}, "teensy": {"left": 7, "right": 7}, "soft_gripper": {"left": 7, "right": 7},
          "three_finger_hand": {"finger1": 40, "finger2": 40, "finger3": 40},
          "biotac_gripper": {"left": 24, "right": 24}}


@pytest.fixture
def world():  # type: ignore[no-untyped-def]
    w = World(seed=0)
    yield w
    w.close()


def test_every_gripper_loads_with_its_pads(world: World) -> None:
    assert set(gripper_names()) == set(TAXELS)
    for i, name in enumerate(gripper_names()):
        g = GripperModel(world, name, (i * 0.5, 0, 0.5))
        assert {k: pad.geometry.n_taxels for k, pad in g.pads.items()} == TAXELS[name]
        assert g.max_force_n > 0 and g.actuators
        for pad in g.pads.values():
            assert pad.taxel_forces_n().shape == (pad.geometry.n_taxels,)
            assert not pad.taxel_forces_n().any()  # nothing touches yet
    with pytest.raises(KeyError, match="unknown gripper"):
        GripperModel(world, "hook")


def test_jaw_opening_velocity_position_and_force(world: World) -> None:
    g = GripperModel(world, "pr2", (0, 0, 0.5))
    assert g.opening_m == pytest.approx(0.09, abs=1e-6)  # fully open = [build].opening_m
    g.jaw.set_velocity(-0.02, 10.0)
    for _ in range(500):
        world.step()
    assert g.opening_rate_m_s == pytest.approx(-0.02, rel=0.05)
    assert g.opening_m == pytest.approx(0.08, abs=0.001)
    g.jaw.set_position(0.05, 50.0)
    for _ in range(2000):
        world.step()
    assert g.opening_m == pytest.approx(0.05, abs=5e-4)
    # pads face each other across the opening
    (pl, _), (pr, _) = g.pads["left"].pose(), g.pads["right"].pose()
    assert float(np.linalg.norm(pl - pr)) == pytest.approx(0.05, abs=5e-4)


def test_hand_and_soft_finger_actuators_move_their_joints(world: World) -> None:
    h = GripperModel(world, "three_finger_hand", (0, 0, 0.5))
    h.actuators["finger1"].set_position(1.0, 10.0)
    s = GripperModel(world, "soft_gripper", (0.5, 0, 0.5))
    s.actuators["soft_left"].set_position(0.6, 3.0)
    for _ in range(3000):
        world.step()
    assert h.joints["prox_1"].position == pytest.approx(1.0, abs=0.02)
    assert h.joints["dist_1"].position == pytest.approx(0.333, abs=0.02)  # coupled 1:3, as the Barrett hand
    assert s.joints["soft_l"].position == pytest.approx(0.6, abs=0.02)
    assert h.joints["prox_1"].reaction().shape == (6,)


def test_squeezed_object_loads_both_pads_and_reports_its_material() -> None:
    w = World(seed=0)
    try:
        sc = build_scene(w, {"gripper": "teensy", "objects": [{"name": "ball", "state": "soft"}]})
        g = sc.gripper
        assert g is not None
        g.jaw.set_velocity(-0.02, 10.0)
        for _ in range(4000):
            w.step()
        for pad in g.pads.values():
            cs = pad.contacts()
            assert cs and all(c.material is not None and c.material.name == "foam" for c in cs)
            assert pad.normal_force_n() == pytest.approx(10.0, rel=0.1)
            f = pad.taxel_forces_n()
            assert f.sum() > 2.0 and f.sum() <= pad.normal_force_n() + 1e-6
        assert sc.object is not None and sc.object.compression_m() > 0.002  # a soft ball gives
    finally:
        w.close()


def _steady_opening(state: str, seed: int = 0) -> float:
    w = World(seed=seed)
    try:
        sc = build_scene(w, {"gripper": "teensy", "objects": [{"name": "tomato", "state": state}]})
        sc.gripper.jaw.set_velocity(-0.02, 10.0)  # type: ignore[union-attr]
        for _ in range(5000):
            w.step()
        return sc.gripper.opening_m  # type: ignore[union-attr]
    finally:
        w.close()


def test_ripe_tomato_gives_more_than_unripe() -> None:
    assert _steady_opening("ripe") < _steady_opening("unripe") - 0.001


def test_taxel_forces_are_bit_identical_for_the_same_seed() -> None:
    def run() -> np.ndarray:
        w = World(seed=7)
        try:
            sc = build_scene(w, {"gripper": "pr2", "objects": [{"name": "juice_bottle_b", "state": "empty_closed"}]})
            sc.gripper.jaw.set_velocity(-0.02, 20.0)  # type: ignore[union-attr]
            out = []
            for i in range(2500):
                w.step()
                if i % 50 == 0:
                    out.append(np.concatenate([pd.taxel_forces_n() for pd in sc.gripper.pads.values()]))  # type: ignore[union-attr]
            return np.array(out)
        finally:
            w.close()
    a, b = run(), run()
    assert a.any() and np.array_equal(a, b)


def test_scene_swaps_replaces_and_rotates_objects() -> None:
    w = World(seed=0)
    try:
        sc = build_scene(w, {"gripper": "pr2", "objects": [{"name": "water_bottle", "state": "empty_open"},
                                                            {"name": "soda_can", "state": "full_closed"}]})
        assert [o.name for o in sc.objects] == ["water_bottle", "soda_can"]
        first = sc.object
        can = sc.swap_object("rigid_block")
        assert sc.object is can and first.bodies == [] and len(sc.objects) == 2
        pos = p.getBasePositionAndOrientation(can.body, physicsClientId=w.client)[0]
        assert pos[0] == pytest.approx(sc.grasp_point_m[0], abs=1e-6)
        sc.rotate_object(math.pi / 2)
        orn = p.getBasePositionAndOrientation(can.body, physicsClientId=w.client)[1]
        assert p.getEulerFromQuaternion(orn)[2] == pytest.approx(math.pi / 2, abs=1e-6)
        sc.place_object(offset_m=(0.005, 0.0))
        assert p.getBasePositionAndOrientation(can.body, physicsClientId=w.client)[0][0] == pytest.approx(
            sc.grasp_point_m[0] + 0.005, abs=1e-6)
        assert sc.describe()["objects"][0]["name"] == "rigid_block"
        with pytest.raises(ValueError, match="unknown keys"):
            build_scene(w, {"grip": "pr2"})
    finally:
        w.close()


def test_rotating_a_bottle_presents_another_wall_stiffness() -> None:
    w = World(seed=0)
    try:
        sc = build_scene(w, {"objects": [{"name": "water_bottle", "state": "empty_open"}]})
        o = sc.object
        assert o is not None
        f0 = o.squeeze_force_n(0.01)
        sc.rotate_object(1.3)
        assert o.squeeze_force_n(0.01) != f0
    finally:
        w.close()


def test_panda_carries_the_gripper_lifts_and_rolls() -> None:
    w = World(seed=0)
    try:
        sc = build_scene(w, {"gripper": "pr2", "arm": "panda",
                             "objects": [{"name": "juice_bottle_a", "state": "half_closed"}]})
        g, arm = sc.gripper, sc.arm
        assert g is not None and arm is not None
        g.jaw.set_velocity(-0.02, 30.0)
        for _ in range(2500):
            w.step()
        hp, ho = arm.hand_pose()
        arm.move_hand(tuple(hp + np.array([0, 0, 0.05])), tuple(ho))  # type: ignore[arg-type]
        for _ in range(1500):
            w.step()
        z = p.getBasePositionAndOrientation(sc.object.body, physicsClientId=w.client)[0][2]  # type: ignore[union-attr]
        assert z > 0.13  # lifted ~5 cm off its 0.095 m stance
        arm.roll_wrist(0.6)
        for _ in range(1000):
            w.step()
        assert arm.wrist_angle_rad == pytest.approx(0.6, abs=0.02)
        assert min(pd.normal_force_n() for pd in g.pads.values()) > 20.0  # still held
    finally:
        w.close()
