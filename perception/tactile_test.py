"""Seed 002's tactile-data cleaning (§5.4, Fig. 5.7): a tactile test gives a matrix of 14 columns (one per taxel)
and one row per sample; the row whose values add up to the highest number represents the test.

Pure numpy: takes the (N, 14) force matrix a driver recorded, returns the 14-vector the classifiers train on.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
TAXELS = 14


def peak_row_index(forces_n: ArrayLike) -> int:
    """Index of the sample whose taxel forces sum highest (the first one on a tie). NaN taxels (a frame the driver
    could not fill) count as 0 in the sum, so one missing value cannot make a row win or lose."""
    m = _matrix(forces_n)
    return int(np.argmax(np.nansum(m, axis=1)))


def clean_tactile_test(forces_n: ArrayLike) -> FloatArray:
    """The (14,) vector representing one tactile test: the row of ``forces_n`` (N, 14) with the highest sum."""
    m = _matrix(forces_n)
    row: FloatArray = m[peak_row_index(m)].copy()
    return row


def clean_tactile_tests(tests: list[ArrayLike]) -> FloatArray:
    """(T, 14): one cleaned vector per test, e.g. the dataset of one object state."""
    return np.stack([clean_tactile_test(t) for t in tests]) if tests else np.zeros((0, TAXELS))


def _matrix(forces_n: ArrayLike) -> FloatArray:
    m = np.asarray(forces_n, dtype=np.float64)
    if m.ndim != 2 or m.shape[1] != TAXELS:
        raise ValueError(f"a tactile test is an (N, {TAXELS}) matrix of taxel forces; got shape {m.shape}")
    if m.shape[0] == 0:
        raise ValueError("a tactile test without samples cannot be cleaned; did the stream deliver frames?")
    if np.isnan(m).all(axis=1).all():
        raise ValueError("every sample of this tactile test is NaN")
    return m
