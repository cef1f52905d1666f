"""The raw-data check of seed 001's static features: classify the five objects of the raw BioTac recordings
(shared/data/biotac_penn, Penn-haptics-bolt ``training_tests``) from §5.1 features, with trials held out.

The recordings carry no controller state, gripper aperture or height, so EPs are found by contact (zeroed PDC of both
fingers above a threshold: the long squeeze-hold-slide contact, then the second press; the centring tap is too short to
count) and the three robot features are absent (NaN, dropped). The electrode PCA is refitted inside every training fold.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from . import haptic_static as hs

RAW_PHASES: tuple[str, ...] = ("contact_1", "contact_2")
PRECONTACT_S = 3.0  # the first contact (the tap) comes 6-8 s into every recording


@dataclass(frozen=True)
class RawTrial:
    object_name: str
    trial: str
    recording: hs.TrialRecording  # zeroed by pre-contact means
    segments: dict[str, slice]


def load_biotac_penn(directory: str | Path, precontact_s: float = PRECONTACT_S) -> list[RawTrial]:
    """Every trial of every ``<object>.npz`` in ``directory``, zeroed and segmented by contact."""
    d = Path(directory)
    files = sorted(d.glob("*.npz"))
    if not files:
        raise FileNotFoundError(f"no .npz recordings in {d} (expected biotac_penn/<object>.npz files)")
    out: list[RawTrial] = []
    for f in files:
        with np.load(f, allow_pickle=False) as z:
            names = sorted({k.split("__")[0] for k in z.files})
            for t in names:
                try:
                    fingers = tuple(hs.FingerSignals(*(np.asarray(z[f"{t}__finger_{k}__{c}"], float)
                                                       for c in ("pdc", "pac", "tdc", "tac", "electrodes")))
                                    for k in range(hs.N_FINGERS))
                except KeyError as e:
                    raise ValueError(f"{f.name}: trial {t} lacks {e.args[0]}") from None
                rec = hs.TrialRecording(fingers, meta={"object": f.stem, "trial": t})
                rec = hs.zero_by_precontact(rec, int(precontact_s * rec.frame_rate_hz))
                segs = hs.segment_by_contact(rec.fingers[0].pdc + rec.fingers[1].pdc, frame_rate_hz=rec.frame_rate_hz)
                if len(segs) < len(RAW_PHASES):
                    raise ValueError(f"{f.name}: trial {t} shows {len(segs)} contact episode(s), expected "
                                     f"{len(RAW_PHASES)} (squeeze-hold-slide, then the second press)")
                out.append(RawTrial(f.stem, t, rec, dict(zip(RAW_PHASES, segs))))
    return out


def _fit_predict(train: Sequence[RawTrial], test: Sequence[RawTrial], y_train: NDArray, c_grid: Sequence[float],
                 rng: np.random.Generator) -> NDArray:
    from sklearn.model_selection import StratifiedKFold
    from sklearn.svm import LinearSVC

    ex = hs.StaticFeatureExtractor(RAW_PHASES).fit([t.recording for t in train], [t.segments for t in train])
    xtr = ex.transform([t.recording for t in train], [t.segments for t in train])
    xte = ex.transform([t.recording for t in test], [t.segments for t in test])
    keep = ~np.all(np.isnan(xtr), axis=0)  # the robot channels are not in these files
    xtr, xte = xtr[:, keep], xte[:, keep]
    ztr = np.sign(xtr) * np.log1p(np.abs(xtr))
    zte = np.sign(xte) * np.log1p(np.abs(xte))
    mu, sd = ztr.mean(0), ztr.std(0)
    sd[sd < 1e-12] = 1.0
    ztr, zte = (ztr - mu) / sd, np.clip((zte - mu) / sd, -6, 6)
    # C by inner stratified CV on the training trials only
    n_inner = int(min(3, np.bincount(np.unique(y_train, return_inverse=True)[1]).min()))
    best_c, best = c_grid[0], -1.0
    if n_inner >= 2:
        inner = StratifiedKFold(n_inner, shuffle=True, random_state=int(rng.integers(2**31)))
        for c in c_grid:
            acc = np.mean([np.mean(LinearSVC(C=c, max_iter=20000).fit(ztr[a], y_train[a]).predict(ztr[b])
                                   == y_train[b]) for a, b in inner.split(ztr, y_train)])
            if acc > best:
                best_c, best = c, float(acc)
    return np.asarray(LinearSVC(C=best_c, max_iter=20000).fit(ztr, y_train).predict(zte))


def setpoint_of(trial: str) -> str:
    """The PDC set point in a biotac_penn trial name (``cork_pdc150_1cm_02`` -> ``pdc150``)."""
    m = re.search(r"pdc\d+", trial)
    if not m:
        raise ValueError(f"trial name {trial!r} carries no PDC set point (pdcNNN)")
    return m.group(0)


def classify_objects(trials: Sequence[RawTrial], folds: int = 5, seed: int = 0,
                     c_grid: Sequence[float] = (0.001, 0.01, 0.1, 1.0), hold_out: str = "trial") -> dict:
    """Linear SVM on the standardised signed-log static features; each trial is predicted once, by a model that never
    saw it. ``hold_out="trial"``: stratified k-fold over trials. ``hold_out="setpoint"``: leave one PDC set point out
    (train on two squeeze forces, test on the third), a harder shift. Returns accuracy and the confusion matrix
    (rows true, columns predicted)."""
    from sklearn.model_selection import LeaveOneGroupOut, StratifiedKFold

    labels = sorted({t.object_name for t in trials})
    y = np.array([labels.index(t.object_name) for t in trials])
    if len(labels) < 2:
        raise ValueError(f"need at least two objects to classify, got {labels}")
    rng = np.random.default_rng(seed)
    pred = np.full(len(y), -1)
    if hold_out == "trial":
        splits = StratifiedKFold(folds, shuffle=True, random_state=seed).split(np.zeros(len(y)), y)
    elif hold_out == "setpoint":
        groups = [setpoint_of(t.trial) for t in trials]
        splits = LeaveOneGroupOut().split(np.zeros(len(y)), y, groups)
        folds = len(set(groups))
    else:
        raise ValueError(f"hold_out must be 'trial' or 'setpoint', got {hold_out!r}")
    for tr, te in splits:
        pred[te] = _fit_predict([trials[i] for i in tr], [trials[i] for i in te], y[tr], c_grid, rng)
    conf = np.zeros((len(labels), len(labels)), dtype=int)
    np.add.at(conf, (y, pred), 1)
    n_feat = len(RAW_PHASES) * (hs.FEATURES_PER_PHASE - len(hs.ROBOT_FEATURES))
    return {"labels": labels, "n_trials": int(len(y)), "n_correct": int(np.sum(pred == y)),
            "accuracy": float(np.mean(pred == y)), "confusion": conf.tolist(), "folds": folds, "hold_out": hold_out,
            "phases": list(RAW_PHASES), "n_features": n_feat,
            "trials": [t.trial for t in trials], "predicted": [labels[p] for p in pred]}


#: a small (h, m, s) grid for the five-object check (the seed's Table 6 grid is sized for 60 objects)
RAW_HMM_GRID: dict[str, tuple[int, ...]] = {"h": (3, 6), "m": (20,), "s": (5, 10)}


def classify_objects_dynamic(trials: Sequence[RawTrial], folds: int = 5, seed: int = 0,
                             grid: dict[str, tuple[int, ...]] | None = None) -> dict:
    """The same check with §5.2's dynamic features: per training fold, one set of HMMs per object (its trials are the
    positives; 2 EPs x 4 sensors), and a held-out trial goes to the object whose HMMs give it the highest summed
    log-likelihood. Stratified k-fold over trials."""
    from sklearn.model_selection import StratifiedKFold

    from .haptic_dynamic import DynamicFeatureModel

    labels = sorted({t.object_name for t in trials})
    y = np.array([labels.index(t.object_name) for t in trials])
    pred = np.full(len(y), -1)
    for tr, te in StratifiedKFold(folds, shuffle=True, random_state=seed).split(np.zeros(len(y)), y):
        model = DynamicFeatureModel(RAW_PHASES, grid=dict(grid or RAW_HMM_GRID), seed=seed)
        # each trial is its own group: the HMM CV holds out whole trials (there is one object per class)
        model.fit([trials[i].recording for i in tr], [trials[i].segments for i in tr],
                  {o: (y[tr] == k).astype(int) for k, o in enumerate(labels)}, object_ids=np.arange(len(tr)))
        test_rec, test_seg = [trials[i].recording for i in te], [trials[i].segments for i in te]
        ll = np.stack([model.transform(o, test_rec, test_seg).sum(axis=1) for o in labels], axis=1)
        pred[te] = np.argmax(ll, axis=1)
    conf = np.zeros((len(labels), len(labels)), dtype=int)
    np.add.at(conf, (y, pred), 1)
    return {"labels": labels, "n_trials": int(len(y)), "n_correct": int(np.sum(pred == y)),
            "accuracy": float(np.mean(pred == y)), "confusion": conf.tolist(), "folds": folds, "hold_out": "trial",
            "phases": list(RAW_PHASES), "features": "dynamic (HMM log-likelihoods)",
            "trials": [t.trial for t in trials], "predicted": [labels[p] for p in pred]}
