"""SPI batches (the Total Phase Cheetah's queue model) and their wire form on an emulator's SPI link. Pure.

A batch is a queue of chip-select changes, bytes to shift and delays. On hardware the Cheetah executes it with its own
timing; on an emulated rig's ``spi+tcp://`` link the whole batch travels as *one* ``txlink`` SPI shift, addressed to
chip-select value :data:`BATCH_SELECT`, so the emulated adapter executes it on the simulation clock as a Cheetah
would (delays included) — one round trip per batch instead of one per chip-select segment. Payload::

    'C' 'B'                         magic
    items:  0x01 mask               chip select (0 = release all)
            0x02 n:u16 data[n]      shift n bytes
            0x03 ns:u32             delay
            0x00                    end; zero padding follows

The payload is padded with zeros to the batch's duration at the link's bit rate, so the link's wire model (which
answers a shift after its bit time) returns the reply when the real batch would have finished. The reply's first
``len(batch)`` bytes are the MISO bytes, one per shifted byte, in order.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

BATCH_SELECT = 0x8000
_MAGIC = b"CB"
_SS, _SHIFT, _DELAY, _END = 1, 2, 3, 0


@dataclass(frozen=True)
class SpiSegment:
    """Bytes shifted while one chip-select mask is asserted. ``offset`` is where its MISO bytes start in the batch
    result; ``start_s`` when its first clock edge happens, relative to the batch start, at the transport's bit rate
    (the Cheetah executes queued delays in hardware, so this is the timeline the device sees)."""

    select: int
    mosi: bytes
    offset: int
    start_s: float


class SpiBatch:
    """A queue of chip selects, shifts and delays, shifted as one unit."""

    def __init__(self) -> None:
        self._ops: list[tuple[str, int, bytes]] = []
        self._length = 0
        self._walked: tuple[float, list[SpiSegment], float] | None = None
        self.frozen = False

    def freeze(self) -> SpiBatch:
        """Mark the batch complete, so transports may cache its encoding (a driver reuses one batch per frame)."""
        self.frozen = True
        return self

    def _mutate(self) -> None:
        if self.frozen:
            raise ValueError("this SpiBatch is frozen; build a new one")
        self._walked = None

    def select(self, mask: int) -> None:
        """Assert the chip selects in ``mask`` (0 deasserts all)."""
        if not 0 <= mask < 256:
            raise ValueError(f"chip-select mask must be 0..255, got {mask}")
        self._mutate()
        self._ops.append(("ss", mask, b""))

    def shift(self, data: bytes | Sequence[int]) -> slice:
        """Queue bytes to shift out; returns where their MISO bytes sit in the batch result."""
        b = bytes(data)
        self._mutate()
        start = self._length
        self._ops.append(("shift", 0, b))
        self._length += len(b)
        return slice(start, self._length)

    def shift_byte(self, value: int, count: int = 1) -> slice:
        return self.shift(bytes([value & 0xFF]) * count)

    def delay_ns(self, ns: int) -> None:
        if ns < 0:
            raise ValueError(f"delay must be ≥ 0 ns, got {ns}")
        if ns:
            self._mutate()
            self._ops.append(("delay", int(ns), b""))

    def __len__(self) -> int:
        """Bytes shifted (= MISO bytes returned)."""
        return self._length

    @property
    def ops(self) -> tuple[tuple[str, int, bytes], ...]:
        return tuple(self._ops)

    def duration_s(self, bit_rate_hz: float) -> float:
        return self._walk(bit_rate_hz)[1]

    def segments(self, bit_rate_hz: float) -> list[SpiSegment]:
        return self._walk(bit_rate_hz)[0]

    def _walk(self, bit_rate_hz: float) -> tuple[list[SpiSegment], float]:
        if self._walked is not None and self._walked[0] == bit_rate_hz:
            return self._walked[1], self._walked[2]
        segs, dur = self._walk_uncached(bit_rate_hz)
        self._walked = (bit_rate_hz, segs, dur)
        return segs, dur

    def _walk_uncached(self, bit_rate_hz: float) -> tuple[list[SpiSegment], float]:
        byte_s = 8.0 / bit_rate_hz
        t = 0.0
        mask = 0
        offset = 0
        out: list[SpiSegment] = []
        pending: list[bytes] = []
        start = 0.0
        seg_offset = 0

        def flush() -> None:
            if pending:
                out.append(SpiSegment(mask, b"".join(pending), seg_offset, start))
                pending.clear()

        for kind, value, data in self._ops:
            if kind == "ss":
                if value != mask:
                    flush()
                    mask = value
                    t += byte_s  # a chip-select change costs about one byte time on the Cheetah
            elif kind == "delay":
                t += value * 1e-9
            else:
                if not data:
                    continue
                if not pending:
                    start, seg_offset = t, offset
                pending.append(data)
                t += len(data) * byte_s
                offset += len(data)
        flush()
        return out, t




def encode_batch(batch: SpiBatch, bit_rate_hz: float, max_len: int = 0xFFFF) -> bytes:
    """The link payload of a batch, padded to the batch's duration at ``bit_rate_hz`` (at most ``max_len``)."""
    out = bytearray(_MAGIC)
    for kind, value, data in batch.ops:
        if kind == "ss":
            out += bytes((_SS, value))
        elif kind == "delay":
            out += struct.pack(">BI", _DELAY, min(value, 0xFFFFFFFF))
        else:
            for i in range(0, len(data), 0xFFFF):
                chunk = data[i:i + 0xFFFF]
                out += struct.pack(">BH", _SHIFT, len(chunk)) + chunk
    out.append(_END)
    need = max(len(out), len(batch))
    if need > max_len:
        raise ValueError(f"SPI batch needs {need} bytes on the link, more than one transaction carries ({max_len})")
    wire = math.ceil(batch.duration_s(bit_rate_hz) * bit_rate_hz / 8)
    return bytes(out.ljust(min(max(wire, need), max_len), b"\x00"))


def decode_batch(payload: bytes | Sequence[int]) -> SpiBatch:
    """Inverse of :func:`encode_batch` (the padding is ignored). Raises ValueError on a malformed payload."""
    b = bytes(payload)
    if b[:2] != _MAGIC:
        raise ValueError("not an SPI batch payload (magic 'CB' missing)")
    batch = SpiBatch()
    i = 2
    while i < len(b):
        kind = b[i]
        if kind == _END:
            return batch
        if kind == _SS and i + 1 < len(b):
            batch.select(b[i + 1])
            i += 2
        elif kind == _SHIFT and i + 3 <= len(b):
            (n,) = struct.unpack_from(">H", b, i + 1)
            if i + 3 + n > len(b):
                raise ValueError(f"SPI batch: shift of {n} bytes runs past the payload")
            batch.shift(b[i + 3:i + 3 + n])
            i += 3 + n
        elif kind == _DELAY and i + 5 <= len(b):
            (ns,) = struct.unpack_from(">I", b, i + 1)
            batch.delay_ns(ns)
            i += 5
        else:
            raise ValueError(f"SPI batch: bad item 0x{kind:02X} at offset {i}")
    raise ValueError("SPI batch: no end marker")
