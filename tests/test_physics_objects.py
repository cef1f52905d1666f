"""Objects as data: catalog, states, seeded per-instance variation, compliance physics, sloshing."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from touchstack.emulators import objects as O
from touchstack.emulators.world import World

CONTAINERS = ("water_bottle", "juice_bottle_a", "juice_bottle_b", "soda_can")


def test_catalog_has_the_seed_objects_and_states() -> None:
    names = set(O.object_names())
    assert {*CONTAINERS, "plastic_bottle", "ball", "tomato", "kale", "books", "rigid_block", "dummy"} <= names
    for n in CONTAINERS[:3]:
        assert {"full_closed", "full_open", "empty_closed", "empty_open"} <= set(O.object_states(n))
    assert "empty_closed" not in O.object_states("soda_can")  # a can cannot be closed again once opened
    assert set(O.object_states("ball")) == {"hard", "soft"}
    assert set(O.object_states("tomato")) == {"ripe", "unripe"}
    assert set(O.object_states("plastic_bottle")) == {"full", "empty"}
    groceries = [r for r in O.describe_objects() if r["labels"]]
    assert {r["name"] for r in groceries if "delicate" in r["labels"]} == {
        "bread", "chips", "crackers", "kale", "muffin", "seaweed", "stroopwafels"}
    assert {r["name"] for r in groceries if "heavy" in r["labels"]} == {
        "baking_soda", "gum", "ice_cream", "pot_roast", "soup", "sprinkles", "stroopwafels"}
    with pytest.raises(KeyError, match="no state 'empty_closed'"):
        O.instance_params("soda_can", "empty_closed", 0)
    with pytest.raises(KeyError, match="unknown object"):
        O.object_class("unicorn")


def test_instance_variation_is_seeded_and_state_independent() -> None:
    a = O.instance_params("water_bottle", "full_open", seed=5, instance=0)
    assert a == O.instance_params("water_bottle", "full_open", seed=5, instance=0)
    b = O.instance_params("water_bottle", "full_open", seed=5, instance=1)
    c = O.instance_params("water_bottle", "full_open", seed=6, instance=0)
    assert a["wall_stiffness_n_m"] != b["wall_stiffness_n_m"] != c["wall_stiffness_n_m"]
    e = O.instance_params("water_bottle", "empty_closed", seed=5, instance=0)
    assert e["wall_stiffness_n_m"] == a["wall_stiffness_n_m"]  # the same bottle, emptied and closed
    ks = [O.instance_params("water_bottle", "full_open", seed=s)["wall_stiffness_n_m"] for s in range(200)]
    assert np.std(ks) / np.mean(ks) == pytest.approx(0.12, rel=0.25)  # the [vary] σ of the data file


@pytest.mark.parametrize("name", O.object_names())
def test_every_object_builds_in_every_state(name: str) -> None:
    w = World(seed=0)
    try:
        p.loadURDF("plane.urdf", physicsClientId=w.client)
        for st in O.object_states(name):
            obj = O.build_object(w, name, st)
            assert obj.mass_kg > 0
            for _ in range(200):
                w.step()
            pos = p.getBasePositionAndOrientation(obj.body, physicsClientId=w.client)[0]
            assert all(math.isfinite(x) for x in pos) and pos[2] > 0, (name, st, pos)
            if obj.compliant:
                ql, qr = obj.wall_indent_m()
                assert abs(ql) < 1e-3 and abs(qr) < 1e-3, (name, st, ql, qr)  # unloaded walls stay put
            obj.remove()
    finally:
        w.close()


def test_gas_spring_is_isothermal_and_liquid_makes_it_stiff() -> None:
    w = World()
    try:
        empty = O.build_object(w, "water_bottle", "empty_closed")
        full = O.build_object(w, "water_bottle", "full_closed", position=(0.3, 0, 0))
        opened = O.build_object(w, "water_bottle", "empty_open", position=(0.6, 0, 0))
        prm = empty.params
        q = 0.01  # total compression
        dv = prm["piston_area_m2"] * q
        v0 = prm["volume_m3"]
        assert empty.pressure_gauge_pa(q) == pytest.approx(O.P_ATM_PA * v0 / (v0 - dv) - O.P_ATM_PA)
        assert full.pressure_gauge_pa(q) > 20 * empty.pressure_gauge_pa(q)  # only headspace gas left
        assert opened.pressure_gauge_pa(q) == 0.0
        assert full.squeeze_force_n(q) > empty.squeeze_force_n(q) > opened.squeeze_force_n(q)
        assert full.damping_n_s_m() == empty.damping_n_s_m()
        fo = O.build_object(w, "water_bottle", "full_open", position=(0.9, 0, 0))
        assert fo.damping_n_s_m() > 100 * opened.damping_n_s_m()  # liquid must flow out: viscous
        assert fo.pressure_gauge_pa(q) > 0  # and rises in the neck
    finally:
        w.close()


def test_soda_can_closed_full_holds_its_co2_preload() -> None:
    w = World()
    try:
        can = O.build_object(w, "soda_can", "full_closed")
        assert can.squeeze_force_n(2e-4) > 100.0  # 2.4 bar on the swept area: the PR2's 100 N cannot dent it
    finally:
        w.close()


def test_slosh_mode_matches_the_cylinder_formula() -> None:
    m1, L, zeta = O.slosh_mode(0.03, 0.1, 0.28, 1e-6)
    th = math.tanh(1.841 * 0.1 / 0.03)
    assert 9.81 / L == pytest.approx(9.81 * 1.841 / 0.03 * th)  # ω² of the first mode
    assert m1 == pytest.approx(0.28 * 2 * 0.03 * th / (1.841 * (1.841 ** 2 - 1) * 0.1))
    assert 0.001 < zeta < 0.02  # water sloshes long
    assert O.slosh_mode(0.03, 0.0, 0.0, 1e-6) == (0.0, 0.0, 0.0)
    _, _, z_visc = O.slosh_mode(0.03, 0.1, 0.28, 1e-4)
    assert z_visc > 5 * zeta


def _roll(name: str, state: str | None) -> np.ndarray:
    """Roll the object about a horizontal axis through its centre of mass, back and forth at constant speed (a
    triangle wave, 0.6 Hz, ±0.5 rad: seed 000's wrist roll), and return the lateral force its holder must apply,
    dP/dt of the total momentum. A rigid body turning about its centre of mass needs none; moving contents do."""
    w = World(seed=0)
    try:
        obj = O.build_object(w, name, state)
        cl, b = w.client, obj.body
        links = list(range(p.getNumJoints(b, physicsClientId=cl)))
        masses = np.array([p.getDynamicsInfo(b, i, physicsClientId=cl)[0] for i in [-1] + links])

        def momentum_and_com() -> tuple[np.ndarray, np.ndarray]:
            pos = [p.getBasePositionAndOrientation(b, physicsClientId=cl)[0]]
            vel = [p.getBaseVelocity(b, physicsClientId=cl)[0]]
            for st in p.getLinkStates(b, links, computeLinkVelocity=1, physicsClientId=cl) if links else []:
                pos.append(st[0])
                vel.append(st[6])
            return masses @ np.asarray(vel), masses @ np.asarray(pos) / masses.sum()

        base_pos, base_orn = p.getBasePositionAndOrientation(b, physicsClientId=cl)
        _, com = momentum_and_com()
        inv = p.invertTransform(base_pos, base_orn)
        com_in_base = p.multiplyTransforms(inv[0], inv[1], com.tolist(), (0, 0, 0, 1))[0]
        cid = p.createConstraint(b, -1, -1, -1, p.JOINT_FIXED, (0, 0, 0), com_in_base, com.tolist(),
                                 physicsClientId=cl)
        forces, prev = [], None
        for i in range(5000):
            t = i * w.dt_s
            phase = (t * 0.6) % 1.0
            ang = 0.5 * (4 * phase - 1 if phase < 0.5 else 3 - 4 * phase) * min(1.0, t)
            p.changeConstraint(cid, com.tolist(), p.getQuaternionFromEuler((ang, 0, 0)), maxForce=2000,
                               physicsClientId=cl)
            w.step()
            mom, _ = momentum_and_com()
            if prev is not None:
                forces.append((mom[1] - prev[1]) / w.dt_s)
            prev = mom
        return np.asarray(forces)
    finally:
        w.close()


def _hf_std(x: np.ndarray, fs: float = 1000.0, fc: float = 5.0) -> float:
    """Standard deviation after seed 000's first-order 5 Hz high-pass, skipping the start-up second."""
    a = math.exp(-2 * math.pi * fc / fs)
    y, prev, out = 0.0, x[0], []
    for v in x:
        y = a * (y + v - prev)
        prev = v
        out.append(y)
    return float(np.std(out[1500:]))


def test_liquid_sloshes_and_a_rigid_dummy_does_not() -> None:
    filled = _hf_std(_roll("juice_bottle_a", "half_closed"))
    empty = _hf_std(_roll("juice_bottle_a", "empty_closed"))
    dummy = _hf_std(_roll("dummy", None))
    assert filled > 0.005  # N: the slosh mass swings at each reversal
    assert filled > 20 * max(empty, dummy, 1e-6)
