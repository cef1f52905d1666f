"""Seed 000 perception on plain arrays with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.control.grasp import GripperSample, SwitchingGrasp, WristRoll
from touchstack.perception.container import (
    NoContactError,
    first_contact_index,
    grasp_features,
    highpass_feature,
    highpass_norm,
)
from touchstack.perception.decision_tree import cross_validate, holdout_evaluate


def _squeeze(t_contact: float = 1.0, p0: float = 0.06, depth: float = 0.01, tau: float = 0.3, f_end: float = 20.0):
    t = np.arange(0, 4, 0.01)
    p = np.where(t < t_contact, 0.08 - 0.02 * t / t_contact, p0 - depth * (1 - np.exp(-(t - t_contact) / tau)))
    f = np.where(t < t_contact, 0.0, f_end * (1 - np.exp(-(t - t_contact) / (tau / 3))))
    return t, p, f


def test_grasp_features_find_contact_and_rest() -> None:
    t, p, f = _squeeze()
    g = grasp_features(t, p, f, contact_threshold_n=0.5, velocity_threshold_m_s=0.001)
    assert g.t_first_s == pytest.approx(1.01, abs=0.02)
    assert g.p_first_m == pytest.approx(0.06, abs=5e-4)
    # |ṗ| = depth/tau·exp(-Δt/tau) < 1 mm/s  ⇔  Δt > tau·ln(depth/(tau·V)) = 0.3·ln(33.3) ≈ 1.05 s
    assert g.dt_s == pytest.approx(1.05, abs=0.08)
    assert g.p_steady_m < g.p_first_m and g.dp_dt_m_s < 0 < g.df_dt_n_s
    assert g.vector().shape == (6,)


def test_first_contact_needs_both_fingers() -> None:
    f = np.array([[0, 0], [1.0, 0.0], [1.0, 0.2], [1.0, 0.7]])
    assert first_contact_index(f, 0.5) == 3
    with pytest.raises(NoContactError):
        first_contact_index(np.zeros(5), 0.5)


def test_switching_grasp_switches_once_on_contact() -> None:
    ctl = SwitchingGrasp(velocity_m_s=0.01, force_n=23.0, contact_threshold_n=0.3)
    cmd, ctl = ctl.step(GripperSample(0.0, 0.08, -0.01, (0.0, 0.0)))
    assert cmd.mode == "velocity" and cmd.value < 0 and cmd.effort_limit_n == 23.0
    cmd, ctl = ctl.step(GripperSample(0.5, 0.06, -0.01, (0.5, 0.1)))
    assert cmd.mode == "velocity"  # one finger alone is not contact
    cmd, ctl = ctl.step(GripperSample(0.6, 0.06, -0.01, (0.5, 0.4), effort_n=3.0))
    # seamless: the force command starts at what the motor applied at the switch ...
    assert cmd.mode == "effort" and cmd.value == pytest.approx(3.0) and ctl.switched_at_s == 0.6
    assert cmd.effort_limit_n == 23.0
    # ... and rises to the probe over force_rise_s of device time, whatever the sensed force does meanwhile
    cmd, ctl = ctl.step(GripperSample(0.6 + ctl.force_rise_s / 2, 0.06, 0.0, (0.0, 0.0), effort_n=9.0))
    assert cmd.mode == "effort" and cmd.value == pytest.approx(13.0)  # latched, halfway from 3 to 23
    cmd, ctl = ctl.step(GripperSample(0.6 + 2 * ctl.force_rise_s, 0.06, 0.0, (20.0, 20.0), effort_n=23.0))
    assert cmd.value == 23.0


def test_switching_grasp_without_a_rise_steps_to_the_probe() -> None:
    ctl = SwitchingGrasp(velocity_m_s=0.01, force_n=20.0, force_rise_s=0.0)
    cmd, ctl = ctl.step(GripperSample(1.0, 0.06, -0.01, (0.5, 0.5), effort_n=2.0))
    assert cmd.mode == "effort" and cmd.value == 20.0
    # an effort reading above the probe (a spike at impact) does not start the rise above it
    ctl = SwitchingGrasp(force_n=20.0)
    cmd, ctl = ctl.step(GripperSample(1.0, 0.06, -0.01, (0.5, 0.5), effort_n=35.0))
    assert cmd.value == 20.0


def test_wrist_roll_frequency() -> None:
    roll = WristRoll(frequency_hz=0.6, amplitude_rad=0.5)
    assert roll.angle_rad(1 / 2.4) == pytest.approx(0.5)


def test_back_and_forth_roll_cruises_and_reverses_at_its_acceleration_limit() -> None:
    roll = WristRoll(frequency_hz=0.6, amplitude_rad=0.6, profile="back_and_forth", max_acceleration_rad_s2=20.0)
    t = np.arange(0.0, 5.0, 1e-4)
    q = np.array([roll.angle_rad(x) for x in t])
    qd, qdd = np.gradient(q, t), np.gradient(np.gradient(q, t), t)
    assert q[0] == pytest.approx(0.0)
    assert q.max() == pytest.approx(0.6, abs=1e-6) and q.min() == pytest.approx(-0.6, abs=1e-6)
    assert np.abs(qdd[5:-5]).max() < 20.0 * 1.01  # reversals at the limit, never above
    assert roll.angle_rad(1 / 0.6 + 0.3) == pytest.approx(roll.angle_rad(0.3))  # periodic at 0.6 Hz
    cruise = np.abs(qd)[(np.abs(q) < 0.3)]
    assert cruise.max() - cruise.min() < 1e-6  # a constant rate through the middle
    with pytest.raises(ValueError, match="needs at least"):
        WristRoll(frequency_hz=0.6, amplitude_rad=0.6, profile="back_and_forth", max_acceleration_rad_s2=5.0)


def test_highpass_removes_slow_motion_keeps_spikes() -> None:
    fs = 100.0
    t = np.arange(0, 10, 1 / fs)
    slow = 5 + 0.3 * np.sin(2 * np.pi * 0.6 * t)  # the roll itself shifts the grip force a little
    taxels = np.column_stack([slow, slow * 0.5])
    spikes = taxels.copy()
    for t0 in (0.8, 1.6, 2.5, 3.3, 4.1, 5.0, 5.8, 6.6, 7.5, 8.3):  # each roll reversal: a ringing slosh transient
        tt = t[t >= t0][:30] - t0
        spikes[int(t0 * fs): int(t0 * fs) + len(tt), :] += (np.exp(-tt / 0.08) * np.sin(2 * np.pi * 15 * tt))[:, None]
    _, s_dry = highpass_feature(t, taxels)
    _, s_wet = highpass_feature(t, spikes)
    # a first-order 5 Hz high-pass passes a 0.6 Hz roll at |H| ≈ 0.6/5: an order of magnitude down, not zero
    assert s_dry < 0.1 * np.linalg.norm(taxels, axis=1).std() and s_wet > 3 * s_dry
    assert highpass_norm(t, taxels).shape == (len(t),)
    with pytest.raises(ValueError, match="Nyquist"):
        highpass_feature(t[::20], taxels[::20], cutoff_hz=5.0)


def test_tree_cross_validation_separates_separable_classes() -> None:
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.normal(0, 0.1, (30, 2)), rng.normal(1, 0.1, (30, 2))])
    y = ["empty"] * 30 + ["full"] * 30
    ev = cross_validate(x, y)
    assert ev.recognition_rate > 0.95 and ev.confusion.sum() == 60
    ev2 = holdout_evaluate(x[::2], np.array(y)[::2], x[1::2], np.array(y)[1::2])
    assert ev2.recognition_rate > 0.95
    # labels carry no information: the tree must not find any
    ev3 = cross_validate(rng.normal(0, 1, (60, 2)), rng.permutation(y))
    assert ev3.recognition_rate < 0.8


def test_wrist_roll_ramp_starts_from_rest_then_follows_the_roll() -> None:
    for profile in ("sine", "back_and_forth"):
        plain = WristRoll(frequency_hz=0.6, amplitude_rad=0.6, profile=profile)
        ramped = WristRoll(frequency_hz=0.6, amplitude_rad=0.6, profile=profile, ramp_s=1.0)
        t = np.arange(0.0, 3.0, 1e-4)
        q = np.array([ramped.angle_rad(x) for x in t])
        qd = np.gradient(q, t)
        assert q[0] == 0.0 and abs(qd[1]) < 1e-3  # at rest at the start
        assert abs(np.gradient([plain.angle_rad(x) for x in t[:3]], t[:3])[0]) > 1.0  # the plain roll jumps to speed
        assert np.abs(np.diff(qd)).max() < 0.01  # no step in rate anywhere
        late = t >= 1.0
        assert np.allclose(q[late], [plain.angle_rad(x) for x in t[late]])
