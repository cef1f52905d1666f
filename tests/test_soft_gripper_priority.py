"""Seed 004 §V priority score on plain arrays."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.perception.priority import (buffer_order, decide, grasp_pressure_pa, is_delicate,
                                            priority_score)


def test_score_formula() -> None:
    assert priority_score(100.0, 300.0) == pytest.approx(0.564 * 100 + 300)
    np.testing.assert_allclose(priority_score([0, 1000], [864, 0]), [864, 564])


def test_delicate_region() -> None:
    area = np.array([100.0, 100.0, 1000.0, 50.0, 0.0])
    pg = np.array([700.0, 100.0, 400.0, 134.0, 863.9])
    # compliant small item; rigid (below 134 Pa); large and firm; exactly at the rigid line; just under the line
    np.testing.assert_array_equal(is_delicate(area, pg), [True, False, False, False, True])
    assert not is_delicate(0.0, 864.0)  # p = 864 exactly is not delicate


def test_decide_and_buffer_order() -> None:
    d = decide(80.0, 500.0)
    assert d.delicate and not d.pack_now and d.score == pytest.approx(545.12)
    assert decide(600.0, 600.0).pack_now
    np.testing.assert_array_equal(buffer_order([300.0, 800.0, 500.0, 800.0]), [1, 3, 2, 0])


def test_grasp_pressure_averages_sensors_and_time_ignoring_nan() -> None:
    samples = np.array([[100.0, 200.0, np.nan], [300.0, 400.0, 500.0]])
    assert grasp_pressure_pa(samples) == pytest.approx(300.0)
    with pytest.raises(ValueError):
        grasp_pressure_pa(np.full((3, 2), np.nan))
