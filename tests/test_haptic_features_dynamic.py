"""Dynamic (HMM) features of seed 001 §5.2 on synthetic signals whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.perception import haptic_dynamic as hd
from touchstack.perception import haptic_static as hs


def test_resample_keeps_a_linear_ramp_linear() -> None:
    x = np.c_[np.linspace(0, 10, 137), np.linspace(5, -5, 137)]
    r = hd.resample(x, 20)
    np.testing.assert_allclose(r[:, 0], np.linspace(0, 10, 20), atol=1e-9)
    np.testing.assert_allclose(r[:, 1], np.linspace(5, -5, 20), atol=1e-9)


def test_pca_keeps_97_percent_with_two_true_directions() -> None:
    rng = np.random.default_rng(0)
    basis = np.linalg.qr(rng.normal(size=(38, 2)))[0].T
    x = rng.normal(0, [20, 8], (3000, 2)) @ basis + rng.normal(0, 0.05, (3000, 38))
    _, comps, _ = hd.Discretizer.fit_pca(x)
    assert comps.shape == (2, 38)


def test_discretizer_maps_levels_to_distinct_symbols() -> None:
    # a staircase through 4 well-separated levels must use 4 distinct symbols in order
    seq = np.repeat([0.0, 10.0, 20.0, 30.0], 50)[:, None] * np.ones((1, 2))
    d = hd.Discretizer.fit([seq, seq + 0.1], m=20, s=4, seed=0)
    sym = d.transform(seq)
    runs = [int(s) for i, s in enumerate(sym) if i == 0 or s != sym[i - 1]]
    assert len(runs) == 4 and len(set(runs)) == 4


def _trial(kind: str, rng: np.random.Generator, n: int = 400) -> hs.TrialRecording:
    t = np.linspace(0, 1, n)
    shape = np.sin(2 * np.pi * t) if kind == "pos" else -np.sin(2 * np.pi * t)  # up-then-down vs down-then-up
    fingers = []
    for _ in range(2):
        base = 100 * shape + rng.normal(0, 3, n)
        fingers.append(hs.FingerSignals(base, rng.normal(0, 1, (n, 22)) + 5 * shape[:, None], 1900 + shape,
                                        base / 10, np.outer(base, np.linspace(0.5, 1, 19)) + rng.normal(0, 1, (n, 19))))
    return hs.TrialRecording(tuple(fingers))


def test_hmm_loglik_separates_held_out_sequences() -> None:
    rng = np.random.default_rng(3)
    trials = [_trial("pos" if i % 2 == 0 else "neg", rng) for i in range(16)]
    y = np.array([1 if i % 2 == 0 else 0 for i in range(16)])
    seg = [{"squeeze": slice(0, 400)} for _ in trials]
    train, test = np.arange(12), np.arange(12, 16)
    model = hd.DynamicFeatureModel(("squeeze",), sensors=("pdc", "electrodes"),
                                   grid={"h": (2, 4), "m": (20,), "s": (4, 6)}, seed=0)
    model.fit([trials[i] for i in train], [seg[i] for i in train], {"bumpy": y[train]}, object_ids=train // 2)
    f = model.transform("bumpy", [trials[i] for i in test], [seg[i] for i in test])
    assert f.shape == (4, 2) and np.all(np.isfinite(f))
    assert model.feature_names() == ["squeeze/pdc/loglik", "squeeze/electrodes/loglik"]
    pos, neg = f[y[test] == 1], f[y[test] == 0]
    assert np.all(pos.min(axis=0) > neg.max(axis=0))  # every sensor's HMM prefers the held-out positives
    assert pos.sum(axis=1).min() > neg.sum(axis=1).max() + 5.0  # by a clear margin (nats) over both sensors
    ch = model.channels["bumpy"][("squeeze", "pdc")]
    assert ch.h in (2, 4) and ch.s in (4, 6) and ch.m == 20


def test_fit_rejects_an_adjective_without_positives() -> None:
    rng = np.random.default_rng(0)
    trials = [_trial("neg", rng) for _ in range(3)]
    seg = [{"squeeze": slice(0, 400)}] * 3
    model = hd.DynamicFeatureModel(("squeeze",), sensors=("pdc",), grid={"h": (2,), "m": (20,), "s": (4,)})
    with pytest.raises(ValueError, match="'sticky' has 0 positive"):
        model.fit(trials, seg, {"sticky": np.zeros(3, int)}, np.arange(3))
