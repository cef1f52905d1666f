"""Haptic adjective classifiers of seed 001 (Chu et al., PHAC-2) §6: per-adjective linear SVMs and MKL.

Four classifiers per adjective, all linear SVMs on standardised features (signed log for the static ones):
  static   (188 static features),  dynamic (16 HMM log-likelihoods),
  combined (the two vectors concatenated), mkl (K = a*Ks + (1-a)*Kd, a and C by grid search).
Ks = S S^T / tau_s and Kd = D D^T / tau_d are linear kernels normalised to unit trace per trial (tau = mean squared
row norm on the training rows). Without that, a concatenation of 188 standardised static columns with 16 dynamic ones
is 92 % static kernel, and "combined" scored like static alone. All four are one kernel family: static is a = 1,
dynamic a = 0, combined a = 1/2 (the concatenation of the two unit-trace blocks), and MKL searches a over a grid plus
the centred-kernel-alignment weight (Cortes et al.) fitted on each training fold. So one cross-validated grid over
(a, C, threshold) serves all four, each restricted to its own a values.

Every hyperparameter (C, a, the decision threshold) is chosen by cross-validation inside the training data only,
object-wise: by default 16 validation splits drawn by the seed's own rule (eq. 1: ceil(10 %) of the positive and of
the negative objects held out, all trials of an object on one side; one-positive adjectives split that object's
trials), the rule of the held-out test itself; optionally object-wise stratified k-fold. Scalers and the kernel
normalisation are refitted on each training fold. The score is the F1 of each validation set holding positives,
averaged (the metric the seed reports), smoothed over neighbouring C and thresholds. Class imbalance: balanced class
weights plus the CV-chosen threshold.

A fitted linear kernel SVM collapses to a weight vector over the standardised features, so models save as small
arrays. Pure numpy/sklearn.

Caveats for estimates made inside the published training file (``nested_evaluate``):
- Its dynamic features are in-sample: they are log-likelihoods under HMMs trained on that file's own positive trials
  (the published pipeline scores the training objects with the chains trained on them). Objects carved out of the
  file were seen by those HMMs, so nested dynamic/combined/MKL scores are optimistic; the static features carry no
  such leak (nested static ~0.48 against the seed's held-out 0.47; nested dynamic ~0.74 against 0.52). The file holds
  no raw time series, so HMM features cannot be recomputed inside the folds here.
- Adjectives with one positive object in the file (crinkly, thin) can only be tested on held-out trials of that
  object; adjectives with two (bumpy, metallic) keep one positive object for training, so their inner CV has to split
  trials, which rewards recognising that object (the 188 static features do it easily) rather than the adjective.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Callable, Iterator, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
KINDS: tuple[str, ...] = ("static", "dynamic", "combined", "mkl")
MODEL_FORMAT = "touchstack.adjectives/1"


def seed_reference() -> dict:
    """Seed 001's published figures (Table 8) and protocol constants, from perception/data/seed001_adjectives.json."""
    text = resources.files("touchstack.perception.data").joinpath("seed001_adjectives.json").read_text()
    return dict(json.loads(text))


EXCLUDED_FROM_MEANS: tuple[str, ...] = tuple(seed_reference()["excluded_from_means"])


# ---------------------------------------------------------------- feature files (the PHAC-2 key layout)

@dataclass(frozen=True)
class AdjectiveData:
    """One adjective's trials: static (n, p_s), dynamic (n, p_d), labels 0/1, object ids, trial names."""

    static: Array
    dynamic: Array
    labels: NDArray[np.int64]
    object_ids: NDArray[np.int64]
    trials: NDArray[np.str_]

    def __post_init__(self) -> None:
        n = len(self.labels)
        for name in ("static", "dynamic", "object_ids", "trials"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"AdjectiveData.{name} has {len(getattr(self, name))} rows, labels have {n}")

    def subset(self, mask: NDArray[np.bool_] | NDArray[np.int64]) -> "AdjectiveData":
        return AdjectiveData(self.static[mask], self.dynamic[mask], self.labels[mask], self.object_ids[mask],
                             self.trials[mask])


def load_feature_file(path: str | Path) -> dict[str, AdjectiveData]:
    """Read a feature file in phac2_train.npz's layout: ``adjectives`` plus ``<A>__static``, ``<A>__dynamic``,
    ``<A>__labels``, ``<A>__object_ids``, ``<A>__trials`` per adjective A."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"feature file {p} not found (expected an .npz in phac2_train.npz's key layout)")
    with np.load(p, allow_pickle=False) as z:
        if "adjectives" not in z.files:
            raise ValueError(f"{p} has no 'adjectives' array; is it a PHAC-2-layout feature file? keys: {z.files[:6]}")
        out: dict[str, AdjectiveData] = {}
        for a in (str(x) for x in z["adjectives"]):
            keys = [f"{a}__{k}" for k in ("static", "dynamic", "labels", "object_ids", "trials")]
            missing = [k for k in keys if k not in z.files]
            if missing:
                raise ValueError(f"{p}: adjective {a!r} lacks {missing}")
            out[a] = AdjectiveData(np.asarray(z[keys[0]], float), np.asarray(z[keys[1]], float),
                                   np.asarray(z[keys[2]]).astype(np.int64), np.asarray(z[keys[3]]).astype(np.int64),
                                   np.asarray(z[keys[4]]).astype(str))
    return out


def save_feature_file(path: str | Path, data: Mapping[str, AdjectiveData], **extra: NDArray) -> None:
    """Write adjective data in the PHAC-2 layout (so rig recordings and published features share every tool)."""
    arrays: dict[str, NDArray] = {"adjectives": np.array(list(data), dtype=str), **extra}
    for a, d in data.items():
        arrays.update({f"{a}__static": d.static, f"{a}__dynamic": d.dynamic, f"{a}__labels": d.labels,
                       f"{a}__object_ids": d.object_ids, f"{a}__trials": d.trials})
    np.savez_compressed(Path(path), **arrays)  # type: ignore[arg-type]


def file_digest(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ---------------------------------------------------------------- the object-wise split (seed eq. 1)

def object_labels(labels: NDArray, object_ids: NDArray) -> dict[int, int]:
    """Each object's label (majority over its trials; PHAC-2 labels are per object, so all agree)."""
    return {int(o): int(np.mean(labels[object_ids == o]) > 0.5) for o in np.unique(object_ids)}


def seed_split(labels: NDArray, object_ids: NDArray, rng: np.random.Generator,
               test_fraction: float = 0.1) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Seed 001 §4.3: test set = ceil(0.1 y) positive objects and ceil(0.1 y) negative objects (eq. 1, y counted
    separately for each), drawn without replacement; all trials of an object fall on one side. With one positive
    object, its trials are split in half (the seed's 5 + 5) and the negatives by eq. 1. Returns (train, test) masks."""
    labels = np.asarray(labels)
    object_ids = np.asarray(object_ids)
    ol = object_labels(labels, object_ids)
    pos = np.array(sorted(o for o, v in ol.items() if v == 1))
    neg = np.array(sorted(o for o, v in ol.items() if v == 0))
    if len(pos) == 0 or len(neg) == 0:
        raise ValueError(f"seed_split needs positive and negative objects; got {len(pos)} positive, {len(neg)} negative")
    n_neg = math.ceil(test_fraction * len(neg))
    if len(neg) - n_neg < 1:
        raise ValueError(f"only {len(neg)} negative object(s): none would be left to train on")
    test = np.isin(object_ids, rng.choice(neg, n_neg, replace=False))
    if len(pos) == 1:
        rows = rng.permutation(np.flatnonzero(object_ids == pos[0]))
        if len(rows) < 2:
            raise ValueError(f"the only positive object {pos[0]} has {len(rows)} trial; need 2 to split by trial")
        test[rows[: len(rows) // 2]] = True
    else:
        test |= np.isin(object_ids, rng.choice(pos, math.ceil(test_fraction * len(pos)), replace=False))
    return ~test, test


# ---------------------------------------------------------------- preprocessing

def signed_log(x: Array) -> Array:
    """sign(x) log(1 + |x|): tames the static features' range (PAC energy spans ~1e-1..1e12) before scaling."""
    return np.sign(x) * np.log1p(np.abs(x))


@dataclass
class Scaler:
    """Optional signed-log, then z-score with training mean/std, clipped to +-clip sd; NaN (a channel not recorded)
    maps to 0, the training mean."""

    mean: Array
    std: Array
    log: bool
    clip: float = 6.0

    @classmethod
    def fit(cls, x: Array, log: bool, clip: float = 6.0) -> "Scaler":
        z = signed_log(x) if log else np.asarray(x, float)
        mu = np.nanmean(z, axis=0) if len(z) else np.zeros(z.shape[1])
        sd = np.nanstd(z, axis=0)
        mu = np.nan_to_num(mu)
        sd = np.where(np.isfinite(sd) & (sd > 1e-12), sd, 1.0)
        return cls(mu, sd, log, clip)

    def __call__(self, x: Array) -> Array:
        z = signed_log(x) if self.log else np.asarray(x, float)
        return np.nan_to_num(np.clip((z - self.mean) / self.std, -self.clip, self.clip))


# ---------------------------------------------------------------- hyperparameter search

@dataclass(frozen=True)
class TrainConfig:
    """Grids and CV settings.

    C over 1e-3..10 in half decades; the MKL mixing weight a over 0..1 in quarters, plus the centred-kernel-alignment
    weight fitted on each training fold (``mkl_alignment``); decision thresholds -1.5..2 in SVM margin units (free: no
    extra fits). Validation (``validation``): "seed_rule" (default) draws ``n_splits`` validation splits per repeat by
    the seed's eq. 1, the rule the held-out test follows, so the CV scores the same kind of held-out set (one to three
    unseen positive objects) it is selecting for; "kfold" deals the objects into ``n_splits`` folds (every positive
    object validated once per repeat). Default: 6 kernels x 9 C x 16 splits = 864 SVM fits per adjective."""

    c_grid: tuple[float, ...] = tuple(float(c) for c in np.logspace(-3, 1, 9))
    a_grid: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    thresholds: tuple[float, ...] = tuple(float(t) for t in np.round(np.linspace(-1.5, 2.0, 36), 3))
    n_splits: int = 16  # validation splits (seed_rule) or folds (kfold) per repeat
    n_repeats: int = 1  # repeats of the split drawing, averaged
    seed: int = 0
    log_static: bool = True
    log_dynamic: bool = False
    mkl_alignment: bool = True  # offer MKL the alignment-maximising weight as one more candidate
    cv_pooled: bool = False  # score pooled out-of-fold decisions instead of the mean per-fold F1 (kfold only)
    validation: str = "seed_rule"  # or "kfold": object-wise stratified k-fold
    smooth_c: int = 1  # half-width (grid steps) of the neighbourhood averaging of CV scores along C
    smooth_thresholds: int = 2  # ... and along the threshold


def f1_at_thresholds(dec: Array, y: NDArray, thr: Array) -> Array:
    """F1 of ``dec > t`` against y for every t in thr (0 where there is no true positive)."""
    p = dec[None, :] > thr[:, None]
    pos = y == 1
    tp = (p & pos).sum(1)
    fp = (p & ~pos).sum(1)
    fn = (~p & pos).sum(1)
    return np.where(tp > 0, 2 * tp / np.maximum(2 * tp + fp + fn, 1), 0.0)


def _fit_svc(k: Array, y: NDArray, c: float):  # type: ignore[no-untyped-def]
    from sklearn.svm import SVC

    return SVC(kernel="precomputed", C=c, class_weight="balanced").fit(k, y)


def validation_folds(labels: NDArray, object_ids: NDArray, n_folds: int,
                     rng: np.random.Generator) -> list[tuple[NDArray[np.int64], NDArray[np.int64]]]:
    """Object-wise stratified k-fold: positive objects, then negative objects, shuffled and dealt round-robin into
    ``n_folds`` (>= 2) folds, all trials of an object in one fold. A class with a single object has its trials dealt
    instead (the seed's special case for one-positive adjectives). Every fold's training side keeps both classes.
    Returns (train rows, validation rows) per non-empty fold."""
    labels = np.asarray(labels)
    object_ids = np.asarray(object_ids)
    ol = object_labels(labels, object_ids)
    k = max(2, int(n_folds))
    fold = np.full(len(labels), -1)
    start = 0
    for cls in (1, 0):
        objs = np.array(sorted(o for o, v in ol.items() if v == cls))
        if len(objs) == 0:
            raise ValueError(f"validation folds need positive and negative objects; class {cls} has none")
        if len(objs) == 1:
            rows = rng.permutation(np.flatnonzero(object_ids == objs[0]))
            if len(rows) < 2:
                raise ValueError(f"class {cls} has one object with {len(rows)} trial; need 2 trials to validate")
            units = [rows[i:i + 1] for i in range(len(rows))]
        else:
            units = [np.flatnonzero(object_ids == o) for o in rng.permutation(objs)]
        for i, u in enumerate(units):
            fold[u] = (start + i) % k
        start += len(units)
    return [(np.flatnonzero(fold != f), np.flatnonzero(fold == f)) for f in range(k) if np.any(fold == f)]


def alignment_weight(ks: Array, kd: Array, y: NDArray, steps: int = 101) -> float:
    """The a in [0, 1] maximising the centred alignment <Kc, tt^T>_F / ||Kc||_F of K = a Ks + (1 - a) Kd with the
    labels t = +-1 (Cortes, Mohri & Rostamizadeh's alignment-based kernel weights, two kernels: a 1-D search)."""
    t = np.where(np.asarray(y) == 1, 1.0, -1.0)

    def centre(k: Array) -> Array:
        return k - k.mean(axis=0)[None, :] - k.mean(axis=1)[:, None] + k.mean()

    cs, cd = centre(ks), centre(kd)
    m_ss, m_dd, m_sd = float(np.sum(cs * cs)), float(np.sum(cd * cd)), float(np.sum(cs * cd))
    b_s, b_d = float(t @ cs @ t), float(t @ cd @ t)
    a = np.linspace(0.0, 1.0, steps)
    norm = np.sqrt(np.maximum(a * a * m_ss + 2 * a * (1 - a) * m_sd + (1 - a) ** 2 * m_dd, 1e-300))
    return float(a[int(np.argmax((a * b_s + (1 - a) * b_d) / norm))])


@dataclass
class LinearAdjectiveModel:
    """One adjective, one classifier kind: decision = w_s . S(x) + w_d . D(x) + b, predicted positive if > threshold."""

    kind: str
    a: float
    c: float
    threshold: float
    w_static: Array
    w_dynamic: Array
    bias: float
    cv_f1: float

    def decision(self, s: Array, d: Array) -> Array:
        return s @ self.w_static + d @ self.w_dynamic + self.bias

    def hyperparameters(self) -> dict[str, float]:
        return {"a": self.a, "C": self.c, "threshold": self.threshold, "cv_f1": self.cv_f1}


@dataclass
class AdjectiveClassifiers:
    """The four classifiers of one adjective with the scalers they share."""

    adjective: str
    static_scaler: Scaler
    dynamic_scaler: Scaler
    models: dict[str, LinearAdjectiveModel]
    n_train_trials: int = 0
    n_train_positive_objects: int = 0

    def decision(self, kind: str, static: Array, dynamic: Array) -> Array:
        return self.models[kind].decision(self.static_scaler(static), self.dynamic_scaler(dynamic))

    def predict(self, kind: str, static: Array, dynamic: Array) -> NDArray[np.bool_]:
        return self.decision(kind, static, dynamic) > self.models[kind].threshold


ALIGN = -1.0  # marks the alignment-weight candidate among the a values


def a_values(kind: str, cfg: TrainConfig, p_static: int = 0, p_dynamic: int = 0) -> tuple[float, ...]:
    """The kernel mixing values each classifier kind may use (see the module docstring): combined is the
    concatenation of the two unit-trace feature blocks, i.e. a = 1/2; ALIGN stands for the alignment weight."""
    if kind == "static":
        return (1.0,)
    if kind == "dynamic":
        return (0.0,)
    if kind == "combined":
        return (0.5,)
    return tuple(sorted(set(cfg.a_grid) | {0.0, 1.0})) + ((ALIGN,) if cfg.mkl_alignment else ())


def block_traces(s: Array, d: Array) -> tuple[float, float]:
    """Mean squared norm of the rows of each scaled feature block: dividing a block's linear kernel by it gives the
    kernel unit mean diagonal (unit trace per trial), so the two kernels enter a mix on one scale."""
    return (max(float(np.mean(np.sum(s * s, axis=1))), 1e-12), max(float(np.mean(np.sum(d * d, axis=1))), 1e-12))


def _kernels(data: AdjectiveData, cfg: TrainConfig, fit_rows: NDArray[np.int64],
             ) -> tuple[Scaler, Scaler, Array, Array, Array, Array]:
    """Scalers fitted on ``fit_rows`` only; unit-trace linear kernels (normalised on ``fit_rows``) of every row
    against ``fit_rows``. Returns (static scaler, dynamic scaler, S/sqrt(tau_s), D/sqrt(tau_d), Ks, Kd)."""
    ss = Scaler.fit(data.static[fit_rows], cfg.log_static)
    sd = Scaler.fit(data.dynamic[fit_rows], cfg.log_dynamic)
    s, d = ss(data.static), sd(data.dynamic)
    ts, td = block_traces(s[fit_rows], d[fit_rows])
    s, d = s / math.sqrt(ts), d / math.sqrt(td)
    return ss, sd, s, d, s @ s[fit_rows].T, d @ d[fit_rows].T


def cv_scores(data: AdjectiveData, cfg: TrainConfig, rows: Sequence[float], rng: np.random.Generator) -> Array:
    """Validation F1 for every (a in rows, C, threshold): per repeat, object-wise validation splits (seed rule or
    ``validation_folds``); scalers, unit-trace kernels and the alignment weight refitted on each training side; F1 on
    each validation set that holds positives, averaged over those sets (as the seed scores a held-out set), or with
    ``cfg.cv_pooled`` (k-fold only) the F1 of the out-of-fold decisions pooled over all folds; averaged over
    repeats."""
    y = data.labels
    thr = np.asarray(cfg.thresholds, float)
    score = np.zeros((len(rows), len(cfg.c_grid), len(thr)))
    for _ in range(max(1, cfg.n_repeats)):
        oof = np.zeros((len(rows), len(cfg.c_grid), len(y)))
        per_fold = np.zeros_like(score)
        n_scored = 0
        folds: list[tuple[NDArray[np.int64], NDArray[np.int64]]]
        if cfg.validation == "seed_rule":  # n_splits independent seed-rule splits (eq. 1), like the outer test
            masks = [seed_split(y, data.object_ids, rng) for _ in range(cfg.n_splits)]
            folds = [(np.flatnonzero(tr), np.flatnonzero(te)) for tr, te in masks]
        elif cfg.validation == "kfold":
            folds = validation_folds(y, data.object_ids, cfg.n_splits, rng)
        else:
            raise ValueError(f"TrainConfig.validation {cfg.validation!r}: choose 'kfold' or 'seed_rule'")
        for tr, te in folds:
            _, _, _, _, ks, kd = _kernels(data, cfg, tr)
            scored = bool(np.any(y[te] == 1))
            n_scored += scored
            for i, a in enumerate(rows):
                if a == ALIGN:
                    a = alignment_weight(ks[tr], kd[tr], y[tr])
                k = a * ks + (1 - a) * kd
                for j, c in enumerate(cfg.c_grid):
                    oof[i, j, te] = _fit_svc(k[tr], y[tr], c).decision_function(k[te])
                    if scored:
                        per_fold[i, j] += f1_at_thresholds(oof[i, j, te], y[te], thr)
        if cfg.cv_pooled and cfg.validation == "kfold":
            for i in range(len(rows)):
                for j in range(len(cfg.c_grid)):
                    score[i, j] += f1_at_thresholds(oof[i, j], y, thr)
        else:
            score += per_fold / max(n_scored, 1)
    return score / max(1, cfg.n_repeats)


def _smooth(score: Array, size: tuple[int, int, int]) -> Array:
    # average each grid point with its neighbours: the winner of a noisy grid is then a point that is good over a
    # neighbourhood, not a lucky spike (a guard against the winner's curse)
    if all(s <= 1 for s in size):
        return score
    from scipy.ndimage import uniform_filter

    return np.asarray(uniform_filter(score, size=size, mode="nearest"))


def train_adjective(name: str, data: AdjectiveData, cfg: TrainConfig = TrainConfig(),
                    kinds: Sequence[str] = KINDS) -> AdjectiveClassifiers:
    """Choose (a, C, threshold) for each kind by object-wise CV inside ``data`` (nothing outside ``data`` is seen;
    see ``cv_scores``), then refit scalers and SVMs on all of ``data``."""
    y = data.labels
    if y.min() == y.max():
        raise ValueError(f"adjective {name!r}: training data has only label {y[0]}; need positives and negatives")
    rng = np.random.default_rng([cfg.seed, int.from_bytes(name.encode()[:8].ljust(8, b"\0"), "little")])
    rows = sorted({a for k in kinds for a in a_values(k, cfg)})  # ALIGN (-1) first
    score = cv_scores(data, cfg, rows, rng)
    # not along a: that would pull MKL's pure-kernel end points (a = 0, 1) towards their neighbours
    score = _smooth(score, (1, 2 * cfg.smooth_c + 1, 2 * cfg.smooth_thresholds + 1))
    thr = np.asarray(cfg.thresholds, float)
    everything = np.arange(len(y))
    ss, sd, s, d, ks, kd = _kernels(data, cfg, everything)
    # s, d are the blocks divided by sqrt(trace): fold that divisor into the weights over the scaled features
    ts, td = block_traces(ss(data.static), sd(data.dynamic))
    models: dict[str, LinearAdjectiveModel] = {}
    for kind in kinds:
        ia = [rows.index(a) for a in a_values(kind, cfg)]
        sub = score[ia]
        best = float(sub.max())
        # ties: the first candidate (alignment, then ascending a), then the smallest C (strongest regularisation),
        # then the median tied threshold
        i, j = next((i, j) for i in range(sub.shape[0]) for j in range(sub.shape[1]) if sub[i, j].max() == best)
        tied = np.flatnonzero(sub[i, j] == best)
        t = float(thr[tied[len(tied) // 2]])
        a = rows[ia[i]]
        if a == ALIGN:
            a = alignment_weight(ks, kd, y)
        c = float(cfg.c_grid[j])
        m = _fit_svc(a * ks + (1 - a) * kd, y, c)
        coef = m.dual_coef_[0]
        sv = m.support_
        models[kind] = LinearAdjectiveModel(kind, a, c, t, (a / math.sqrt(ts)) * (coef @ s[sv]),
                                            ((1 - a) / math.sqrt(td)) * (coef @ d[sv]),
                                            float(m.intercept_[0]), best)
    n_pos = sum(object_labels(y, data.object_ids).values())
    return AdjectiveClassifiers(name, ss, sd, models, len(y), n_pos)


def train_all(data: Mapping[str, AdjectiveData], cfg: TrainConfig = TrainConfig(), n_jobs: int = 1,
              adjectives: Sequence[str] | None = None) -> Iterator[AdjectiveClassifiers]:
    """Train every adjective (in parallel over ``n_jobs`` processes); yields each as it finishes (for progress)."""
    names = list(adjectives) if adjectives is not None else list(data)
    unknown = [a for a in names if a not in data]
    if unknown:
        raise KeyError(f"adjective(s) {unknown} not in the feature file; it has {list(data)}")
    if n_jobs == 1:
        for a in names:
            yield train_adjective(a, data[a], cfg)
        return
    from sklearn.utils.parallel import Parallel, delayed

    par = Parallel(n_jobs=n_jobs, return_as="generator_unordered")
    yield from par(delayed(train_adjective)(a, data[a], cfg) for a in names)


# ---------------------------------------------------------------- evaluation

def prf(y: NDArray, p: NDArray[np.bool_]) -> dict[str, float]:
    """Precision, recall, F1 (Table 7), 0 where undefined."""
    y = np.asarray(y) == 1
    tp = int(np.sum(p & y))
    fp = int(np.sum(p & ~y))
    fn = int(np.sum(~p & y))
    prec = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return {"precision": prec, "recall": rec, "f1": f1}


def evaluate(models: Mapping[str, AdjectiveClassifiers], data: Mapping[str, AdjectiveData],
             kinds: Sequence[str] = KINDS) -> dict:
    """Per adjective and kind P/R/F1 on ``data``, plus the means over the adjectives the seed averages (all but nice,
    sticky, unpleasant). Adjectives in ``data`` without a model are an error (name them)."""
    missing = [a for a in data if a not in models]
    if missing:
        raise KeyError(f"no trained model for adjective(s) {missing}; the model has {sorted(models)}")
    per: dict[str, dict] = {}
    for a, d in data.items():
        m = models[a]
        if d.static.shape[1] != len(m.static_scaler.mean) or d.dynamic.shape[1] != len(m.dynamic_scaler.mean):
            raise ValueError(f"adjective {a!r}: file has {d.static.shape[1]} static / {d.dynamic.shape[1]} dynamic "
                             f"features, the model was trained on {len(m.static_scaler.mean)} / "
                             f"{len(m.dynamic_scaler.mean)}")
        per[a] = {k: prf(d.labels, m.predict(k, d.static, d.dynamic)) for k in kinds}
        per[a]["n_trials"] = int(len(d.labels))
        per[a]["n_positive_trials"] = int(d.labels.sum())
    return {"means": mean_scores(per, kinds), "per_adjective": per,
            "averaged_over": [a for a in per if a not in EXCLUDED_FROM_MEANS]}


def mean_scores(per: Mapping[str, Mapping], kinds: Sequence[str] = KINDS) -> dict[str, dict[str, float]]:
    names = [a for a in per if a not in EXCLUDED_FROM_MEANS]
    if not names:
        return {k: {"precision": float("nan"), "recall": float("nan"), "f1": float("nan")} for k in kinds}
    return {k: {m: float(np.mean([per[a][k][m] for a in names])) for m in ("precision", "recall", "f1")}
            for k in kinds}


def nested_evaluate(data: Mapping[str, AdjectiveData], repeats: int = 1, seed: int = 1000,
                    cfg: TrainConfig = TrainConfig(), n_jobs: int = 1,
                    on_result: Callable[[int, str], None] | None = None) -> dict:
    """Generalisation estimate inside one file: for each repeat and adjective, carve an outer test split by the seed's
    rule (eq. 1), train on the rest exactly as ``train_all`` does (its inner CV never sees the outer test objects),
    and evaluate on the outer test objects. Returns per-repeat results and their means.

    Adjectives with a single positive object in ``data`` can only be tested on held-out trials of that object (the
    seed's special case), not on an unseen object; they are named in ``trial_split_adjectives`` and left out of
    ``means_object_wise`` (the means over the remaining averaged adjectives, every test object unseen)."""
    runs = []
    single = sorted(a for a, d in data.items() if sum(object_labels(d.labels, d.object_ids).values()) == 1)
    for r in range(repeats):
        rng = np.random.default_rng([seed, r])
        splits = {a: seed_split(d.labels, d.object_ids, rng) for a, d in data.items()}
        train = {a: data[a].subset(tr) for a, (tr, _) in splits.items()}
        test = {a: data[a].subset(te) for a, (_, te) in splits.items()}
        models = {}
        for m in train_all(train, cfg, n_jobs):
            models[m.adjective] = m
            if on_result:
                on_result(r, m.adjective)
        res = evaluate(models, test)
        res["hyperparameters"] = {a: {k: m.models[k].hyperparameters() for k in m.models} for a, m in models.items()}
        res["means_object_wise"] = mean_scores({a: v for a, v in res["per_adjective"].items() if a not in single})
        runs.append(res)
    kinds = list(runs[0]["means"])

    def over_runs(key: str) -> dict[str, dict[str, float]]:
        return {k: {m: float(np.mean([r[key][k][m] for r in runs])) for m in ("precision", "recall", "f1")}
                for k in kinds}

    sd = {k: float(np.std([r["means"][k]["f1"] for r in runs])) for k in kinds}
    return {"means": over_runs("means"), "f1_sd_over_repeats": sd, "means_object_wise": over_runs("means_object_wise"),
            "trial_split_adjectives": single,
            "object_wise_averaged_over": [a for a in runs[0]["averaged_over"] if a not in single], "repeats": runs}


# ---------------------------------------------------------------- save / load

def save_models(directory: str | Path, models: Mapping[str, AdjectiveClassifiers], meta: Mapping | None = None) -> None:
    """MODEL_DIR/models.npz (arrays) + MODEL_DIR/models.json (hyperparameters, CV scores, provenance)."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, Array] = {}
    info: dict[str, dict] = {}
    for a, m in models.items():
        for tag, sc in (("static", m.static_scaler), ("dynamic", m.dynamic_scaler)):
            arrays[f"{a}__{tag}_mean"], arrays[f"{a}__{tag}_std"] = sc.mean, sc.std
        entry: dict = {"n_train_trials": m.n_train_trials, "n_train_positive_objects": m.n_train_positive_objects,
                       "log_static": m.static_scaler.log, "log_dynamic": m.dynamic_scaler.log,
                       "clip": m.static_scaler.clip, "models": {}}
        for k, lm in m.models.items():
            arrays[f"{a}__{k}__w_static"], arrays[f"{a}__{k}__w_dynamic"] = lm.w_static, lm.w_dynamic
            entry["models"][k] = {"bias": lm.bias, **lm.hyperparameters()}
        info[a] = entry
    np.savez(out / "models.npz", **arrays)  # type: ignore[arg-type]
    doc = {"format": MODEL_FORMAT, "adjectives": info, "meta": dict(meta or {})}
    (out / "models.json").write_text(json.dumps(doc, indent=1))


def load_models(directory: str | Path) -> tuple[dict[str, AdjectiveClassifiers], dict]:
    d = Path(directory)
    jf, nf = d / "models.json", d / "models.npz"
    if not jf.is_file() or not nf.is_file():
        raise FileNotFoundError(f"{d} is not a model directory (needs models.json and models.npz; "
                                f"make one with `touchstack adjectives train`)")
    doc = json.loads(jf.read_text())
    if doc.get("format") != MODEL_FORMAT:
        raise ValueError(f"{jf}: format {doc.get('format')!r}, expected {MODEL_FORMAT!r}")
    out: dict[str, AdjectiveClassifiers] = {}
    with np.load(nf, allow_pickle=False) as z:
        for a, e in doc["adjectives"].items():
            ss = Scaler(z[f"{a}__static_mean"], z[f"{a}__static_std"], bool(e["log_static"]), float(e["clip"]))
            sd = Scaler(z[f"{a}__dynamic_mean"], z[f"{a}__dynamic_std"], bool(e["log_dynamic"]), float(e["clip"]))
            ms = {k: LinearAdjectiveModel(k, float(v["a"]), float(v["C"]), float(v["threshold"]),
                                          z[f"{a}__{k}__w_static"], z[f"{a}__{k}__w_dynamic"], float(v["bias"]),
                                          float(v["cv_f1"])) for k, v in e["models"].items()}
            out[a] = AdjectiveClassifiers(a, ss, sd, ms, int(e["n_train_trials"]), int(e["n_train_positive_objects"]))
    return out, dict(doc.get("meta", {}))
