"""apps/adjective_trial.py's clock handling on plain arrays: frames stamped with the servo time current at arrival."""

from __future__ import annotations

import numpy as np

from touchstack.apps.adjective_trial import _resample, spread_ties


def test_frames_read_under_one_servo_time_spread_to_the_next() -> None:
    t = np.array([0.0, 0.01, 0.01, 0.01, 0.04, 0.05, 0.05])
    out = spread_ties(t)
    assert np.allclose(out, [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.05])  # the last run has no next time
    assert np.all(np.diff(out[:-1]) > 0)
    assert np.array_equal(spread_ties(np.array([0.0, 0.1, 0.2])), [0.0, 0.1, 0.2])


def test_a_peak_among_tied_frames_survives_resampling() -> None:
    # a squeeze's PDC rising to its set point, read three frames at a time while the servo time stood still
    true_t = np.arange(0.0, 0.5, 0.01)
    pdc = np.minimum(600.0 * true_t, 150.0) * (true_t <= 0.25) + 150.0 * (true_t > 0.25) * np.exp(-(true_t - 0.25) * 40)
    seen = np.repeat(true_t[::3], 3)[: len(true_t)]  # arrival stamps: ties in threes
    grid = np.arange(0.0, 0.48, 0.01)
    tied = _resample(seen, pdc[:, None], grid)[:, 0]
    spread = _resample(spread_ties(seen), pdc[:, None], grid)[:, 0]
    assert spread.max() >= 150.0 - 10
    assert tied.max() < spread.max()  # the ties lose frames; the spread keeps them
