"""Static haptic features of seed 001 (Chu et al., PHAC-2), §5.1: 47 numbers per exploratory procedure (EP).

Per EP and per BioTac (22): PDC maximum, mean and greatest slope of the smoothed signal (Table 1); PAC energy
spectral density of the 2200 Hz vibration signal summarised by total energy, spectral centroid, variance, skewness and
kurtosis (Table 2); TAC area under the curve and the TDC exponential time constant (Table 3); the 19 electrodes reduced
by a PCA (fitted per EP on training data) to two components, each fitted by a fifth-order polynomial (12 coefficients).
Per EP from the robot (3): gripper aperture maximum and minimum, range of the gripper's vertical position (Table 5).

Signals are zeroed by their pre-contact means (all but TDC, as in §4.1) and cut into EP segments by the controller's
state; recordings without controller state (the raw biotac_penn files) are cut by detected contact instead.

Pure numpy/scipy: takes arrays in BioTac counts and SI units, returns arrays. Times come from the frame rate (device
time), never from wall time.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

FRAME_RATE_HZ = 100.0  # BioTac frames per second (seed §2.1)
PAC_PER_FRAME = 22  # PAC samples per frame, so PAC runs at 2200 Hz
N_ELECTRODES = 19
POLY_ORDER = 5  # electrode-component polynomial (seed §5.1)
N_ELECTRODE_COMPONENTS = 2

#: per-finger feature names, in output order (22)
FINGER_FEATURES: tuple[str, ...] = (
    "pdc_max_counts", "pdc_mean_counts", "pdc_max_slope_counts_per_s",
    "pac_energy_counts2_s", "pac_centroid_hz", "pac_variance_hz2", "pac_skewness", "pac_kurtosis",
    "tac_area_counts_s", "tdc_time_constant_s",
    *(f"electrode_pc{c + 1}_coef{k}" for c in range(N_ELECTRODE_COMPONENTS) for k in range(POLY_ORDER + 1)),
)
#: per-EP robot feature names (3)
ROBOT_FEATURES: tuple[str, ...] = ("aperture_max_m", "aperture_min_m", "height_range_m")
N_FINGERS = 2
FEATURES_PER_PHASE = N_FINGERS * len(FINGER_FEATURES) + len(ROBOT_FEATURES)  # 47

#: the four EPs whose features the seed uses, named as PHAC-2's controller states (Squeeze, Hold, Slow Slide, Fast Slide)
PHAC2_PHASES: tuple[str, ...] = ("SQUEEZE_SET_PRESSURE_SLOW", "HOLD_FOR_10_SECONDS", "SLIDE_5CM", "MOVE_DOWN_5CM")


@dataclass(frozen=True)
class FingerSignals:
    """One BioTac's frames. Raw counts; n frames at ``FRAME_RATE_HZ``."""

    pdc: Array  # (n,) static fluid pressure
    pac: Array  # (n, 22) dynamic fluid pressure, 22 samples per frame
    tdc: Array  # (n,) core temperature
    tac: Array  # (n,) core temperature change
    electrodes: Array  # (n, 19) electrode impedances

    def __post_init__(self) -> None:
        n = len(self.pdc)
        for name, want in (("pac", (n, PAC_PER_FRAME)), ("tdc", (n,)), ("tac", (n,)), ("electrodes", (n, N_ELECTRODES))):
            got = np.shape(getattr(self, name))
            if got != want:
                raise ValueError(f"FingerSignals.{name} has shape {got}, expected {want} (pdc has {n} frames)")

    @property
    def n_frames(self) -> int:
        return len(self.pdc)

    def sliced(self, s: slice) -> "FingerSignals":
        return FingerSignals(self.pdc[s], self.pac[s], self.tdc[s], self.tac[s], self.electrodes[s])


@dataclass(frozen=True)
class TrialRecording:
    """One trial: two BioTacs, optional robot channels and controller state, all on the BioTac frame clock.

    ``state`` holds the controller's state name per frame (PHAC-2 names such as ``SQUEEZE_SET_PRESSURE_SLOW``); when it
    is None, segment by contact (``segment_by_contact``). ``aperture_m`` is the distance between the fingertips and
    ``height_m`` the gripper's vertical position; without them the robot features are NaN.
    """

    fingers: tuple[FingerSignals, ...]
    frame_rate_hz: float = FRAME_RATE_HZ
    aperture_m: Array | None = None
    height_m: Array | None = None
    state: NDArray[np.str_] | None = None
    meta: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.fingers) != N_FINGERS:
            raise ValueError(f"TrialRecording needs {N_FINGERS} fingers, got {len(self.fingers)}")
        n = self.fingers[0].n_frames
        for i, f in enumerate(self.fingers):
            if f.n_frames != n:
                raise ValueError(f"finger {i} has {f.n_frames} frames, finger 0 has {n}")
        for name in ("aperture_m", "height_m", "state"):
            v = getattr(self, name)
            if v is not None and len(v) != n:
                raise ValueError(f"TrialRecording.{name} has {len(v)} frames, the BioTacs have {n}")

    @property
    def n_frames(self) -> int:
        return self.fingers[0].n_frames

    def sliced(self, s: slice) -> "TrialRecording":
        cut = (lambda v: None if v is None else v[s])
        return replace(self, fingers=tuple(f.sliced(s) for f in self.fingers), aperture_m=cut(self.aperture_m),
                       height_m=cut(self.height_m), state=cut(self.state))


# ---------------------------------------------------------------- zeroing and segmentation

def zero_by_precontact(trial: TrialRecording, n_precontact: int) -> TrialRecording:
    """Subtract each BioTac signal's mean over the first ``n_precontact`` frames (before any contact), except TDC,
    which stays absolute because its time constant, not its offset, carries the thermal information (seed §4.1)."""
    if not 1 <= n_precontact <= trial.n_frames:
        raise ValueError(f"n_precontact={n_precontact} must be in 1..{trial.n_frames} (the trial's frame count)")
    pre = slice(0, n_precontact)
    fingers = []
    for f in trial.fingers:
        fingers.append(FingerSignals(
            pdc=np.asarray(f.pdc, float) - np.mean(f.pdc[pre]),
            pac=np.asarray(f.pac, float) - np.mean(f.pac[pre]),  # one mean over all 22 sub-samples
            tdc=np.asarray(f.tdc, float),
            tac=np.asarray(f.tac, float) - np.mean(f.tac[pre]),
            electrodes=np.asarray(f.electrodes, float) - np.mean(f.electrodes[pre], axis=0)))
    return replace(trial, fingers=tuple(fingers))


def first_state_frame(state: Sequence[str] | NDArray[np.str_], names: Sequence[str]) -> int:
    """Index of the first frame whose state is one of ``names`` (the frames before it are pre-contact)."""
    hit = np.flatnonzero(np.isin(np.asarray(state), list(names)))
    if len(hit) == 0:
        raise ValueError(f"none of the states {list(names)} occurs in this trial's controller state")
    return int(hit[0])


def segment_by_state(state: Sequence[str] | NDArray[np.str_], phases: Sequence[str]) -> dict[str, slice]:
    """Frames of each EP: from the first to the last frame the controller spent in that state."""
    st = np.asarray(state)
    out: dict[str, slice] = {}
    for p in phases:
        idx = np.flatnonzero(st == p)
        if len(idx) == 0:
            raise ValueError(f"controller state {p!r} never occurs in this trial; states seen: {sorted(set(st.tolist()))}")
        out[p] = slice(int(idx[0]), int(idx[-1]) + 1)
    return out


def segment_by_contact(pdc_zeroed_counts: Array, threshold_counts: float = 40.0, min_duration_s: float = 1.0,
                       merge_gap_s: float = 0.5, frame_rate_hz: float = FRAME_RATE_HZ) -> list[slice]:
    """Contact episodes where the zeroed PDC (summed over fingers by the caller, or one finger) exceeds a threshold.

    Gaps shorter than ``merge_gap_s`` are bridged (a slide can briefly unload a finger) and episodes shorter than
    ``min_duration_s`` are dropped (the centring tap lasts about 0.25 s)."""
    on = np.asarray(pdc_zeroed_counts, float) > threshold_counts
    edges = np.flatnonzero(np.diff(np.r_[0, on.astype(np.int8), 0]))
    runs = [[int(a), int(b)] for a, b in zip(edges[::2], edges[1::2])]
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and a - merged[-1][1] < merge_gap_s * frame_rate_hz:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    return [slice(a, b) for a, b in merged if b - a >= min_duration_s * frame_rate_hz]


# ---------------------------------------------------------------- single-channel features

def smooth(x: Array, window: int) -> Array:
    """Centred moving average with edge padding (same length as x)."""
    x = np.asarray(x, float)
    if window <= 1 or len(x) < 2:
        return x.copy()
    w = min(window, len(x))
    pad = np.pad(x, (w // 2, w - 1 - w // 2), mode="edge")
    return np.convolve(pad, np.ones(w) / w, mode="valid")


def pdc_features(pdc: Array, frame_rate_hz: float = FRAME_RATE_HZ, smooth_s: float = 0.1) -> tuple[float, float, float]:
    """Table 1: maximum, mean, and greatest frame-to-frame rise of the smoothed PDC (in counts per second)."""
    x = np.asarray(pdc, float)
    if len(x) == 0:
        raise ValueError("pdc_features got an empty segment")
    s = smooth(x, int(round(smooth_s * frame_rate_hz)))
    slope = float(np.max(np.diff(s)) * frame_rate_hz) if len(s) > 1 else 0.0
    return float(np.max(x)), float(np.mean(x)), slope


def energy_spectral_density(x: Array, sample_rate_hz: float) -> tuple[Array, Array]:
    """One-sided energy spectral density of a finite signal (eq. 2, ESD = |F|^2 / 2pi, expressed per Hz).

    Returns (f_hz, esd) with esd in counts^2 s / Hz, scaled so that its integral over 0..fs/2 equals the signal's
    energy sum(x^2)/fs (Parseval), which makes energies comparable across segments of any length."""
    x = np.asarray(x, float)
    n = len(x)
    dt = 1.0 / sample_rate_hz
    spec = np.fft.rfft(x) * dt  # continuous-time Fourier transform estimate, counts s
    esd = np.abs(spec) ** 2  # counts^2 s^2 = counts^2 s / Hz
    if n > 1:  # double the bins that stand for both +f and -f
        esd[1:(n + 1) // 2 if n % 2 else n // 2] *= 2.0
    return np.asarray(np.fft.rfftfreq(n, dt), float), np.asarray(esd, float)


def pac_features(pac: Array, frame_rate_hz: float = FRAME_RATE_HZ) -> tuple[float, float, float, float, float]:
    """Table 2 on the 2200 Hz PAC signal of one segment: total energy, spectral centroid (Hz), variance (Hz^2),
    skewness and (excess) kurtosis of the energy spectral density. The segment's mean is removed first."""
    p = np.asarray(pac, float)
    x = p.reshape(-1) if p.ndim == 2 else p
    if len(x) < 4:
        raise ValueError(f"pac_features needs at least 4 PAC samples, got {len(x)}")
    fs = frame_rate_hz * (p.shape[1] if p.ndim == 2 else PAC_PER_FRAME)
    f, esd = energy_spectral_density(x - x.mean(), fs)
    df = f[1] - f[0]
    total = float(np.sum(0.5 * (esd[1:] + esd[:-1])) * df)  # trapezoid, Table 2's 1/2 sum(ESD_k + ESD_k+1) dw
    w = esd.sum()
    if w <= 0.0:  # a perfectly flat segment has no spectrum to describe
        return 0.0, 0.0, 0.0, 0.0, 0.0
    sc = float(np.sum(esd * f) / w)
    sv = float(np.sum(esd * (f - sc) ** 2) / w)
    if sv <= 0.0:
        return total, sc, 0.0, 0.0, 0.0
    ss = float(np.sum(esd * (f - sc) ** 3) / w / sv ** 1.5)
    sk = float(np.sum(esd * (f - sc) ** 4) / w / sv ** 2 - 3.0)
    return total, sc, sv, ss, sk


def tac_area(tac: Array, frame_rate_hz: float = FRAME_RATE_HZ) -> float:
    """Table 3: trapezoidal area under the (zeroed) TAC curve, in counts * s."""
    x = np.asarray(tac, float)
    if len(x) < 2:
        return 0.0
    return float(np.sum(0.5 * (x[1:] + x[:-1])) / frame_rate_hz)


def tdc_time_constant(tdc: Array, frame_rate_hz: float = FRAME_RATE_HZ) -> float:
    """Table 3: time constant tau (s) of the fit TDC(t) ~ p1 + p2 exp(-t / tau).

    Solved by variable projection: for fixed tau the model is linear in (p1, p2), so tau is found by a log-spaced scan
    then a bounded 1-D refinement, which needs no starting guess and cannot diverge. tau is bounded to
    [one frame, 100 x segment length]; a signal with no decay (flat or linear drift) returns the upper bound."""
    y = np.asarray(tdc, float)
    n = len(y)
    if n < 4:
        raise ValueError(f"tdc_time_constant needs at least 4 frames, got {n}")
    t = np.arange(n) / frame_rate_hz
    lo = 1.0 / frame_rate_hz
    hi = 100.0 * max(float(t[-1]), lo)
    yc = y - y.mean()
    if not np.any(yc):
        return hi

    def sse(log_tau: float) -> float:
        e = np.exp(-t / np.exp(log_tau))
        ec = e - e.mean()
        denom = float(ec @ ec)
        if denom < 1e-300:
            return float(yc @ yc)
        return float(yc @ yc - (ec @ yc) ** 2 / denom)

    from scipy.optimize import minimize_scalar

    grid = np.linspace(np.log(lo), np.log(hi), 60)
    vals = np.array([sse(g) for g in grid])
    i = int(np.argmin(vals))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    if a == b:
        return float(np.exp(grid[i]))
    res = minimize_scalar(sse, bounds=(a, b), method="bounded", options={"xatol": 1e-6})
    return float(np.exp(res.x if res.fun <= vals[i] else grid[i]))


def poly_coefficients(y: Array, order: int = POLY_ORDER) -> Array:
    """Least-squares polynomial of ``order`` over normalised time u in [0, 1] (so EPs of different length compare);
    coefficients in increasing power of u. ``y`` may be (n,) or (n, k) (k columns fitted at once, result (order+1, k)).
    Short segments are padded with zeros for the missing high orders."""
    y = np.asarray(y, float)
    n = len(y)
    if n == 0:
        raise ValueError("poly_coefficients got an empty segment")
    u = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
    deg = min(order, n - 1)
    c = np.polynomial.polynomial.polyfit(u, y, deg) if deg > 0 else np.mean(y, axis=0, keepdims=True)
    pad = np.zeros((order - deg,) + y.shape[1:])
    return np.concatenate([np.atleast_1d(c).reshape((deg + 1,) + y.shape[1:]), pad])


def robot_features(aperture_m: Array | None, height_m: Array | None) -> tuple[float, float, float]:
    """Table 5: aperture maximum and minimum, range of the gripper's vertical position (NaN when not recorded)."""
    nan = float("nan")
    amax = float(np.max(aperture_m)) if aperture_m is not None and len(aperture_m) else nan
    amin = float(np.min(aperture_m)) if aperture_m is not None and len(aperture_m) else nan
    hr = float(np.ptp(height_m)) if height_m is not None and len(height_m) else nan
    return amax, amin, hr


# ---------------------------------------------------------------- the per-EP extractor

@dataclass
class ElectrodePCA:
    """Per-EP two-component PCA of the 19 (zeroed) electrodes, fitted on the frames of the training trials."""

    mean: Array
    components: Array  # (2, 19)
    explained_variance_ratio: Array  # (2,)

    @classmethod
    def fit(cls, frames: Array, n_components: int = N_ELECTRODE_COMPONENTS) -> "ElectrodePCA":
        x = np.asarray(frames, float)
        if x.ndim != 2 or x.shape[1] != N_ELECTRODES or len(x) < n_components + 1:
            raise ValueError(f"ElectrodePCA.fit needs (n >= {n_components + 1}, {N_ELECTRODES}) frames, got {x.shape}")
        mu = x.mean(axis=0)
        # eigen-decomposition of the 19 x 19 covariance: same axes as an SVD of the frames, far cheaper for many frames
        xc = x - mu
        evals, evecs = np.linalg.eigh(xc.T @ xc)
        order = np.argsort(evals)[::-1]
        var, vt = np.clip(evals[order], 0.0, None), evecs[:, order].T
        # sign convention: largest loading positive, so refits on similar data give comparable coefficients
        comps = vt[:n_components].copy()
        comps *= np.sign(comps[np.arange(n_components), np.argmax(np.abs(comps), axis=1)])[:, None]
        return cls(mu, comps, var[:n_components] / max(var.sum(), 1e-300))

    def transform(self, frames: Array) -> Array:
        return (np.asarray(frames, float) - self.mean) @ self.components.T


def finger_features(f: FingerSignals, pca: ElectrodePCA, frame_rate_hz: float = FRAME_RATE_HZ) -> Array:
    """The 22 features of one BioTac over one EP segment (already zeroed), in ``FINGER_FEATURES`` order."""
    if f.n_frames < 4:
        raise ValueError(f"an EP segment needs at least 4 frames, got {f.n_frames}")
    comps = pca.transform(f.electrodes)
    return np.r_[pdc_features(f.pdc, frame_rate_hz), pac_features(f.pac, frame_rate_hz),
                 tac_area(f.tac, frame_rate_hz), tdc_time_constant(f.tdc, frame_rate_hz),
                 poly_coefficients(comps).T.ravel()]  # component-major: pc1 coef0..5, then pc2


def phase_features(trial: TrialRecording, pca: ElectrodePCA) -> Array:
    """The 47 features of one EP segment: 22 per finger, then the 3 robot features."""
    return np.r_[[*finger_features(trial.fingers[0], pca, trial.frame_rate_hz)],
                 [*finger_features(trial.fingers[1], pca, trial.frame_rate_hz)],
                 robot_features(trial.aperture_m, trial.height_m)]


def feature_names(phases: Sequence[str]) -> list[str]:
    """Column names of ``StaticFeatureExtractor.transform``: ``<phase>/<finger_i|robot>/<feature>``."""
    names = []
    for p in phases:
        for i in range(N_FINGERS):
            names += [f"{p}/finger_{i}/{n}" for n in FINGER_FEATURES]
        names += [f"{p}/robot/{n}" for n in ROBOT_FEATURES]
    return names


@dataclass
class StaticFeatureExtractor:
    """Fits the per-EP electrode PCAs on training trials, then maps a trial's EP segments to 47 features per EP.

    Inputs are zeroed trials with their segments (``{phase: slice}``), so the same extractor serves PHAC-2-style
    recordings segmented by controller state, rig recordings, and the raw files segmented by contact."""

    phases: tuple[str, ...]
    pcas: dict[str, ElectrodePCA] = field(default_factory=dict)

    def fit(self, trials: Sequence[TrialRecording], segments: Sequence[Mapping[str, slice]]) -> "StaticFeatureExtractor":
        if len(trials) != len(segments) or not trials:
            raise ValueError(f"fit needs one segment map per trial, got {len(trials)} trials, {len(segments)} maps")
        for p in self.phases:
            frames = [f.electrodes[seg[p]] for tr, seg in zip(trials, segments) for f in tr.fingers]
            self.pcas[p] = ElectrodePCA.fit(np.concatenate(frames))
        return self

    def transform_one(self, trial: TrialRecording, segments: Mapping[str, slice]) -> Array:
        if not self.pcas:
            raise RuntimeError("StaticFeatureExtractor.transform before fit: call fit(training trials) first")
        missing = [p for p in self.phases if p not in segments]
        if missing:
            raise ValueError(f"trial has no segment for EP(s) {missing}; segments given: {list(segments)}")
        return np.concatenate([phase_features(trial.sliced(segments[p]), self.pcas[p]) for p in self.phases])

    def transform(self, trials: Sequence[TrialRecording], segments: Sequence[Mapping[str, slice]]) -> Array:
        return np.stack([self.transform_one(t, s) for t, s in zip(trials, segments)])

    @property
    def names(self) -> list[str]:
        return feature_names(self.phases)

    def to_arrays(self) -> dict[str, Array]:
        out: dict[str, Array] = {}
        for p, pca in self.pcas.items():
            out[f"{p}__mean"], out[f"{p}__components"] = pca.mean, pca.components
            out[f"{p}__evr"] = pca.explained_variance_ratio
        return out

    @classmethod
    def from_arrays(cls, phases: Sequence[str], arrays: Mapping[str, Array]) -> "StaticFeatureExtractor":
        pcas = {p: ElectrodePCA(np.asarray(arrays[f"{p}__mean"]), np.asarray(arrays[f"{p}__components"]),
                                np.asarray(arrays[f"{p}__evr"])) for p in phases}
        return cls(tuple(phases), pcas)
