"""Contact → per-taxel force, heat flow, slip vibration: conservation, locality, geometry, physics trends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from touchstack.emulators.contact import (Contact, PadGeometry, SlipVibration, ThermalSkin, contact_area_m2,
                                          taxel_forces_n, taxel_pressures_pa)
from touchstack.emulators.objects import MATERIALS


def pad(rows: int = 5, cols: int = 3, pitch: float = 0.0055, taxel: float = 0.005, shape: str = "rect",
        h: float = 0.002) -> PadGeometry:
    return PadGeometry.from_table("t", {"link": "pad", "rows": rows, "cols": cols, "pitch_m": [pitch, pitch],
                                        "taxel_m": [taxel, taxel], "shape": shape, "elastomer_thickness_m": h})


def c(u: float, v: float, f: float, slip: tuple[float, float, float] = (0, 0, 0), mat: str | None = None,
      body: int = 1) -> Contact:
    return Contact(np.zeros(3), np.array([u, v]), np.array([1.0, 0, 0]), f, np.zeros(3), np.array(slip), body, 0,
                   MATERIALS[mat] if mat else None, None)


def test_layout_and_areas() -> None:
    g = pad()
    assert g.n_taxels == 15 and g.centers_m.shape == (15, 2)
    assert g.centers_m[0] == pytest.approx([-2 * 0.0055, -0.0055])  # row 0 at the palm end, col 0 at -v
    assert g.sample_area_m2.sum() == pytest.approx(15 * 0.005 ** 2)
    hexes = PadGeometry.from_table("b", {"link": "x", "rows": 7, "cols": 1, "pitch_m": [0.0073, 0.0073],
                                         "taxel_m": [0.00808, 0.00808], "shape": "hex"})
    # seed 004's bubbles: 42.4 mm² each; the sampled hexagon mask approximates the exact area within 5 %
    per_taxel = np.bincount(hexes.sample_taxel, weights=hexes.sample_area_m2)
    assert per_taxel == pytest.approx(np.full(7, 42.4e-6), rel=0.01)
    with pytest.raises(ValueError, match="lacks 'rows'"):
        PadGeometry.from_table("x", {"link": "x"})


def test_point_load_lands_on_its_taxel_and_is_conserved() -> None:
    g = pad()
    f = taxel_forces_n(g, [c(0.0, 0.0, 10.0)])
    assert int(np.argmax(f)) == 7  # the centre taxel
    assert f.sum() == pytest.approx(10.0, rel=0.05)  # a little falls into the gaps between footprints
    f2 = taxel_forces_n(g, [c(0.011, 0.0055, 10.0)])
    assert int(np.argmax(f2)) == 4 * 3 + 2  # row 4, col 2
    assert taxel_pressures_pa(g, [c(0.0, 0.0, 10.0)])[7] == pytest.approx(f[7] / 25e-6)


def test_line_contact_spreads_along_the_line_only() -> None:
    g = pad()
    f = taxel_forces_n(g, [c(0.0, -0.008, 5.0), c(0.0, 0.008, 5.0)]).reshape(5, 3)
    assert f[2].min() > 0.25 * f[2].max()  # the whole middle row carries it
    assert f[[0, 1, 3, 4]].max() < 0.05 * f[2].max()


def test_thicker_elastomer_spreads_more_and_off_pad_force_is_lost() -> None:
    thin, thick = pad(h=0.001), pad(h=0.006)
    ft, fk = taxel_forces_n(thin, [c(0, 0, 10)]), taxel_forces_n(thick, [c(0, 0, 10)])
    assert fk[7] < ft[7] and fk.sum() <= ft.sum() + 1e-9
    assert taxel_forces_n(thin, [c(0.05, 0, 10)]).sum() < 1e-6  # 5 cm off the pad
    assert contact_area_m2(thick, [c(0, 0, 10)]) > contact_area_m2(thin, [c(0, 0, 10)])


def test_thermal_skin_cools_faster_on_steel_than_on_foam() -> None:
    dt = 0.001
    steel, foam = ThermalSkin(), ThermalSkin()
    t0 = steel.skin_c
    for _ in range(2000):
        steel.step(dt, 2e-4, MATERIALS["steel"])
        foam.step(dt, 2e-4, MATERIALS["foam"])
    assert steel.skin_c < foam.skin_c < t0
    assert MATERIALS["steel"].effusivity > 50 * MATERIALS["foam"].effusivity
    free = ThermalSkin()
    for _ in range(1000):
        free.step(dt, 0.0, None)
    assert free.skin_c == pytest.approx(t0, abs=1e-6)  # no contact: stays at its steady state


def test_slip_vibration_frequency_is_speed_over_texture_period() -> None:
    dt, v = 1e-4, 0.05
    mat = MATERIALS["denim"]
    vib = SlipVibration(np.random.default_rng(0), broadband=0.0)
    sig = np.array([vib.step(dt, [c(0, 0, 2.0, (0, v, 0), "denim")]) for _ in range(20000)])
    spec = np.abs(np.fft.rfft(sig))
    freqs = np.fft.rfftfreq(len(sig), dt)
    assert freqs[int(np.argmax(spec[1:])) + 1] == pytest.approx(v / mat.texture_period_m, rel=0.02)
    assert np.std(sig) == pytest.approx(mat.roughness * 2.0 * (1 - math.exp(-v / 0.01)) / math.sqrt(2), rel=0.05)
    still = SlipVibration(np.random.default_rng(0))
    assert still.step(dt, [c(0, 0, 2.0, (0, 0, 0), "denim")]) == 0.0
    rough = SlipVibration(np.random.default_rng(0), broadband=0.0)
    r = np.array([rough.step(dt, [c(0, 0, 2.0, (0, v, 0), "sandpaper")]) for _ in range(5000)])
    assert np.std(r) > np.std(sig)  # sandpaper is rougher than denim


def test_rigid_solver_split_does_not_move_the_load_between_taxels() -> None:
    """A cylinder across a 7-taxel row (seed 002's Teensy pad): the rigid solver may load one end of the line, both,
    or add a middle point; the elastomer carries the load over the line that touches either way."""
    g = PadGeometry.from_table("teensy", {"link": "pad", "rows": 7, "cols": 1, "pitch_m": [0.0085, 0.0085],
                                          "taxel_m": [0.007, 0.010], "elastomer_thickness_m": 0.003,
                                          "elastomer_modulus_pa": 5e5})

    def pt(v: float, f: float, gap: float = -1e-5) -> Contact:
        return Contact(np.zeros(3), np.array([-0.001, v]), np.array([1.0, 0, 0]), f, np.zeros(3), np.zeros(3), 1, 0,
                       None, None, gap)

    even = taxel_forces_n(g, [pt(-0.006, 9.0), pt(0.006, 9.0)])
    one_end = taxel_forces_n(g, [pt(-0.006, 18.0), pt(0.006, 0.0)])  # a manifold point the solver left unloaded
    middle = taxel_forces_n(g, [pt(-0.006, 4.0), pt(0.006, 4.0), pt(0.0002, 10.0)])
    assert one_end == pytest.approx(even, rel=1e-6, abs=1e-9)
    assert middle == pytest.approx(even, rel=1e-6, abs=1e-9)
    # an end lifting off the pad shifts the load smoothly, never by a jump
    prev = None
    for gap in np.linspace(0.0, 0.01, 41):
        f = taxel_forces_n(g, [pt(-0.006, 18.0), pt(0.006, 0.0, gap)]).sum()
        if prev is not None:
            assert abs(f - prev) < 0.02 * even.sum()
        prev = f


def test_tilted_face_loads_the_deep_end() -> None:
    """A flat face along the row (a block face-on), one end 1 mm off the pad: the deep end's taxels carry more."""
    g = PadGeometry.from_table("teensy", {"link": "pad", "rows": 7, "cols": 1, "pitch_m": [0.0085, 0.0085],
                                          "taxel_m": [0.007, 0.010], "elastomer_thickness_m": 0.003,
                                          "elastomer_modulus_pa": 5e5})

    def pt(u: float, gap: float) -> Contact:
        return Contact(np.zeros(3), np.array([u, 0.0]), np.array([1.0, 0, 0]), 9.0, np.zeros(3), np.zeros(3), 1, 0,
                       None, None, gap)

    level = taxel_forces_n(g, [pt(-0.025, 0.0), pt(0.025, 0.0)])
    tilted = taxel_forces_n(g, [pt(-0.025, 0.0), pt(0.025, 0.001)])
    assert level[1:6] == pytest.approx(level[1:6].mean(), rel=0.02)  # level: even along the face
    assert tilted[1] > 1.3 * tilted[5] and tilted.sum() == pytest.approx(level.sum(), rel=0.02)
