"""Wire timing in simulation time: when a byte (or CAN frame) that one side sends reaches the other.

A byte stream at ``baud`` with ``bits_per_byte`` (10 for 8N1) takes ``bits_per_byte / baud`` s per byte; bytes queue
behind each other on a busy line. Half-duplex links (Dynamixel TTL/RS485) share one line: a side can only start once
the other has finished, the device after a ``turnaround_s`` (the bus driver switching direction). A USB adapter adds
``usb_latency_s`` to what it delivers to the host (the FTDI latency timer, a CDC poll interval); the host → device
path is taken as the serial line only. Nothing here reads the wall clock.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from .device import CanChannel, StreamChannel

_EPS_S = 1e-12


@dataclass
class _Burst:
    start_s: float  # when the first bit of the first byte goes on the line (plus latency for host-bound bursts)
    data: bytes
    sent: int = 0  # bytes of this burst already delivered


class StreamWire:
    def __init__(self, ch: StreamChannel) -> None:
        if ch.baud <= 0 or ch.bits_per_byte <= 0:
            raise ValueError(f"baud and bits_per_byte must be positive (got {ch.baud}, {ch.bits_per_byte})")
        self.ch = ch
        self.byte_s = ch.bits_per_byte / ch.baud
        self.turnaround_s = float(getattr(ch, "turnaround_s", 0.0))
        self._to_device: deque[_Burst] = deque()
        self._to_host: deque[_Burst] = deque()
        self._dev_line_free_s = 0.0  # host → device line busy until
        self._host_line_free_s = 0.0  # device → host line busy until

    def reset(self) -> None:
        self._to_device.clear()
        self._to_host.clear()
        self._dev_line_free_s = self._host_line_free_s = 0.0

    def host_sent(self, data: bytes, t_s: float, extra_delay_s: float = 0.0) -> None:
        """The host wrote ``data``; the rig picked it up at ``t_s``."""
        if not data:
            return
        start = max(t_s + extra_delay_s, self._dev_line_free_s)
        if self.ch.half_duplex:
            start = max(start, self._host_line_free_s)
        self._dev_line_free_s = start + len(data) * self.byte_s
        self._to_device.append(_Burst(start, data))

    def device_sent(self, data: bytes, t_s: float, extra_delay_s: float = 0.0) -> None:
        """The emulator wrote ``data`` at ``t_s``."""
        if not data:
            return
        start = max(t_s, self._host_line_free_s)
        if self.ch.half_duplex:
            start = max(start, self._dev_line_free_s + self.turnaround_s)
        self._host_line_free_s = start + len(data) * self.byte_s
        self._to_host.append(_Burst(start + self.ch.usb_latency_s + extra_delay_s, data))

    def _due(self, q: deque[_Burst], now_s: float) -> tuple[bytes, float]:
        """Bytes fully arrived by ``now_s`` and the arrival time of the last of them."""
        out = bytearray()
        last_s = now_s
        while q:
            b = q[0]
            n = math.floor((now_s - b.start_s) / self.byte_s + _EPS_S) if now_s >= b.start_s else 0
            n = min(n, len(b.data))
            if n > b.sent:
                out += b.data[b.sent:n]
                b.sent = n
                last_s = b.start_s + n * self.byte_s
            if b.sent < len(b.data):
                break
            q.popleft()
        return bytes(out), min(last_s, now_s)

    def due_to_device(self, now_s: float) -> bytes:
        """Bytes whose last bit has reached the device by ``now_s``."""
        return self._due(self._to_device, now_s)[0] if self._to_device else b""

    def due_to_device_at(self, now_s: float) -> tuple[bytes, float]:
        """As :meth:`due_to_device`, with the time the last of them arrived (≤ ``now_s``)."""
        return self._due(self._to_device, now_s) if self._to_device else (b"", now_s)

    def due_to_host(self, now_s: float) -> bytes:
        """Bytes whose last bit (plus USB latency) has reached the host by ``now_s``."""
        return self._due(self._to_host, now_s)[0] if self._to_host else b""

    @property
    def idle(self) -> bool:
        return not self._to_device and not self._to_host


def can_frame_bits(dlc: int, extended: bool) -> int:
    """Bits of a classic CAN data frame before stuffing (SOF … EOF + 3-bit interframe space)."""
    return (67 if extended else 47) + 8 * dlc


class CanWire:
    """Frames on a CAN bus serialise at ``bitrate``; stuffing is taken at its typical 10 % overhead."""

    def __init__(self, ch: CanChannel) -> None:
        if ch.bitrate <= 0:
            raise ValueError(f"CAN bitrate must be positive, got {ch.bitrate}")
        self.bit_s = 1.0 / ch.bitrate
        self._line_free_s = 0.0
        self._to_host: deque[tuple[float, int, bytes, bool]] = deque()

    def reset(self) -> None:
        self._to_host.clear()
        self._line_free_s = 0.0

    def device_sent(self, arbitration_id: int, data: bytes, extended: bool, t_s: float,
                    extra_delay_s: float = 0.0) -> None:
        dur = can_frame_bits(len(data), extended) * 1.1 * self.bit_s
        start = max(t_s, self._line_free_s)
        self._line_free_s = start + dur
        self._to_host.append((start + dur + extra_delay_s, arbitration_id, data, extended))

    def host_sent_at(self, t_s: float, dlc: int, extended: bool) -> float:
        """A host frame picked up at ``t_s`` occupies the bus; returns when it has fully arrived."""
        dur = can_frame_bits(dlc, extended) * 1.1 * self.bit_s
        start = max(t_s, self._line_free_s)
        self._line_free_s = start + dur
        return start + dur

    def due_to_host(self, now_s: float) -> list[tuple[int, bytes, bool]]:
        out = []
        while self._to_host and self._to_host[0][0] <= now_s + _EPS_S:
            _, aid, data, ext = self._to_host.popleft()
            out.append((aid, data, ext))
        return out
