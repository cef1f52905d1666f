"""Seed 002 §5.4 data cleaning on plain arrays."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.perception.tactile_test import clean_tactile_test, clean_tactile_tests, peak_row_index


def test_the_row_with_the_highest_sum_represents_the_test() -> None:
    rng = np.random.default_rng(0)
    m = rng.uniform(0, 1, (30, 14))
    m[17] += 0.6  # not the largest single taxel anywhere, but the largest sum
    m[3, 5] = 5.0  # a single spike: its row sum (≈ 12) stays below row 17's (≈ 15.4)
    assert m[3].sum() < m[17].sum()
    assert peak_row_index(m) == 17
    np.testing.assert_array_equal(clean_tactile_test(m), m[17])


def test_cleaning_returns_a_copy_and_stacks_tests() -> None:
    m = np.zeros((4, 14))
    m[2] = 1.0
    v = clean_tactile_test(m)
    v[0] = 9.0
    assert m[2, 0] == 1.0
    out = clean_tactile_tests([m, m * 2])
    assert out.shape == (2, 14) and out[1, 0] == 2.0


def test_nan_taxels_count_as_zero() -> None:
    m = np.ones((3, 14))
    m[1] = 2.0
    m[1, 0] = np.nan
    assert peak_row_index(m) == 1


@pytest.mark.parametrize("bad", [np.zeros((5, 13)), np.zeros((0, 14)), np.zeros(14), np.full((2, 14), np.nan)])
def test_bad_shapes_are_refused_with_a_reason(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="tactile test"):
        clean_tactile_test(bad)
