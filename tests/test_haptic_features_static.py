"""Static features of seed 001 §5.1 on synthetic signals with known answers, and on the real raw BioTac recordings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from touchstack.perception import haptic_static as hs

RAW_DIR = Path("/work/shared/data/biotac_penn")


def test_pdc_features_on_a_ramp() -> None:
    # 0..200 counts over 2 s then flat: max 200, slope 100 counts/s, mean known
    x = np.r_[np.linspace(0, 200, 201), np.full(100, 200.0)]
    mx, mean, slope = hs.pdc_features(x)
    assert mx == pytest.approx(200.0)
    assert mean == pytest.approx(x.mean())
    assert slope == pytest.approx(100.0, rel=0.02)


def test_pac_tone_centroid_and_parseval() -> None:
    # a pure tone inside the PAC band, sampled at 2200 Hz and laid out 22 samples per frame
    fs = 2200.0
    t = np.arange(22 * 300) / fs
    x = 50.0 * np.sin(2 * np.pi * 300.0 * t)
    energy, sc, sv, ss, sk = hs.pac_features(x.reshape(-1, 22))
    assert sc == pytest.approx(300.0, abs=2.0)
    assert np.sqrt(sv) < 10.0  # a narrow line
    assert energy == pytest.approx(np.sum(x ** 2) / fs, rel=0.02)  # Parseval: spectral energy = time-domain energy


def test_pac_two_tones_skew_toward_the_weaker_high_tone() -> None:
    fs = 2200.0
    t = np.arange(22 * 400) / fs
    x = 10 * np.sin(2 * np.pi * 100 * t) + 3 * np.sin(2 * np.pi * 700 * t)
    _, sc, sv, ss, sk = hs.pac_features(x.reshape(-1, 22))
    w1, w2 = 100.0, 9.0  # energy weights of the two lines
    want_sc = (w1 * 100 + w2 * 700) / (w1 + w2)
    assert sc == pytest.approx(want_sc, rel=0.02)
    assert sv == pytest.approx((w1 * (100 - want_sc) ** 2 + w2 * (700 - want_sc) ** 2) / (w1 + w2), rel=0.05)
    assert ss > 1.0  # the minority line lies above the centroid


def test_pac_white_noise_centroid_is_mid_band() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(0, 5, 22 * 2000)
    _, sc, _, ss, _ = hs.pac_features(x.reshape(-1, 22))
    assert sc == pytest.approx(550.0, rel=0.03)  # flat spectrum over 0..1100 Hz
    assert abs(ss) < 0.1


@pytest.mark.parametrize("tau_s", [0.5, 3.0, 12.0])
def test_tdc_time_constant_recovers_known_tau(tau_s: float) -> None:
    rng = np.random.default_rng(1)
    t = np.arange(1500) / 100.0  # 15 s segment
    y = 1900.0 + 40.0 * np.exp(-t / tau_s) + rng.normal(0, 0.3, len(t))
    assert hs.tdc_time_constant(y) == pytest.approx(tau_s, rel=0.05)


def test_tdc_time_constant_rising_exponential_and_flat() -> None:
    t = np.arange(1000) / 100.0
    assert hs.tdc_time_constant(2000.0 - 25.0 * np.exp(-t / 2.0)) == pytest.approx(2.0, rel=0.01)
    assert hs.tdc_time_constant(np.full(1000, 1937.0)) == pytest.approx(100.0 * t[-1])  # no decay: upper bound


def test_tac_area_trapezoid() -> None:
    x = np.linspace(0, 10, 101)  # 1 s ramp 0..10 counts: area 5 counts s
    assert hs.tac_area(x) == pytest.approx(5.0)


def test_poly_coefficients_exact_quintic() -> None:
    u = np.linspace(0, 1, 250)
    c = np.array([1.0, -2.0, 3.0, 0.5, -4.0, 2.5])
    y = np.polynomial.polynomial.polyval(u, c)
    np.testing.assert_allclose(hs.poly_coefficients(y), c, atol=1e-8)


def test_electrode_pca_finds_the_dominant_direction() -> None:
    rng = np.random.default_rng(2)
    d1 = rng.normal(size=19)
    d1 /= np.linalg.norm(d1)
    x = np.outer(rng.normal(0, 30, 2000), d1) + rng.normal(0, 0.5, (2000, 19))
    pca = hs.ElectrodePCA.fit(x)
    assert abs(pca.components[0] @ d1) > 0.999
    assert pca.explained_variance_ratio[0] > 0.95


def _synthetic_trial(n: int = 900, tau_s: float = 2.0, seed: int = 0) -> hs.TrialRecording:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    contact = (t > 2.0).astype(float)
    fingers = []
    for k in range(2):
        pdc = 800 + 150 * contact + rng.normal(0, 1, n)
        pac = 2000 + rng.normal(0, 2, (n, 22))
        tdc = 1950 - 20 * contact * (1 - np.exp(-(t - 2.0).clip(0) / tau_s))
        tac = 2030 + rng.normal(0, 1, n)
        el = 3400 + rng.normal(0, 1, (n, 19)) - 60 * contact[:, None] * np.linspace(0.2, 1, 19)
        fingers.append(hs.FingerSignals(pdc, pac, tdc, tac, el))
    state = np.where(t < 2.0, "APPROACH", np.where(t < 5.0, "SQUEEZE_SET_PRESSURE_SLOW", "HOLD_FOR_10_SECONDS"))
    return hs.TrialRecording(tuple(fingers), aperture_m=0.08 - 0.01 * contact, height_m=np.full(n, 0.9),
                             state=state)


def test_extractor_layout_zeroing_and_segments() -> None:
    trial = _synthetic_trial()
    n0 = hs.first_state_frame(trial.state, ["SQUEEZE_SET_PRESSURE_SLOW"])
    assert n0 == 200
    z = hs.zero_by_precontact(trial, n0)
    assert abs(np.mean(z.fingers[0].pdc[:n0])) < 1e-9 and z.fingers[0].tdc[0] == trial.fingers[0].tdc[0]
    phases = ("SQUEEZE_SET_PRESSURE_SLOW", "HOLD_FOR_10_SECONDS")
    seg = hs.segment_by_state(z.state, phases)
    assert seg["HOLD_FOR_10_SECONDS"] == slice(500, 900)
    ex = hs.StaticFeatureExtractor(phases).fit([z], [seg])
    f = ex.transform([z], [seg])
    assert f.shape == (1, 2 * hs.FEATURES_PER_PHASE) and hs.FEATURES_PER_PHASE == 47
    names = ex.names
    assert len(names) == f.shape[1]
    row = dict(zip(names, f[0]))
    assert row["SQUEEZE_SET_PRESSURE_SLOW/finger_0/pdc_mean_counts"] == pytest.approx(150, abs=1)
    assert row["SQUEEZE_SET_PRESSURE_SLOW/finger_1/tdc_time_constant_s"] == pytest.approx(2.0, rel=0.1)
    assert row["HOLD_FOR_10_SECONDS/robot/aperture_min_m"] == pytest.approx(0.07)
    assert row["HOLD_FOR_10_SECONDS/robot/height_range_m"] == pytest.approx(0.0)
    back = hs.StaticFeatureExtractor.from_arrays(phases, ex.to_arrays())
    np.testing.assert_allclose(back.transform([z], [seg]), f)


def test_missing_state_names_the_state() -> None:
    with pytest.raises(ValueError, match="SLIDE_5CM"):
        hs.segment_by_state(np.array(["A", "B"]), ["SLIDE_5CM"])


def test_contact_segmentation_skips_tap_and_bridges_gaps() -> None:
    x = np.zeros(1000)
    x[100:125] = 300  # 0.25 s tap
    x[300:600] = 200
    x[605:640] = 200  # 50 ms dip bridged
    x[800:950] = 150
    segs = hs.segment_by_contact(x)
    assert segs == [slice(300, 640), slice(800, 950)]


def test_static_features_on_real_raw_recording() -> None:
    d = np.load(RAW_DIR / "cork.npz")
    trial = "cork_pdc150_1cm_02"
    fingers = tuple(hs.FingerSignals(*(d[f"{trial}__finger_{k}__{c}"].astype(float)
                                       for c in ("pdc", "pac", "tdc", "tac", "electrodes"))) for k in range(2))
    rec = hs.zero_by_precontact(hs.TrialRecording(fingers), 300)
    segs = hs.segment_by_contact(rec.fingers[0].pdc + rec.fingers[1].pdc)
    assert len(segs) == 2 and segs[0].stop - segs[0].start > 1500  # squeeze-hold-slide, then the second press
    seg = {"contact_1": segs[0], "contact_2": segs[1]}
    ex = hs.StaticFeatureExtractor(("contact_1", "contact_2")).fit([rec], [seg])
    f = dict(zip(ex.names, ex.transform_one(rec, seg)))
    assert 100 < f["contact_1/finger_0/pdc_max_counts"] < 400  # PDC set point 150 above baseline
    assert f["contact_1/finger_0/pac_energy_counts2_s"] > 0
    assert 0 < f["contact_1/finger_0/pac_centroid_hz"] < 1100
    assert np.isnan(f["contact_1/robot/aperture_max_m"])  # no robot channels in these files
    assert ex.pcas["contact_1"].explained_variance_ratio[0] > 0.5
