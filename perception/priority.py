"""Seed 004 §V: packing priority from vision size and tactile grasp pressure.

Delicate objects lie below the line P_g = 864 − 0.564·A (Pa, A the top-view bounding-box area in cm²) and above the
rigid-object threshold P_g = 134 Pa (rigid items barely press the soft sensors). The priority score is
p = 0.564·A + P_g; delicate when p < 864 (and P_g > 134). Non-delicate items are packed at once; delicate ones wait
in the buffer and are packed last, in descending priority.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

SLOPE_PA_PER_CM2 = 0.564
INTERCEPT_PA = 864.0
RIGID_THRESHOLD_PA = 134.0


def priority_score(area_cm2: ArrayLike, grasp_pressure_pa: ArrayLike) -> NDArray[np.float64]:
    """p = 0.564·A + P_g (element-wise)."""
    return SLOPE_PA_PER_CM2 * np.asarray(area_cm2, dtype=np.float64) + np.asarray(grasp_pressure_pa, dtype=np.float64)


def is_delicate(area_cm2: ArrayLike, grasp_pressure_pa: ArrayLike) -> NDArray[np.bool_]:
    """Below the boundary (p < 864) and not a rigid item (P_g > 134 Pa)."""
    pg = np.asarray(grasp_pressure_pa, dtype=np.float64)
    return (priority_score(area_cm2, pg) < INTERCEPT_PA) & (pg > RIGID_THRESHOLD_PA)


def grasp_pressure_pa(samples_pa: ArrayLike) -> float:
    """The seed's P_g: the tactile readings averaged over the sensors and over the hold (≈ 1 s of samples).
    ``samples_pa`` is (time, sensors); NaN samples (ADC out of range) are left out."""
    a = np.asarray(samples_pa, dtype=np.float64)
    if a.size == 0 or np.isnan(a).all():
        raise ValueError("no valid pressure samples to average")
    return float(np.nanmean(a))


@dataclass(frozen=True)
class PackDecision:
    score: float
    delicate: bool
    pack_now: bool  # False: put it in the buffer


def decide(area_cm2: float, grasp_pressure: float) -> PackDecision:
    score = float(priority_score(area_cm2, grasp_pressure))
    delicate = bool(is_delicate(area_cm2, grasp_pressure))
    return PackDecision(score, delicate, not delicate)


def buffer_order(scores: ArrayLike) -> NDArray[np.int64]:
    """Indices of buffered items in packing order: descending priority score."""
    return np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable").astype(np.int64)
