"""Seed 000 (Chitta et al.) perception: contact instants, the six generic tactile features, the high-frequency
tactile feature, and the decision-tree evaluation. Pure: arrays in, numbers out.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

FloatArray = NDArray[np.float64]
FEATURE_NAMES = ("p_first_m", "p_steady_m", "f_steady_n", "dt_s", "dp_dt_m_s", "df_dt_n_s")


@dataclass(frozen=True)
class GraspFeatures:
    """Table I of seed 000, in SI units, plus the instants they were taken at."""

    p_first_m: float
    p_steady_m: float
    f_steady_n: float
    dt_s: float
    dp_dt_m_s: float
    df_dt_n_s: float
    t_first_s: float
    t_steady_s: float
    f_first_n: float

    def vector(self) -> FloatArray:
        return np.array([getattr(self, n) for n in FEATURE_NAMES])

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


class NoContactError(ValueError):
    """The signals never show both fingers in contact (eq. 1 has no solution)."""


def first_contact_index(force_n: ArrayLike, threshold_n: float) -> int:
    """Eq. 1: the first sample where the force exceeds F. ``force_n`` (n,) or (n, fingers): every finger must."""
    f = np.asarray(force_n, dtype=float)
    both = np.abs(f) > threshold_n if f.ndim == 1 else np.all(np.abs(f) > threshold_n, axis=1)
    idx = np.flatnonzero(both)
    if idx.size == 0:
        raise NoContactError(f"the force never exceeds F = {threshold_n} N on every finger")
    return int(idx[0])


def steady_index(t_s: ArrayLike, position_m: ArrayLike, first: int, velocity_threshold_m_s: float,
                 smoothing_s: float = 0.05) -> int:
    """Eq. 2: the first sample after first contact where |ṗ| < V.

    ṗ is the derivative of the position smoothed over ``smoothing_s`` (encoder quantisation makes a raw
    difference jump between 0 and one count per sample). Returns the last sample if the fingers never settle.
    """
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(position_m, dtype=float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    w = max(1, int(round(smoothing_s / dt)))
    kernel = np.ones(w) / w
    ps = np.convolve(p, kernel, mode="same")
    # the boundary of a 'same' convolution is biased; use the raw values there
    ps[: w // 2] = p[: w // 2]
    ps[len(p) - w // 2:] = p[len(p) - w // 2:]
    v = np.gradient(ps, t)
    # search from one window after contact so the contact transient itself does not count as rest
    start = min(len(t) - 1, first + w)
    idx = np.flatnonzero(np.abs(v[start:]) < velocity_threshold_m_s)
    return int(start + idx[0]) if idx.size else len(t) - 1


def grasp_features(t_s: ArrayLike, position_m: ArrayLike, force_n: ArrayLike, *, contact_threshold_n: float = 0.5,
                   velocity_threshold_m_s: float = 0.001) -> GraspFeatures:
    """The six generic features (eq. 3–7) from any gripper's position and fingertip-force signals.

    ``force_n`` is (n,) summed force, or (n, fingers) per-finger force (first contact needs every finger; the
    force features use the per-sample mean over fingers).
    """
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(position_m, dtype=float)
    f = np.asarray(force_n, dtype=float)
    if not (len(t) == len(p) == len(f)):
        raise ValueError(f"t, p and f must have equal length, got {len(t)}, {len(p)}, {len(f)}")
    i0 = first_contact_index(f, contact_threshold_n)
    i1 = steady_index(t, p, i0, velocity_threshold_m_s)
    fsum = f if f.ndim == 1 else f.mean(axis=1)
    dt = max(t[i1] - t[i0], 1e-9)
    return GraspFeatures(
        p_first_m=float(p[i0]), p_steady_m=float(p[i1]), f_steady_n=float(fsum[i1]), dt_s=float(dt),
        dp_dt_m_s=float((p[i1] - p[i0]) / dt), df_dt_n_s=float((fsum[i1] - fsum[i0]) / dt),
        t_first_s=float(t[i0]), t_steady_s=float(t[i1]), f_first_n=float(fsum[i0]))


def sampling_rate_hz(t_s: ArrayLike) -> float:
    t = np.asarray(t_s, dtype=float)
    if len(t) < 2:
        raise ValueError("need at least two samples to know the sampling rate")
    return float(1.0 / np.median(np.diff(t)))


def highpass_norm(t_s: ArrayLike, taxels: ArrayLike, cutoff_hz: float = 5.0) -> FloatArray:
    """Eq. 16: first-order Butterworth high-pass at ``cutoff_hz`` designed for the signal's own sampling rate,
    applied per taxel, then the Euclidean norm across taxels. ``taxels`` is (n, k)."""
    x = np.asarray(taxels, dtype=float)
    fs = sampling_rate_hz(t_s)
    if cutoff_hz >= fs / 2:
        raise ValueError(f"cutoff {cutoff_hz} Hz is not below the Nyquist frequency of {fs:.1f} Hz sampling")
    b, a = signal.butter(1, cutoff_hz, btype="highpass", fs=fs)
    # start the filter at rest on the first sample so a static offset does not ring in
    zi = signal.lfilter_zi(b, a)
    y = np.column_stack([signal.lfilter(b, a, x[:, i], zi=zi * x[0, i])[0] for i in range(x.shape[1])])
    return np.asarray(np.sqrt((y**2).sum(axis=1)), dtype=float)


def highpass_feature(t_s: ArrayLike, taxels: ArrayLike, cutoff_hz: float = 5.0) -> tuple[float, float]:
    """Eq. 17–18: mean μ and standard deviation σ of the combined high-passed signal over the window given."""
    s = highpass_norm(t_s, taxels, cutoff_hz)
    return float(s.mean()), float(s.std(ddof=1)) if len(s) > 1 else 0.0
