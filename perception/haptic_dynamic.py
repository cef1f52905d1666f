"""Dynamic haptic features of seed 001 (Chu et al., PHAC-2), §5.2: HMM log-likelihoods of discretised signals.

Per EP and sensor (PDC, PAC, TAC, electrodes; both fingers side by side as one n x d matrix):
  1. PCA keeping 97 % of the variance (fitted on all training frames of that EP and sensor),
  2. linear resampling of each trial to m steps,
  3. k-means vector quantisation of the resampled vectors to s symbols,
  4. a discrete HMM with h hidden states per adjective, EP and sensor, trained by Baum-Welch on the positive trials.
The feature of a trial is its log-likelihood under each of the 16 (4 EPs x 4 sensors) HMMs of an adjective.
(h, m, s) come from the seed's grid (Table 6) by cross-validated log-likelihood: positives split by object, 2/3 to
train and 1/3 held out. Log-likelihoods of different m and s are not on one scale (longer sequences and larger
alphabets are less probable), so the CV score is the held-out log-likelihood per step minus that of a uniform
model (+log s): the information the HMM gains per symbol. Uses hmmlearn's CategoricalHMM.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .haptic_static import TrialRecording

Array = NDArray[np.float64]
SENSORS: tuple[str, ...] = ("pdc", "pac", "tac", "electrodes")
SEED_GRID: dict[str, tuple[int, ...]] = {"h": (12, 15, 18), "m": (20, 25, 30), "s": (5, 10, 12)}
VARIANCE_KEPT = 0.97
PRIOR = 1.05  # Dirichlet prior: 0.05 pseudo-counts on start, transition and emission rows, so no probability is 0


def sensor_matrix(trial: TrialRecording, sensor: str) -> Array:
    """(n, d) frames of one sensor, both fingers side by side (PAC: the 22 sub-samples of each frame as channels)."""
    if sensor not in SENSORS:
        raise ValueError(f"unknown sensor {sensor!r}; choose one of {SENSORS}")
    cols = []
    for f in trial.fingers:
        v = np.asarray(getattr(f, sensor), float)
        cols.append(v[:, None] if v.ndim == 1 else v)
    return np.concatenate(cols, axis=1)


def resample(x: Array, m: int) -> Array:
    """Linear interpolation of an (n, r) sequence to (m, r) over normalised time."""
    x = np.asarray(x, float)
    if x.ndim == 1:
        x = x[:, None]
    n = len(x)
    if n == 0:
        raise ValueError("cannot resample an empty segment")
    if n == 1:
        return np.repeat(x, m, axis=0)
    u_old, u_new = np.linspace(0, 1, n), np.linspace(0, 1, m)
    return np.stack([np.interp(u_new, u_old, x[:, j]) for j in range(x.shape[1])], axis=1)


@dataclass
class Discretizer:
    """PCA (97 % variance) + resampling to m + k-means to s symbols, for one EP and sensor."""

    mean: Array
    components: Array  # (r, d)
    scale: Array  # (r,) per-component sd, so k-means sees comparable axes
    m: int
    centers: Array  # (s, r)

    @staticmethod
    def fit_pca(frames: Array, variance: float = VARIANCE_KEPT) -> tuple[Array, Array, Array]:
        x = np.asarray(frames, float)
        mu = x.mean(axis=0)
        xc = x - mu
        evals, evecs = np.linalg.eigh(xc.T @ xc)  # d x d covariance: cheap for long recordings
        order = np.argsort(evals)[::-1]
        var, vt = np.clip(evals[order], 0.0, None), evecs[:, order].T
        total = var.sum()
        r = 1 if total <= 0 else int(np.searchsorted(np.cumsum(var) / total, variance) + 1)
        r = min(r, len(var))
        scale = np.sqrt(var[:r] / max(len(x) - 1, 1))
        return mu, vt[:r], np.where(scale > 1e-12, scale, 1.0)

    @classmethod
    def fit(cls, sequences: Sequence[Array], m: int, s: int, seed: int = 0,
            pca: tuple[Array, Array, Array] | None = None) -> "Discretizer":
        from sklearn.cluster import KMeans

        if not sequences:
            raise ValueError("Discretizer.fit needs at least one sequence")
        mu, comps, scale = pca if pca is not None else cls.fit_pca(np.concatenate(sequences))
        proj = [resample(((np.asarray(q, float) - mu) @ comps.T) / scale, m) for q in sequences]
        pts = np.concatenate(proj)
        k = min(s, len(np.unique(np.round(pts, 9), axis=0)))
        km = KMeans(n_clusters=max(k, 1), n_init=4, random_state=seed).fit(pts)
        return cls(mu, comps, scale, m, km.cluster_centers_)

    def transform(self, seq: Array) -> NDArray[np.int64]:
        z = resample(((np.asarray(seq, float) - self.mean) @ self.components.T) / self.scale, self.m)
        d2 = ((z[:, None, :] - self.centers[None, :, :]) ** 2).sum(-1)
        return np.argmin(d2, axis=1).astype(np.int64)


def fit_hmm(sequences: Sequence[NDArray[np.int64]], h: int, s: int, seed: int = 0, n_iter: int = 25):  # type: ignore[no-untyped-def]
    """Baum-Welch (EM) on symbol sequences; s symbols, h hidden states; Dirichlet-smoothed so that any sequence has a
    finite likelihood."""
    from hmmlearn.hmm import CategoricalHMM

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)  # "not converging" chatter on tiny data sets
    x = np.concatenate(sequences).reshape(-1, 1)
    model = CategoricalHMM(n_components=h, n_features=s, n_iter=n_iter, tol=1e-3, random_state=seed,
                           startprob_prior=PRIOR, transmat_prior=PRIOR, emissionprob_prior=PRIOR)
    model.fit(x, [len(q) for q in sequences])
    return model


def sequence_loglik(model, seq: NDArray[np.int64]) -> float:  # type: ignore[no-untyped-def]
    return float(model.score(np.asarray(seq).reshape(-1, 1)))


def split_positive_objects(object_ids: NDArray, rng: np.random.Generator) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """2/3 of the positive objects to train, 1/3 held out (the seed's HMM CV); one object: split its trials."""
    objs = np.unique(object_ids)
    if len(objs) == 1:
        idx = rng.permutation(len(object_ids))
        held = np.zeros(len(object_ids), bool)
        held[idx[: max(1, len(idx) // 3)]] = True
        return ~held, held
    n_held = max(1, int(round(len(objs) / 3)))
    held = np.isin(object_ids, rng.choice(objs, n_held, replace=False))
    return ~held, held


@dataclass
class ChannelModel:
    """The discretiser and HMM of one (adjective, EP, sensor), with its chosen (h, m, s) and CV score."""

    discretizer: Discretizer
    hmm: object
    h: int
    m: int
    s: int
    cv_gain_nats_per_step: float

    def loglik(self, seq: Array) -> float:
        return sequence_loglik(self.hmm, self.discretizer.transform(seq))


@dataclass
class DynamicFeatureModel:
    """Per (EP, sensor): shared PCAs and per-(m, s) discretisers fitted on all training trials; per adjective: one
    HMM per (EP, sensor) trained on that adjective's positive trials. ``transform`` gives len(phases) x len(sensors)
    log-likelihoods per trial and adjective, ordered EP-major."""

    phases: tuple[str, ...]
    sensors: tuple[str, ...] = SENSORS
    grid: Mapping[str, Sequence[int]] = field(default_factory=lambda: dict(SEED_GRID))
    seed: int = 0
    channels: dict[str, dict[tuple[str, str], ChannelModel]] = field(default_factory=dict)

    def _sequences(self, trials: Sequence[TrialRecording], segments: Sequence[Mapping[str, slice]], phase: str,
                   sensor: str) -> list[Array]:
        return [sensor_matrix(t.sliced(seg[phase]), sensor) for t, seg in zip(trials, segments)]

    def fit(self, trials: Sequence[TrialRecording], segments: Sequence[Mapping[str, slice]],
            labels: Mapping[str, NDArray], object_ids: NDArray) -> "DynamicFeatureModel":
        """``labels``: adjective -> 0/1 per trial. Discretisers use every training trial (no labels); HMMs use the
        positives; (h, m, s) by held-out log-likelihood gain on positives of held-out objects."""
        if len(trials) != len(segments):
            raise ValueError(f"{len(trials)} trials but {len(segments)} segment maps")
        object_ids = np.asarray(object_ids)
        rng = np.random.default_rng(self.seed)
        for ph in self.phases:
            for se in self.sensors:
                seqs = self._sequences(trials, segments, ph, se)
                pca = Discretizer.fit_pca(np.concatenate(seqs))
                disc = {(m, s): Discretizer.fit(seqs, m, s, self.seed, pca) for m in self.grid["m"] for s in self.grid["s"]}
                symbols = {k: [d.transform(q) for q in seqs] for k, d in disc.items()}
                for adj, y in labels.items():
                    pos = np.flatnonzero(np.asarray(y) == 1)
                    if len(pos) < 2:
                        raise ValueError(f"adjective {adj!r} has {len(pos)} positive trial(s); an HMM needs 2 or more")
                    tr, held = split_positive_objects(object_ids[pos], rng)
                    best: tuple[float, tuple[int, int, int]] | None = None
                    for (m, s), sym in symbols.items():
                        for h in self.grid["h"]:
                            hmm = fit_hmm([sym[i] for i in pos[tr]], h, s, self.seed)
                            ll = float(np.mean([sequence_loglik(hmm, sym[i]) for i in pos[held]]))
                            gain = ll / m + math.log(s)
                            if best is None or gain > best[0]:
                                best = (gain, (h, m, s))
                    assert best is not None
                    h, m, s = best[1]
                    hmm = fit_hmm([symbols[(m, s)][i] for i in pos], h, s, self.seed)
                    self.channels.setdefault(adj, {})[(ph, se)] = ChannelModel(disc[(m, s)], hmm, h, m, s, best[0])
        return self

    def transform(self, adjective: str, trials: Sequence[TrialRecording],
                  segments: Sequence[Mapping[str, slice]]) -> Array:
        if adjective not in self.channels:
            raise KeyError(f"no HMMs for adjective {adjective!r}; fitted: {sorted(self.channels)}")
        ch = self.channels[adjective]
        out = np.empty((len(trials), len(self.phases) * len(self.sensors)))
        for i, (t, seg) in enumerate(zip(trials, segments)):
            out[i] = [ch[(ph, se)].loglik(sensor_matrix(t.sliced(seg[ph]), se))
                      for ph in self.phases for se in self.sensors]
        return out

    def feature_names(self) -> list[str]:
        return [f"{ph}/{se}/loglik" for ph in self.phases for se in self.sensors]
