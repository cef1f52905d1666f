"""Tactile-image features on plain arrays: rasterised contacts with exactly known area, centroid and edge line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from touchstack.perception.tactile_image import angle_difference_rad, contact_features, frame_features

PITCH = (2.3e-3, 2.3e-3)  # seed 003's 8 × 5 matrix, 2.3 mm cells
CELL_A = PITCH[0] * PITCH[1]


def strip_image(rows: int, cols: int, *, length_m: float, width_m: float, angle_rad: float,
                centre_m: tuple[float, float], pressure_pa: float, sub: int = 24) -> tuple[np.ndarray, float]:
    """Cell-mean pressure of a uniform rectangular contact (what a resistive cell reads), by supersampling each cell;
    returns the image and the true contact area inside the pad."""
    u = (np.arange(sub) + 0.5) / sub - 0.5
    img = np.zeros((rows, cols))
    d = np.array([math.cos(angle_rad), math.sin(angle_rad)])
    n = np.array([-d[1], d[0]])
    for r in range(rows):
        for c in range(cols):
            x = c * PITCH[1] + u[None, :] * PITCH[1]
            y = r * PITCH[0] + u[:, None] * PITCH[0]
            rx, ry = x - centre_m[0], y - centre_m[1]
            along, across = rx * d[0] + ry * d[1], rx * n[0] + ry * n[1]
            inside = (np.abs(along) <= length_m / 2) & (np.abs(across) <= width_m / 2)
            img[r, c] = inside.mean()
    return img * pressure_pa, float(img.sum() * CELL_A)


def test_no_contact() -> None:
    f = contact_features(np.zeros((8, 5)), PITCH)
    assert not f.in_contact and f.area_m2 == 0 and f.force_n == 0 and math.isnan(f.edge_angle_rad)


def test_uniform_block_area_force_pressure_centroid() -> None:
    img = np.zeros((8, 5))
    img[2:5, 1:4] = 20e3
    f = contact_features(img, PITCH)
    assert f.mask.sum() == 9
    assert f.area_m2 == pytest.approx(9 * CELL_A)
    assert f.force_n == pytest.approx(9 * CELL_A * 20e3)
    assert f.mean_pressure_pa == pytest.approx(20e3) and f.max_pressure_pa == 20e3
    assert f.centroid_m == pytest.approx((2 * 2.3e-3, 3 * 2.3e-3))
    assert f.elongation == pytest.approx(1.0)
    # block rows 2..4 (above the centre row 3.5 partly), cols 1..3 (centre col 2 split)
    assert sum(f.quadrant_area_m2) == pytest.approx(f.area_m2)
    assert f.quadrants_in_contact == 4


ANGLES_DEG = [0.0, 15.0, 30.0, -20.0, 45.0, 60.0, 75.0, 90.0, -60.0]


@pytest.mark.parametrize("angle_deg", ANGLES_DEG)
def test_one_cm_edge_across_matrix_area_and_orientation_within_one_texel(angle_deg: float) -> None:
    """The issue's acceptance check on the perception side: a 1 cm wide edge (a book 1 cm thick) pressed across the
    8 × 5 matrix. Area within one cell area of the truth; orientation such that the line's end points across the
    1 cm move less than one cell."""
    rows, cols = 8, 5
    centre = ((cols - 1) * PITCH[1] / 2, (rows - 1) * PITCH[0] / 2 + 1e-3)
    img, true_area = strip_image(rows, cols, length_m=60e-3, width_m=10e-3, angle_rad=math.radians(angle_deg),
                                 centre_m=centre, pressure_pa=40e3)
    f = contact_features(img, PITCH)
    assert abs(f.area_m2 - true_area) <= CELL_A, (f.area_mm2, true_area * 1e6)
    assert angle_difference_rad(f.edge_angle_rad, math.radians(angle_deg)) <= math.atan(PITCH[0] / 10e-3)
    assert f.force_n == pytest.approx(true_area * 40e3, rel=0.01)  # cells covered < 2.5 % fall below threshold


@pytest.mark.parametrize("angle_deg", ANGLES_DEG)
@pytest.mark.parametrize("width_mm", [0.5, 1.5, 3.0])
def test_one_cm_long_thin_edge_orientation_within_one_texel(angle_deg: float, width_mm: float) -> None:
    """A 1 cm long edge line (narrower than or about a cell): orientation within one texel along its length, the
    line through its centre; the area is bounded by the resolution limit (between truth and cell count)."""
    rows, cols = 8, 5
    length = 10e-3
    centre = ((cols - 1) * PITCH[1] / 2, (rows - 1) * PITCH[0] / 2)
    img, true_area = strip_image(rows, cols, length_m=length, width_m=width_mm * 1e-3,
                                 angle_rad=math.radians(angle_deg), centre_m=centre, pressure_pa=40e3)
    f = contact_features(img, PITCH, threshold_pa=1e3)
    assert angle_difference_rad(f.edge_angle_rad, math.radians(angle_deg)) <= math.atan(PITCH[0] / length)
    assert math.dist(f.edge_point_m, centre) <= PITCH[0] / 2
    assert true_area - 1e-12 <= f.area_m2 <= f.mask_area_m2 + 1e-12
    assert f.force_n == pytest.approx(true_area * 40e3, rel=0.05)  # the lost part is below the threshold


def test_edge_position_relative_to_bottom() -> None:
    rows, cols = 8, 5
    y_edge = 2 * 2.3e-3  # along row 2
    img, _ = strip_image(rows, cols, length_m=20e-3, width_m=2.3e-3, angle_rad=0.0,
                         centre_m=(2 * 2.3e-3, y_edge), pressure_pa=30e3)
    f = contact_features(img, PITCH)
    assert abs(f.edge_angle_rad) < 1e-6 and f.elongation > 5
    bottom = (rows - 1) * PITCH[0]
    assert f.edge_offset_to_bottom_m(bottom) == pytest.approx(bottom - y_edge, abs=1e-6)
    assert f.quadrant_area_m2[2] == 0 and f.quadrant_area_m2[3] == 0  # nothing on the bottom half


def test_pressure_weighting_and_threshold() -> None:
    img = np.full((8, 5), 500.0)  # below the 1 kPa default threshold: noise floor, not contact
    img[7, 2] = 60e3
    img[7, 1] = img[7, 3] = 30e3
    f = contact_features(img, PITCH)
    assert f.mask.sum() == 3 and f.max_pressure_pa == 60e3
    assert f.force_n == pytest.approx(120e3 * CELL_A)
    assert f.centroid_m[0] == pytest.approx(2 * 2.3e-3)
    # no interior cell: the peak stands for a fully covered cell, so the two flanks count half
    assert f.area_m2 == pytest.approx(2 * CELL_A)
    assert contact_features(img, PITCH, threshold_pa=100.0).mask.all()


def test_frame_features_per_matrix_and_shape_errors() -> None:
    a, b = np.zeros((14, 6)), np.zeros((13, 6))
    b[3, 3] = 5e3
    fs = frame_features([a, b], [(3.4e-3, 3.4e-3)] * 2)
    assert [f.in_contact for f in fs] == [False, True]
    with pytest.raises(ValueError):
        contact_features(np.zeros(5), PITCH)
    with pytest.raises(ValueError):
        frame_features([a], [])


def test_edges_at_random_angles_and_offsets() -> None:
    """Both edge kinds, 60 random poses each (seeded): the one-texel bounds hold everywhere, not just at nice angles."""
    rng = np.random.default_rng(3)
    rows, cols = 8, 5
    base = ((cols - 1) * PITCH[1] / 2, (rows - 1) * PITCH[0] / 2)
    worst_wide, worst_thin = 0.0, 0.0
    for _ in range(60):
        ang = rng.uniform(-math.pi / 2, math.pi / 2)
        off = rng.uniform(-1.5e-3, 1.5e-3, 2)
        centre = (base[0] + off[0], base[1] + off[1])
        img, true_area = strip_image(rows, cols, length_m=60e-3, width_m=10e-3, angle_rad=ang, centre_m=centre,
                                     pressure_pa=40e3, sub=12)
        f = contact_features(img, PITCH)
        assert abs(f.area_m2 - true_area) <= CELL_A
        worst_wide = max(worst_wide, angle_difference_rad(f.edge_angle_rad, ang))
        img, _ = strip_image(rows, cols, length_m=10e-3, width_m=1.5e-3, angle_rad=ang, centre_m=centre,
                             pressure_pa=40e3, sub=12)
        worst_thin = max(worst_thin, angle_difference_rad(contact_features(img, PITCH).edge_angle_rad, ang))
    assert worst_wide <= math.atan(PITCH[0] / 10e-3), math.degrees(worst_wide)
    assert worst_thin <= math.atan(PITCH[0] / 10e-3), math.degrees(worst_thin)
