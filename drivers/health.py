"""Health counters every driver keeps, so gaps are counted and never hidden."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, fields


@dataclass
class HealthCounters:
    """Counts since the driver was opened.

    ``drops`` are frames the device sent that the host never delivered (sequence gaps, overwritten newest-wins slots,
    corrupted frames that were skipped); ``protocol_errors`` counts every rejected message, whatever its cause.
    """

    frames: int = 0
    drops: int = 0
    protocol_errors: int = 0
    timeouts: int = 0
    retries: int = 0
    reconnects: int = 0
    device_errors: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def count(self, name: str, n: int = 1) -> None:
        with self._lock:
            setattr(self, name, getattr(self, name) + n)

    def snapshot(self) -> dict[str, int]:
        with self._lock:
            return {f.name: getattr(self, f.name) for f in fields(self) if not f.name.startswith("_")}
