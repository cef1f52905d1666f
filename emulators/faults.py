"""Fault state of one emulated device: what the rig does to its bytes, and what its emulator can read.

Faults are set through the rig's control channel or :class:`touchstack.emulators.rig.FaultControl`; they take effect at
a step boundary in the physics thread, so with the same seed and the same fault commands at the same simulation times
the same bytes are dropped or corrupted. Each device draws from its own generator (the rig seed and the device name).

Directions: ``"to_host"`` (bytes/frames/replies the device sends), ``"to_device"`` (what the host sends), ``"both"``.
An emulator reads ``ctx.faults.drift.at(t_s)`` (an offset in its primary physical unit, e.g. Pa or N, added to what it
measures) and ``ctx.faults.stalled``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

Direction = Literal["to_host", "to_device", "both"]
DIRECTIONS: tuple[str, ...] = ("to_host", "to_device", "both")


@dataclass
class ByteFault:
    """Drop or corrupt each byte (or frame, or transaction) with ``probability``, at most ``count`` times."""

    probability: float = 1.0
    count: int | None = None  # remaining hits; None = until cleared
    direction: str = "to_host"

    def applies(self, direction: str) -> bool:
        return self.direction in (direction, "both") and (self.count is None or self.count > 0)


@dataclass
class DelayFault:
    delay_s: float
    until_s: float | None = None  # sim time the delay ends; None = until cleared
    direction: str = "to_host"

    def extra_s(self, direction: str, t_s: float) -> float:
        if self.direction not in (direction, "both") or (self.until_s is not None and t_s >= self.until_s):
            return 0.0
        return self.delay_s


@dataclass(frozen=True)
class Drift:
    """A sensor drift an emulator adds to what it measures: ``offset + rate_per_s · (t − since_s)``."""

    offset: float = 0.0
    rate_per_s: float = 0.0
    since_s: float = 0.0

    def at(self, t_s: float) -> float:
        return self.offset + self.rate_per_s * max(0.0, t_s - self.since_s)


@dataclass
class FaultCounts:
    dropped: int = 0
    corrupted: int = 0
    delayed: int = 0
    stalled_discarded: int = 0  # bytes/frames/transactions discarded while stalled or unplugged


class DeviceFaults:
    """Mutated only in the physics thread; emulators read ``drift`` and ``stalled``."""

    def __init__(self, rng: np.random.Generator | None = None) -> None:
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.drop: ByteFault | None = None
        self.corrupt: ByteFault | None = None
        self.delay: DelayFault | None = None
        self.stalled = False
        self.stall_until_s: float | None = None
        self.unplugged = False
        self.drift = Drift()
        self.counts = FaultCounts()

    def update(self, t_s: float) -> None:
        if self.stalled and self.stall_until_s is not None and t_s >= self.stall_until_s:
            self.stalled, self.stall_until_s = False, None
        if self.delay is not None and self.delay.until_s is not None and t_s >= self.delay.until_s:
            self.delay = None

    @property
    def silent(self) -> bool:
        """The device neither hears nor answers (stalled or unplugged)."""
        return self.stalled or self.unplugged

    def _hits(self, fault: ByteFault | None, direction: str, n: int) -> np.ndarray:
        if fault is None or n == 0 or not fault.applies(direction):
            return np.zeros(n, dtype=bool)
        hits = self.rng.random(n) < fault.probability
        if fault.count is not None:
            idx = np.flatnonzero(hits)
            if len(idx) > fault.count:
                hits[idx[fault.count:]] = False
            fault.count -= int(min(len(idx), fault.count))
        return hits

    def filter_bytes(self, data: bytes, direction: str) -> bytes:
        """Apply drop then corrupt (a single flipped bit per hit byte) to a byte stream."""
        if not data or (self.drop is None and self.corrupt is None):
            return data
        arr = np.frombuffer(data, dtype=np.uint8).copy()
        keep = ~self._hits(self.drop, direction, len(arr))
        arr = arr[keep]
        self.counts.dropped += int(len(data) - len(arr))
        flip = self._hits(self.corrupt, direction, len(arr))
        if flip.any():
            bits = self.rng.integers(0, 8, size=int(flip.sum()))
            arr[flip] ^= (np.uint8(1) << bits.astype(np.uint8))
            self.counts.corrupted += int(flip.sum())
        return arr.tobytes()

    def filter_frame(self, payload: bytes, direction: str) -> bytes | None:
        """For frames and transactions, a unit is dropped (None) or gets one flipped bit in its payload."""
        if self._hits(self.drop, direction, 1)[0]:
            self.counts.dropped += 1
            return None
        if payload and self._hits(self.corrupt, direction, 1)[0]:
            arr = bytearray(payload)
            i = int(self.rng.integers(0, len(arr)))
            arr[i] ^= 1 << int(self.rng.integers(0, 8))
            self.counts.corrupted += 1
            return bytes(arr)
        return payload

    def extra_delay_s(self, direction: str, t_s: float) -> float:
        return self.delay.extra_s(direction, t_s) if self.delay is not None else 0.0

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"stalled": self.stalled, "unplugged": self.unplugged,
                               "counts": dict(vars(self.counts))}
        for name in ("drop", "corrupt", "delay"):
            f = getattr(self, name)
            if f is not None:
                out[name] = dict(vars(f))
        if self.drift != Drift():
            out["drift"] = dict(vars(self.drift))
        return out


@dataclass
class FaultCommand:
    """One command for the physics thread (what the control channel and the Python API send)."""

    device: str
    kind: str  # drop corrupt delay stall unstall unplug replug drift clear
    params: dict[str, Any] = field(default_factory=dict)


KINDS = ("drop", "corrupt", "delay", "stall", "unstall", "unplug", "replug", "drift", "clear")
