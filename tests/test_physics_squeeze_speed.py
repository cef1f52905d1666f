"""What the squeeze trial's speed-ups must not change (issue 3: the 10 s trial at >= 10x real time). Wall time is
measured in benchmarks/bench_squeeze_rtf.py; here only simulated results and settings."""

from __future__ import annotations

import numpy as np
import pybullet as p

from touchstack.emulators.scene import build_scene
from touchstack.emulators.squeeze import squeeze
from touchstack.emulators.world import World


def test_one_contact_query_per_step_matches_the_pads_own_sums() -> None:
    """The trial reads every pad's force from one contact query of the gripper; the per-pad sums it records must be
    what PadModel.normal_force_n gives (both its cheap path and its cached-contacts path)."""
    w = World(seed=0)
    try:
        g = build_scene(w, {"gripper": "pr2", "objects": [{"name": "water_bottle", "state": "full_open"}]}).gripper
        assert g is not None
        g.jaw.set_velocity(-0.02, 20.0)
        pads = list(g.pads.values())
        touching = 0
        for i in range(2500):
            w.step()
            if i % 50:
                continue
            per_link = dict.fromkeys([pad.link_index for pad in pads], 0.0)
            for cp in p.getContactPoints(bodyA=g.body, physicsClientId=w.client):
                if cp[3] in per_link:
                    per_link[cp[3]] += cp[9]
            cheap = [pad.normal_force_n() for pad in pads]
            for pad in pads:
                pad.contacts()  # fills the per-step cache: normal_force_n then sums the cached contacts
            cached = [pad.normal_force_n() for pad in pads]
            assert list(per_link.values()) == cheap
            assert np.allclose(cheap, cached, rtol=0, atol=1e-12)
            touching += min(cheap) > 0.5
        assert touching > 10  # the comparison covered the squeeze, not only free closing
    finally:
        w.close()


def test_sensor_readers_do_not_change_the_trial() -> None:
    """Taxel readers (the benchmark's devices) only read contacts: the recorded trial is bit-identical with them."""
    bare = squeeze("water_bottle", "empty_open", 20.0, seed=1, duration_s=2.0).to_json()
    read = squeeze("water_bottle", "empty_open", 20.0, seed=1, duration_s=2.0, sensors=2, sensor_every=10).to_json()
    for r in (bare, read):
        r.pop("real_time_factor")
    assert bare == read
    assert max(bare["force_n"]) > 5.0


def test_residual_threshold_is_applied_and_deterministic() -> None:
    """World(solver_residual_threshold=...) reaches the solver (the trial changes) and stays a function of the seed."""
    ref = squeeze("water_bottle", "full_open", 20.0, seed=0, duration_s=2.0).to_json()
    a = squeeze("water_bottle", "full_open", 20.0, seed=0, duration_s=2.0, solver_residual_threshold=1e-4).to_json()
    b = squeeze("water_bottle", "full_open", 20.0, seed=0, duration_s=2.0, solver_residual_threshold=1e-4).to_json()
    for r in (ref, a, b):
        r.pop("real_time_factor")
    assert a == b
    assert a["distance_m"] != ref["distance_m"]


def test_squeeze_runs_the_worlds_default_solver() -> None:
    """The squeeze tool has no solver defaults of its own: left alone it runs what every rig's World runs."""
    from touchstack.emulators.world import CONE_FRICTION, SOLVER_ITERATIONS

    default = squeeze("water_bottle", "empty_closed", 20.0, seed=2, duration_s=1.5).to_json()
    explicit = squeeze("water_bottle", "empty_closed", 20.0, seed=2, duration_s=1.5,
                       solver_iterations=SOLVER_ITERATIONS, cone_friction=CONE_FRICTION).to_json()
    other = squeeze("water_bottle", "empty_closed", 20.0, seed=2, duration_s=1.5,
                    cone_friction=not CONE_FRICTION).to_json()
    for r in (default, explicit, other):
        r.pop("real_time_factor")
    assert default == explicit
    assert other["distance_m"] != default["distance_m"]  # the friction model reaches the solver
