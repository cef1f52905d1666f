"""Seed 000's grasp over the bus on the emulated lab (rig process, serve process, this process on zenoh): both grasp
controllers on a rigid block, and a container trial that yields the six features."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.apps.grasp_profiles import load_profile
from touchstack.apps.grasp_trial import TrialConfig, open_fully, run_trial
from touchstack.apps.gripper_client import GripperClient
from touchstack.apps.lab import EmulatedLab


@pytest.fixture(scope="module", params=["teensy"])
def lab_client(request):  # type: ignore[no-untyped-def]
    """The emulated lab of one gripper profile (``teensy`` unless a test parametrizes it indirectly)."""
    prof = load_profile(request.param)
    with EmulatedLab(prof.rig, seed=1, device_options=prof.options,
                     serve_only=list(prof.serve_only) if prof.serve_only else None) as lab:
        assert lab.session is not None
        client = GripperClient(lab.session, lab.rig, prof.gripper, prof.force)
        yield lab, client, prof
        client.close()


def _grasp(lab, client, prof, obj: str, state: str, cfg: TrialConfig,  # type: ignore[no-untyped-def]
           yaw_rad: float = 0.0):
    open_fully(client, prof.open_m)
    lab.scene("place", object=obj, state=state, instance=0, yaw_rad=yaw_rad)
    return run_trial(client, cfg, prof.open_m)


def test_both_controllers_grasp_the_rigid_block_over_the_bus(lab_client) -> None:  # type: ignore[no-untyped-def]
    """The impact physics itself is pinned in test_teensy_impact.py; through the taxels (12-bit, saturating, 200 Hz,
    the block settling between them) the peak-over-probe ratio is too noisy to assert here — the app reports it."""
    lab, client, prof = lab_client
    hybrid = _grasp(lab, client, prof, "rigid_block", "", TrialConfig(controller="hybrid", force_n=20.0))
    force = _grasp(lab, client, prof, "rigid_block", "", TrialConfig(controller="force", force_n=20.0))
    assert not hybrid.error and not force.error, (hybrid.error, force.error)
    for out in (hybrid, force):
        assert out.features is not None and abs(out.features.p_steady_m - 0.05) < 0.002  # a rigid 5 cm block
        assert out.steady_force_n > 1.0 and out.peak_force_n >= out.steady_force_n
    assert hybrid.switch_latency_s is not None and hybrid.switch_latency_s < 0.1  # switched once, promptly
    assert force.switch_latency_s is None  # one command from the start: nothing to switch


def test_container_trial_gives_the_six_features(lab_client) -> None:  # type: ignore[no-untyped-def]
    # the same app on seed 002's tactile fingers and on seed 004's MX-28 jaw (force from the servo's load)
    lab, client, prof = lab_client
    out = _grasp(lab, client, prof, "water_bottle", "empty_open", TrialConfig(force_n=20.0), yaw_rad=0.7)
    assert out.features is not None, out.error
    f = out.features
    assert 0.06 < f.p_first_m < 0.07  # first contact at the 65 mm bottle's width, not where the approach began
    assert f.p_steady_m < f.p_first_m and f.dt_s > 0 and f.f_steady_n > 0
    assert np.all(np.isfinite(f.vector()))
    # the full closed bottle (liquid and a gas spring) yields least, and the fingers neither pass it nor eject it
    full = _grasp(lab, client, prof, "water_bottle", "full_closed", TrialConfig(force_n=20.0))
    assert full.features is not None, full.error
    assert 0.06 < full.features.p_steady_m <= full.features.p_first_m < 0.07
    assert full.features.p_first_m - full.features.p_steady_m < 0.5 * (f.p_first_m - f.p_steady_m)
