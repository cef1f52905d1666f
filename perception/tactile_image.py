"""Contact features of one tactile matrix image — what seed 003's force/pressure controller reads.

Input is a (rows, cols) pressure image in Pa (calibrated texels) and the cell pitch. The pad frame is the one of
``touchstack.drivers.frames.PadGeometry``: cell (r, c) has its centre at ``origin + (c * pitch_col, r * pitch_row)``,
x along columns, y along rows. "Bottom" of the sensor is the last row (largest y) unless the caller says otherwise.

Area. A resistive cell reads the mean pressure over its area, so a cell half covered by a contact at pressure p reads
p/2. The effective contact area is therefore Σ A_cell · min(1, p_i / p_full), where p_full is the pressure of fully
covered cells, estimated as the median over interior cells — cells whose in-pad 4-neighbours all carry at least half the peak
pressure — or the maximum when there is none (a contact line about a cell wide or thinner). ``mask_area_m2`` is the plain cell count.

Edge line. For a line-like contact (a book's top edge on the fingertip) the principal axis of the coverage-weighted
cell centres; for a wide one (a 1 cm bar across the pad) the direction of the contact's straight boundaries. It passes
through the coverage centroid. A round blob has no edge: its angle is then arbitrary (``elongation`` near 1 and no
straight boundary); callers should look at ``elongation`` and the mask before steering by it.

Resolution limit: a contact narrower than a cell lights cells partially and nothing tells its width from its
pressure, so its area is reported as if the most-pressed cell were fully covered (an upper bound).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: default contact threshold: 1 kPa, about 4 % of the emulated DSA cell's half-scale pressure
DEFAULT_THRESHOLD_PA = 1_000.0
#: cells at or above this fraction of the peak pressure are candidates for the fully-covered interior
STRONG_FRACTION = 0.5
#: a contact with interior cells is still treated as a line (principal axis) above this elongation
LINE_ELONGATION_NO_INTERIOR = 4.0


@dataclass(frozen=True)
class ContactFeatures:
    mask: BoolArray  # (rows, cols) cells in contact
    area_m2: float  # effective contact area (partial cell coverage counted)
    mask_area_m2: float  # cells in contact × cell area
    force_n: float  # resulting normal force Σ p_i · A_cell
    mean_pressure_pa: float  # force over effective contact area
    max_pressure_pa: float
    centroid_m: tuple[float, float]  # pressure-weighted, pad frame (x, y); NaN without contact
    edge_angle_rad: float  # edge line direction from the pad x axis (columns), in (-π/2, π/2]; NaN without contact
    edge_point_m: tuple[float, float]  # a point on the edge line (the coverage centroid)
    elongation: float  # √(λ_major / λ_minor) of the contact's second moments; inf for a one-cell-wide line
    quadrant_area_m2: tuple[float, float, float, float]  # (top-left, top-right, bottom-left, bottom-right)
    pad_centre_m: tuple[float, float]

    @property
    def in_contact(self) -> bool:
        return bool(self.mask.any())

    @property
    def area_mm2(self) -> float:
        return self.area_m2 * 1e6

    @property
    def edge_direction(self) -> tuple[float, float]:
        return math.cos(self.edge_angle_rad), math.sin(self.edge_angle_rad)

    def edge_y_at_m(self, x_m: float) -> float:
        """y of the edge line at column position ``x_m`` (NaN for a vertical line or no contact)."""
        c = math.cos(self.edge_angle_rad)
        if not self.in_contact or abs(c) < 1e-9:
            return math.nan
        return self.edge_point_m[1] + (x_m - self.edge_point_m[0]) * math.tan(self.edge_angle_rad)

    def edge_offset_to_bottom_m(self, bottom_y_m: float) -> float:
        """How far the edge line (at the pad's centre column) is above the sensor's bottom line ``y = bottom_y_m``:
        the translation seed 003 commands to bring the first contact to the bottom of the sensor."""
        return bottom_y_m - self.edge_y_at_m(self.pad_centre_m[0])

    @property
    def quadrants_in_contact(self) -> int:
        return sum(a > 0.0 for a in self.quadrant_area_m2)


def cell_centres_m(rows: int, cols: int, pitch_m: tuple[float, float],
                   origin_m: tuple[float, float] = (0.0, 0.0)) -> tuple[FloatArray, FloatArray]:
    """x (along columns) and y (along rows) of every cell centre, each (rows, cols)."""
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    return (origin_m[0] + c * pitch_m[1]).astype(np.float64), (origin_m[1] + r * pitch_m[0]).astype(np.float64)


def _interior(mask: BoolArray) -> BoolArray:
    """Contact cells whose 4-neighbours inside the pad are all in contact."""
    padded = np.pad(mask, 1, constant_values=True)  # outside the pad does not disqualify a cell
    inner = mask.copy()
    inner &= padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
    return inner


def contact_features(pressure_pa: NDArray[np.floating], pitch_m: tuple[float, float], *,
                     origin_m: tuple[float, float] = (0.0, 0.0),
                     threshold_pa: float = DEFAULT_THRESHOLD_PA) -> ContactFeatures:
    """Features of one matrix. ``pitch_m`` is (row pitch, column pitch) as in PadGeometry."""
    p = np.asarray(pressure_pa, dtype=np.float64)
    if p.ndim != 2:
        raise ValueError(f"pressure image must be 2-D (rows, cols), got shape {p.shape}")
    rows, cols = p.shape
    cell_area = pitch_m[0] * pitch_m[1]
    xs, ys = cell_centres_m(rows, cols, pitch_m, origin_m)
    centre = (origin_m[0] + (cols - 1) * pitch_m[1] / 2, origin_m[1] + (rows - 1) * pitch_m[0] / 2)
    mask = p > threshold_pa
    nan2 = (math.nan, math.nan)
    if not mask.any():
        return ContactFeatures(mask, 0.0, 0.0, 0.0, 0.0, float(max(p.max(initial=0.0), 0.0)), nan2, math.nan, nan2,
                               math.nan, (0.0, 0.0, 0.0, 0.0), centre)
    pc = np.where(mask, p, 0.0)
    # interior cells: their neighbours carry at least half the peak too (a low threshold would let the elastomer's
    # spread around a thin line count as contact and make the line's own partly covered cells look interior)
    inner = _interior(pc >= STRONG_FRACTION * pc.max())
    p_full = float(np.median(pc[inner])) if inner.any() else float(pc.max())
    coverage = np.clip(pc / p_full, 0.0, 1.0)
    area = float(coverage.sum() * cell_area)
    force = float(pc.sum() * cell_area)
    w = pc / pc.sum()
    centroid = (float((w * xs).sum()), float((w * ys).sum()))
    # edge line. A line-like contact (no fully covered interior cell, or very elongated): its principal axis from the coverage-weighted second
    # moments (pressure would bias it toward the harder-pressed end). A wide contact (a 1 cm bar, a book's top
    # face): the direction of its boundaries, from the structure tensor of the coverage image's Sobel gradient,
    # which is blind to the sign of the gradient, so both edges of a bar agree.
    wc = coverage / coverage.sum()
    mx, my = float((wc * xs).sum()), float((wc * ys).sum())
    dx, dy = xs - mx, ys - my
    cxx, cyy, cxy = float((wc * dx * dx).sum()), float((wc * dy * dy).sum()), float((wc * dx * dy).sum())
    half_trace, det_term = (cxx + cyy) / 2, math.hypot((cxx - cyy) / 2, cxy)
    lam_major, lam_minor = half_trace + det_term, max(half_trace - det_term, 0.0)
    elong = math.inf if lam_minor <= 1e-18 * max(lam_major, 1e-30) else math.sqrt(lam_major / lam_minor)
    if not inner.any() or elong >= LINE_ELONGATION_NO_INTERIOR:
        angle = 0.5 * math.atan2(2 * cxy, cxx - cyy)
    else:
        gx = ndimage.sobel(coverage, axis=1, mode="nearest") / pitch_m[1]
        gy = ndimage.sobel(coverage, axis=0, mode="nearest") / pitch_m[0]
        jxx, jyy, jxy = float((gx * gx).sum()), float((gy * gy).sum()), float((gx * gy).sum())
        angle = 0.5 * math.atan2(2 * jxy, jxx - jyy) + math.pi / 2  # gradient is the edge's normal
    angle = math.remainder(angle, math.pi)
    if angle <= -math.pi / 2:
        angle += math.pi
    # quadrants split by the pad's centre lines; cells on a centre line count half to each side
    sx = np.sign(np.round((xs - centre[0]) / pitch_m[1], 6))
    sy = np.sign(np.round((ys - centre[1]) / pitch_m[0], 6))
    quads = []
    for qy in (-1, 1):  # top (small y) first
        for qx in (-1, 1):
            fx = np.where(sx == qx, 1.0, np.where(sx == 0, 0.5, 0.0))
            fy = np.where(sy == qy, 1.0, np.where(sy == 0, 0.5, 0.0))
            quads.append(float((coverage * fx * fy).sum() * cell_area))
    return ContactFeatures(
        mask=mask, area_m2=area, mask_area_m2=float(mask.sum() * cell_area), force_n=force,
        mean_pressure_pa=force / area, max_pressure_pa=float(p.max()), centroid_m=centroid,
        edge_angle_rad=angle, edge_point_m=(mx, my), elongation=elong,
        quadrant_area_m2=(quads[0], quads[1], quads[2], quads[3]), pad_centre_m=centre)


def frame_features(images: Sequence[NDArray[np.floating]], pitches_m: Sequence[tuple[float, float]], *,
                   threshold_pa: float = DEFAULT_THRESHOLD_PA) -> list[ContactFeatures]:
    """:func:`contact_features` of every matrix of a frame."""
    if len(images) != len(pitches_m):
        raise ValueError(f"{len(images)} images but {len(pitches_m)} pitches")
    return [contact_features(img, pitch, threshold_pa=threshold_pa) for img, pitch in zip(images, pitches_m)]


def angle_difference_rad(a_rad: float, b_rad: float) -> float:
    """Smallest difference between two line orientations (lines have no direction: modulo π)."""
    d = (a_rad - b_rad) % math.pi
    return min(d, math.pi - d)
