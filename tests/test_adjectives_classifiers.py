"""Seed 001 adjective classifiers: the object-wise split rule, the SVM/MKL training, save/load, on real PHAC-2 features."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from touchstack.perception import adjectives as ad

PHAC2 = Path("/work/shared/data/phac2/phac2_train.npz")
FAST = ad.TrainConfig(c_grid=(0.01, 0.1, 1.0), a_grid=(0.0, 0.5, 1.0), n_splits=3, n_repeats=1)


@pytest.fixture(scope="module")
def phac2() -> dict[str, ad.AdjectiveData]:
    return ad.load_feature_file(PHAC2)


def _objects(mask: np.ndarray, d: ad.AdjectiveData) -> set[int]:
    return {int(o) for o in np.unique(d.object_ids[mask])}


def test_split_rule_seed_example_absorbent() -> None:
    # seed §4.3: 11 positive and 49 negative objects -> 2 positive + 5 negative test objects
    obj = np.repeat(np.arange(60), 10)
    y = (obj < 11).astype(int)
    tr, te = ad.seed_split(y, obj, np.random.default_rng(0))
    test_objs = np.unique(obj[te])
    assert np.sum(test_objs < 11) == 2 and np.sum(test_objs >= 11) == 5
    assert not set(obj[tr]) & set(test_objs)


def test_split_rule_on_every_phac2_adjective(phac2: dict[str, ad.AdjectiveData]) -> None:
    for name, d in phac2.items():
        tr, te = ad.seed_split(d.labels, d.object_ids, np.random.default_rng(7))
        assert not np.any(tr & te) and np.all(tr | te)
        ol = ad.object_labels(d.labels, d.object_ids)
        pos = [o for o, v in ol.items() if v]
        neg = [o for o, v in ol.items() if not v]
        n_neg_test = len(_objects(te, d) & set(neg))
        assert n_neg_test == math.ceil(0.1 * len(neg)), name
        assert d.labels[te].sum() >= 1 and (d.labels[te] == 0).sum() >= 1, name
        assert not (_objects(tr, d) & _objects(te, d) & set(neg)), name  # negatives never straddle
        if len(pos) == 1:  # the seed's special case: that object's trials split in half
            rows = d.object_ids == pos[0]
            assert abs(int(np.sum(te & rows)) - int(np.sum(tr & rows))) <= 1, name
        else:
            assert len(_objects(te, d) & set(pos)) == math.ceil(0.1 * len(pos)), name
            assert not (_objects(tr, d) & _objects(te, d)), name


def test_split_rule_is_reproducible_and_varies_with_seed(phac2: dict[str, ad.AdjectiveData]) -> None:
    d = phac2["smooth"]
    a = ad.seed_split(d.labels, d.object_ids, np.random.default_rng(1))[1]
    b = ad.seed_split(d.labels, d.object_ids, np.random.default_rng(1))[1]
    c = [ad.seed_split(d.labels, d.object_ids, np.random.default_rng(s))[1] for s in range(2, 8)]
    assert np.array_equal(a, b) and any(not np.array_equal(a, x) for x in c)


def test_split_rule_rejects_single_class() -> None:
    with pytest.raises(ValueError, match="0 positive"):
        ad.seed_split(np.zeros(20, int), np.repeat(np.arange(4), 5), np.random.default_rng(0))


def test_prf_known_counts() -> None:
    y = np.array([1, 1, 1, 0, 0, 0, 0])
    p = np.array([1, 1, 0, 1, 0, 0, 0], bool)
    r = ad.prf(y, p)
    assert r["precision"] == pytest.approx(2 / 3) and r["recall"] == pytest.approx(2 / 3)
    assert r["f1"] == pytest.approx(2 / 3)
    assert ad.prf(y, np.zeros(7, bool)) == {"precision": 0.0, "recall": 0.0, "f1": 0.0}


def test_collapsed_linear_model_matches_the_kernel_svm(phac2: dict[str, ad.AdjectiveData]) -> None:
    from sklearn.svm import SVC

    d = phac2["hard"]
    tr, te = ad.seed_split(d.labels, d.object_ids, np.random.default_rng(3))
    m = ad.train_adjective("hard", d.subset(tr), FAST)
    lm = m.models["mkl"]
    s, dy = m.static_scaler(d.static), m.dynamic_scaler(d.dynamic)
    ts, td = ad.block_traces(s[tr], dy[tr])  # unit-trace kernels, normalised on the training rows
    k = lm.a * s @ s.T / ts + (1 - lm.a) * dy @ dy.T / td
    svc = SVC(kernel="precomputed", C=lm.c, class_weight="balanced").fit(k[np.ix_(tr, tr)], d.labels[tr])
    want = svc.decision_function(k[np.ix_(te, tr)])
    np.testing.assert_allclose(m.decision("mkl", d.static[te], d.dynamic[te]), want, rtol=1e-6, atol=1e-6)
    assert m.models["static"].a == 1.0 and m.models["dynamic"].a == 0.0
    # combined = the concatenation of the two unit-trace blocks: equal weight, not 188 : 16
    assert m.models["combined"].a == 0.5
    # the MKL search includes every other kind's kernel family point, so its CV score is at least theirs
    assert lm.cv_f1 >= max(m.models[k].cv_f1 for k in ("static", "dynamic", "combined")) - 1e-12


def test_train_save_load_evaluate_round_trip(phac2: dict[str, ad.AdjectiveData], tmp_path: Path) -> None:
    names = ("hard", "crinkly", "nice")
    rng = np.random.default_rng(11)
    splits = {a: ad.seed_split(phac2[a].labels, phac2[a].object_ids, rng) for a in names}
    train = {a: phac2[a].subset(splits[a][0]) for a in names}
    test = {a: phac2[a].subset(splits[a][1]) for a in names}
    models = {m.adjective: m for m in ad.train_all(train, FAST)}
    res = ad.evaluate(models, test)
    ad.save_models(tmp_path / "m", models, meta={"note": "test"})
    back, meta = ad.load_models(tmp_path / "m")
    assert meta == {"note": "test"}
    assert ad.evaluate(back, test) == res
    assert res["averaged_over"] == ["hard", "crinkly"]  # nice is left out of the means, as in the seed
    # hardness is what a squeeze measures: held-out objects must be recognised well above the all-positive baseline
    base = ad.prf(test["hard"].labels, np.ones(len(test["hard"].labels), bool))["f1"]
    hard = res["per_adjective"]["hard"]
    assert hard["mkl"]["f1"] > base + 0.2 and hard["combined"]["f1"] > base + 0.2
    assert hard["static"]["f1"] > base
    assert set(res["means"]) == set(ad.KINDS)


def test_evaluate_names_a_missing_adjective(phac2: dict[str, ad.AdjectiveData]) -> None:
    m = ad.train_adjective("hard", phac2["hard"], ad.TrainConfig(c_grid=(0.1,), a_grid=(0.0, 1.0), n_splits=2,
                                                                 n_repeats=1, mkl_alignment=False))
    with pytest.raises(KeyError, match="soft"):
        ad.evaluate({"hard": m}, {"hard": phac2["hard"], "soft": phac2["soft"]})


def test_feature_file_round_trip_and_errors(phac2: dict[str, ad.AdjectiveData], tmp_path: Path) -> None:
    ad.save_feature_file(tmp_path / "f.npz", {"hard": phac2["hard"]})
    back = ad.load_feature_file(tmp_path / "f.npz")
    np.testing.assert_array_equal(back["hard"].static, phac2["hard"].static)
    np.testing.assert_array_equal(back["hard"].trials, phac2["hard"].trials)
    np.savez(tmp_path / "bad.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="adjectives"):
        ad.load_feature_file(tmp_path / "bad.npz")
    with pytest.raises(FileNotFoundError, match="not found"):
        ad.load_feature_file(tmp_path / "nope.npz")


def test_validation_folds_are_object_wise_and_hold_every_positive_object_out_once(
        phac2: dict[str, ad.AdjectiveData]) -> None:
    for name in ("smooth", "bumpy", "crinkly", "nice"):
        d = phac2[name]
        folds = ad.validation_folds(d.labels, d.object_ids, 5, np.random.default_rng(3))
        held = np.concatenate([te for _, te in folds])
        assert np.array_equal(np.sort(held), np.arange(len(d.labels))), name  # every trial validated exactly once
        pos_objects = {o for o, v in ad.object_labels(d.labels, d.object_ids).items() if v}
        for tr, te in folds:
            assert d.labels[tr].min() == 0 and d.labels[tr].max() == 1, name  # both classes left to train on
            straddle = _objects(tr, d) & _objects(te, d)
            if len(pos_objects) == 1:  # one positive object: its trials are dealt, nothing else straddles
                assert straddle <= pos_objects, name
            else:
                assert not straddle, name


def test_validation_folds_spread_positive_objects_over_folds() -> None:
    obj = np.repeat(np.arange(20), 10)
    y = (obj < 5).astype(int)
    folds = ad.validation_folds(y, obj, 5, np.random.default_rng(0))
    assert [len(set(obj[te][y[te] == 1])) for _, te in folds] == [1] * 5
    assert sorted(len(set(obj[te])) for _, te in folds) == [4] * 5


def test_alignment_weight_prefers_the_kernel_that_carries_the_labels() -> None:
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1], 50)
    informative = np.c_[2.0 * y - 1 + 0.3 * rng.standard_normal(100), rng.standard_normal((100, 3))]
    noise = rng.standard_normal((100, 4))
    k_inf, k_noise = informative @ informative.T / 4, noise @ noise.T / 4
    assert ad.alignment_weight(k_inf, k_noise, y) > 0.8
    assert ad.alignment_weight(k_noise, k_inf, y) < 0.2


def test_scalers_and_kernels_use_the_training_rows_only(phac2: dict[str, ad.AdjectiveData]) -> None:
    d = phac2["soft"]
    rows = np.arange(0, len(d.labels), 2)
    ss, sd, s, dy, ks, kd = ad._kernels(d, ad.TrainConfig(), rows)
    ref = ad.Scaler.fit(d.static[rows], True)
    np.testing.assert_allclose(ss.mean, ref.mean)
    np.testing.assert_allclose(ks, s @ s[rows].T)
    # each block's kernel has unit mean diagonal on the rows it was fitted on (unit trace per trial), although the
    # raw blocks have 188 and 16 columns
    assert np.mean(np.diag(ks[rows])) == pytest.approx(1.0)
    assert np.mean(np.diag(kd[rows])) == pytest.approx(1.0)
    z = ref(d.static)
    assert np.mean(np.sum(z[rows] ** 2, axis=1)) > 100


def test_both_validation_schemes_train_and_a_bad_name_is_refused(phac2: dict[str, ad.AdjectiveData]) -> None:
    d = phac2["soft"]
    for scheme in ("seed_rule", "kfold"):
        m = ad.train_adjective("soft", d, ad.TrainConfig(c_grid=(0.1, 1.0), a_grid=(0.0, 0.5, 1.0), n_splits=3,
                                                         validation=scheme))
        assert 0.0 < m.models["mkl"].cv_f1 <= 1.0, scheme
        assert m.models["mkl"].cv_f1 >= m.models["dynamic"].cv_f1 - 1e-12, scheme
    with pytest.raises(ValueError, match="kfold"):
        ad.train_adjective("soft", d, ad.TrainConfig(c_grid=(0.1,), n_splits=2, validation="loo"))
