"""Seed 004 grasp/release state machine on plain arrays (synthetic jaw-servo traces)."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.control.soft_gripper import Phase, SoftGripperController, SoftGripperParams

DT = 0.01  # 100 Hz sampling of the jaw servo


def _run(ctrl: SoftGripperController, pos: np.ndarray, load: np.ndarray, t0: float = 0.0) -> list[tuple[float, str]]:
    events = []
    for k, (x, f) in enumerate(zip(pos, load)):
        cmd = ctrl.step(t0 + k * DT, float(x), float(f))
        if cmd.event:
            events.append((t0 + k * DT, cmd.event))
    return events


def _closing_trace(contact_t: float | None, rise_per_s: float, *, v: float = 1.0, rng_seed: int = 0,
                   t_end: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(rng_seed)
    t = np.arange(0, t_end, DT)
    pos = np.minimum(v * t, 2.8)
    load = 0.03 + rng.normal(0, 0.008, t.size)  # friction of the linkage plus noise
    load[t < 0.1] += 0.15 * np.exp(-t[t < 0.1] / 0.03)  # start transient (acceleration)
    if contact_t is not None:
        after = t >= contact_t
        load[after] += np.minimum((t[after] - contact_t) * rise_per_s, 0.6)
        pos[after] = pos[np.argmax(after)] + 0.02 * (1 - np.exp(-(t[after] - contact_t) / 0.05))
    return pos, load


def test_rigid_contact_detected_within_a_few_samples() -> None:
    ctrl = SoftGripperController()
    cmd = ctrl.grasp(0.0)
    assert cmd.jaw is not None and cmd.jaw.position_rad == 2.8 and cmd.fingers is None
    pos, load = _closing_trace(1.2, rise_per_s=20.0)
    events = _run(ctrl, pos, load)
    assert events and events[0][1] == "contact"
    assert 1.2 <= events[0][0] <= 1.2 + 0.05
    assert ctrl.phase in (Phase.CLOSING_FINGERS, Phase.HOLDING)
    assert ctrl.contact_position_rad == pytest.approx(1.2, abs=0.05)


def test_soft_contact_rises_slower_but_is_still_detected() -> None:
    ctrl = SoftGripperController()
    ctrl.grasp(0.0)
    pos, load = _closing_trace(1.0, rise_per_s=2.0)  # a compliant object: the load builds over ~0.3 s
    events = _run(ctrl, pos, load)
    assert events[0][1] == "contact" and 1.0 < events[0][0] < 1.15


def test_contact_halts_jaw_and_closes_fingers() -> None:
    ctrl = SoftGripperController()
    ctrl.grasp(0.0)
    pos, load = _closing_trace(0.8, rise_per_s=20.0)
    cmds = [ctrl.step(k * DT, float(x), float(f)) for k, (x, f) in enumerate(zip(pos, load))]
    hit = next(c for c in cmds if c.event == "contact")
    assert hit.jaw is not None and hit.jaw.position_rad < 1.0  # halted where the contact was, not at 2.8
    assert hit.fingers is not None and hit.fingers.position_rad == ctrl.params.finger_closed_rad
    assert hit.fingers.torque_fraction == ctrl.params.finger_torque_fraction
    assert ctrl.phase is Phase.HOLDING  # fingers had their settle time


def test_no_object_stops_at_max_travel_and_start_transient_is_ignored() -> None:
    ctrl = SoftGripperController()
    ctrl.grasp(0.0)
    pos, load = _closing_trace(None, 0.0)
    events = _run(ctrl, pos, load)
    assert [e for _, e in events] == ["max_travel"]
    assert events[0][0] == pytest.approx(2.78, abs=0.03)


def test_release_ends_when_load_reads_zero_not_on_one_quiet_sample() -> None:
    p = SoftGripperParams()
    ctrl = SoftGripperController(p)
    ctrl.release(0.0)
    t = np.arange(0, 1.0, DT)
    pos = 1.5 - 1.0 * t  # opening at constant velocity
    load = np.clip(0.4 - 0.8 * t, 0, None)  # contact relaxes as the jaws open; reaches zero at 0.5 s
    load[20] = 0.0  # a single noisy zero sample well before the real release
    events = _run(ctrl, pos, load)
    assert events[0][1] == "released"
    assert 0.5 <= events[0][0] <= 0.5 + p.zero_hold_s + 2 * DT
    assert ctrl.phase is Phase.RELEASED


def test_release_stops_at_fully_open_even_if_load_never_clears() -> None:
    ctrl = SoftGripperController()
    ctrl.release(0.0)
    t = np.arange(0, 2.0, DT)
    events = _run(ctrl, np.maximum(1.0 - t, 0.0), np.full(t.size, 0.1))
    assert events[0][1] == "release_limit"


def test_reversed_jaw_direction() -> None:
    # a servo mounted the other way round closes towards smaller angles; loads are given in servo sign
    ctrl = SoftGripperController(SoftGripperParams(jaw_open_rad=0.0, jaw_closed_rad=-2.8))
    ctrl.grasp(0.0)
    pos, load = _closing_trace(1.0, 20.0)
    events = _run(ctrl, -pos, -load)
    assert events[0][1] == "contact"


def test_params_are_checked() -> None:
    with pytest.raises(ValueError):
        SoftGripperParams(jaw_open_rad=1.0, jaw_closed_rad=1.0)
    with pytest.raises(ValueError):
        SoftGripperParams(close_velocity_rad_s=0.0)


def test_spike_between_sparse_samples_is_still_seen() -> None:
    # the host fell behind: 150 ms between samples, longer than the spike window
    ctrl = SoftGripperController()
    ctrl.grasp(0.0)
    for t, x, f in [(0.2, 0.2, 0.03), (0.35, 0.35, 0.03), (0.5, 0.5, 0.03), (0.65, 0.52, 0.7)]:
        cmd = ctrl.step(t, x, f)
    assert cmd.event == "contact"


def test_slow_drift_of_the_load_is_not_a_spike() -> None:
    ctrl = SoftGripperController()
    ctrl.grasp(0.0)
    t = np.arange(0.0, 2.0, DT)
    events = _run(ctrl, np.minimum(t, 2.8), 0.03 + 0.05 * t)  # friction rising 0.05/s as the linkage warms
    assert "contact" not in [e for _, e in events]
