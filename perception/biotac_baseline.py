"""Baseline zeroing of live BioTac frames, as seed 001 does (§4.1): the mean of each signal over the frames before
any contact is subtracted from every later frame, for every signal but TDC (kept absolute: its time constant, not its
offset, carries the thermal information).

:func:`touchstack.perception.haptic_static.zero_by_precontact` does this to a whole recorded trial; this class does
the same frame by frame for a stream (a device node's subscriber), so a live app sees what the offline one sees.
Missing samples (NaN) are left out of the means and stay NaN. Pure numpy; values in any unit (counts or SI), as long
as one stream keeps to one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
ZEROED = ("pdc", "pac", "tac", "electrodes")  # every signal but tdc


@dataclass(frozen=True)
class ZeroedFrame:
    pdc: float
    pac: Array
    tdc: float
    tac: float
    electrodes: Array


class StreamingBaseline:
    """Collects the first ``n_precontact`` frames of one BioTac, then zeroes every frame (those included)."""

    def __init__(self, n_precontact: int) -> None:
        if n_precontact < 1:
            raise ValueError(f"n_precontact must be ≥ 1, got {n_precontact}")
        self.n_precontact = n_precontact
        self._sums: dict[str, Array] = {}
        self._counts: dict[str, Array] = {}
        self._seen = 0
        self.means: dict[str, Array] | None = None

    @property
    def ready(self) -> bool:
        return self.means is not None

    def add(self, pdc: float, pac: Array, tdc: float, tac: float, electrodes: Array) -> ZeroedFrame | None:
        """Feed one frame; returns it zeroed once the baseline is known (None while it is still being measured)."""
        values = {"pdc": np.atleast_1d(np.asarray(pdc, float)), "pac": np.asarray(pac, float).ravel(),
                  "tac": np.atleast_1d(np.asarray(tac, float)), "electrodes": np.asarray(electrodes, float).ravel()}
        if self.means is None:
            for k, v in values.items():
                ok = ~np.isnan(v)
                # pac: one mean over all sub-samples of all frames, as in the offline zeroing
                s, c = (np.array([v[ok].sum()]), np.array([ok.sum()])) if k == "pac" else (np.where(ok, v, 0.0), ok)
                self._sums[k] = self._sums.get(k, 0.0) + s
                self._counts[k] = self._counts.get(k, 0) + c.astype(float)
            self._seen += 1
            if self._seen < self.n_precontact:
                return None
            with np.errstate(invalid="ignore", divide="ignore"):
                self.means = {k: self._sums[k] / self._counts[k] for k in ZEROED}
        m = self.means
        return ZeroedFrame(pdc=float((values["pdc"] - m["pdc"])[0]), pac=values["pac"] - m["pac"][0], tdc=float(tdc),
                           tac=float((values["tac"] - m["tac"])[0]), electrodes=values["electrodes"] - m["electrodes"])
