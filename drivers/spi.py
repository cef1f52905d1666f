"""SPI masters: one interface with batched transfers and chip selects, modelled on the Total Phase Cheetah's batch
mode (``ch_spi_queue_ss`` / ``ch_spi_queue_byte`` / ``ch_spi_queue_delay_ns`` / ``ch_spi_batch_shift``).

A driver builds an :class:`SpiBatch` — chip-select changes, bytes to shift, delays — and hands it to a transport,
which shifts it as one unit and returns the MISO bytes, one for every MOSI byte, in order. Backends, chosen by the
port string (``ports.py``):

=====================================  ======================================================================
``cheetah:N``                          Total Phase Cheetah adapter N (``cheetah_py`` from Total Phase, lazy)
``spidev:B`` / ``spidev:B.D0,D1,..``   Linux spidev bus B; chip-select bit k is device Dk (default D0..D2)
``spi+tcp://host:port``                an emulator's SPI transaction link (``txlink.py``)
=====================================  ======================================================================

Chip-select masks are bit masks as on the Cheetah (SS[2:0]; 0 = none asserted). A Cheetah asserts several lines at
once; spidev asserts one device node per transfer, so a multi-bit select there shifts the same bytes to each selected
device in turn (MISO from the lowest one).
"""

from __future__ import annotations

import abc
import time
from array import array
from collections.abc import Iterator, Sequence
from types import TracebackType
from typing import Any

from .errors import ConfigError, DisconnectedError, MissingDependencyError
from .ports import parse_port
from .spi_codec import BATCH_SELECT, SpiBatch, SpiSegment, decode_batch, encode_batch

__all__ = ["SpiBatch", "SpiSegment", "SpiTransport", "open_spi", "decode_batch", "encode_batch"]


class SpiTransport(abc.ABC):
    """An SPI master (mode 0, MSB first unless the backend says otherwise)."""

    #: number of chip-select lines (bits of a select mask)
    chip_selects: int = 3

    def __init__(self, port: str, bit_rate_hz: int) -> None:
        self.port = port
        self.bit_rate_hz = bit_rate_hz

    @abc.abstractmethod
    def shift(self, batch: SpiBatch) -> bytes:
        """Shift the batch; return one MISO byte per MOSI byte. Raises DisconnectedError when the master is gone."""

    def close(self) -> None:
        """Release the adapter."""

    def __enter__(self) -> SpiTransport:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _segments_in_order(batch: SpiBatch) -> Iterator[tuple[str, int, bytes]]:
    """Ops with consecutive shifts merged (one SPI transfer each), selects and delays kept in order."""
    merged: list[bytes] = []
    for kind, value, data in batch.ops:
        if kind == "shift":
            merged.append(data)
            continue
        if merged:
            yield "shift", 0, b"".join(merged)
            merged = []
        yield kind, value, data
    if merged:
        yield "shift", 0, b"".join(merged)


def _sleep_ns(ns: int) -> None:
    """Delays of tens of µs: sleep would overshoot by a scheduler tick, so spin on the monotonic clock."""
    end = time.perf_counter_ns() + ns
    while time.perf_counter_ns() < end:
        pass


# --- Linux spidev -----------------------------------------------------------------------------------------------

class SpidevTransport(SpiTransport):
    """Linux ``/dev/spidevB.D`` through the ``spidev`` package. Chip-select bit k is the k-th listed device."""

    def __init__(self, port: str, bit_rate_hz: int, *, mode: int = 0) -> None:
        super().__init__(port, bit_rate_hz)
        spec = parse_port(port)
        bus_s, _, devs = spec.target.partition(".")
        try:
            self.bus = int(bus_s)
            self.devices = [int(d) for d in devs.split(",")] if devs else [0, 1, 2]
        except ValueError:
            raise ConfigError("spidev ports are spidev:BUS or spidev:BUS.DEV[,DEV...]", key="port",
                              value=port) from None
        self.chip_selects = len(self.devices)
        try:
            import spidev
        except ImportError as e:
            raise MissingDependencyError("spidev", f"SPI port {port}") from e
        self._spi: dict[int, Any] = {}
        for d in self.devices:
            dev = spidev.SpiDev()
            try:
                dev.open(self.bus, d)
            except OSError as e:
                self.close()
                raise DisconnectedError(f"cannot open /dev/spidev{self.bus}.{d}: {e}. Is the SPI overlay enabled "
                                        "and are you in group spi?") from e
            dev.mode = mode
            dev.max_speed_hz = bit_rate_hz
            dev.bits_per_word = 8
            self._spi[d] = dev

    def shift(self, batch: SpiBatch) -> bytes:
        out = bytearray()
        mask = 0
        for kind, value, data in _segments_in_order(batch):
            if kind == "ss":
                mask = value
            elif kind == "delay":
                _sleep_ns(value)
            elif mask == 0:
                out += b"\xff" * len(data)  # clocked with nothing selected: MISO floats high
            else:
                first: list[int] | None = None
                for bit, d in enumerate(self.devices):
                    if mask & (1 << bit):
                        try:
                            got = self._spi[d].xfer2(list(data), self.bit_rate_hz)
                        except OSError as e:
                            raise DisconnectedError(f"spidev{self.bus}.{d}: transfer failed: {e}") from e
                        first = got if first is None else first
                out += bytes(first) if first is not None else b"\xff" * len(data)
        return bytes(out)

    def close(self) -> None:
        for dev in getattr(self, "_spi", {}).values():
            dev.close()
        self._spi = {}


# --- Total Phase Cheetah ----------------------------------------------------------------------------------------

class CheetahLibraryMissing(MissingDependencyError):
    def __init__(self, port: str) -> None:
        ImportError.__init__(self, f"SPI port {port} needs Total Phase's Cheetah Python API (module 'cheetah_py' "
                                   "and its cheetah.so/.dll). It is not on PyPI: download the Cheetah Software API "
                                   "from Total Phase and put its python/ folder on PYTHONPATH.")
        self.package = "cheetah_py"


class CheetahTransport(SpiTransport):
    """A Total Phase Cheetah USB-SPI adapter; batches map 1:1 onto its queue and ``ch_spi_batch_shift``."""

    def __init__(self, port: str, bit_rate_hz: int, *, mode: int = 0) -> None:
        super().__init__(port, bit_rate_hz)
        try:
            import cheetah_py as ch
        except ImportError as e:
            raise CheetahLibraryMissing(port) from e
        self._ch = ch
        spec = parse_port(port)
        try:
            index = int(spec.target or 0)
        except ValueError:
            raise ConfigError("Cheetah ports are cheetah:N (N = port number)", key="port", value=port) from None
        handle = ch.ch_open(index)
        if handle <= 0:
            raise DisconnectedError(f"cannot open Cheetah {index}: {ch.ch_status_string(handle)}. Is it plugged in "
                                    "and not held by another program?")
        self._h = handle
        ch.ch_spi_configure(handle, mode >> 1, mode & 1, ch.CH_SPI_BITORDER_MSB, 0x0)
        ch.ch_target_power(handle, ch.CH_TARGET_POWER_ON)
        ch.ch_sleep_ms(100)
        self.bit_rate_hz = int(ch.ch_spi_bitrate(handle, bit_rate_hz // 1000)) * 1000
        ch.ch_spi_queue_clear(handle)
        ch.ch_spi_queue_oe(handle, 1)

    def shift(self, batch: SpiBatch) -> bytes:
        ch, h = self._ch, self._h
        ch.ch_spi_queue_clear(h)
        ch.ch_spi_queue_oe(h, 1)
        for kind, value, data in batch.ops:
            if kind == "ss":
                ch.ch_spi_queue_ss(h, value)
            elif kind == "delay":
                ch.ch_spi_queue_delay_ns(h, value)
            else:
                ch.ch_spi_queue_array(h, array("B", data))
        count, data_in = ch.ch_spi_batch_shift(h, len(batch))
        if count < 0:
            raise DisconnectedError(f"Cheetah batch shift failed: {ch.ch_status_string(count)}")
        return bytes(data_in[:count])

    def close(self) -> None:
        h = getattr(self, "_h", 0)
        if h > 0:
            self._ch.ch_spi_queue_oe(h, 0)
            self._ch.ch_close(h)
            self._h = 0


# --- the emulator link ------------------------------------------------------------------------------------------

class LinkTransport(SpiTransport):
    """An emulated rig's SPI transaction link (``spi+tcp://``). Each batch travels as one ``TxLink.spi`` shift to
    :data:`~touchstack.drivers.spi_codec.BATCH_SELECT` (see ``spi_codec``): the emulated adapter runs it on the
    simulation clock with its delays, and the reply comes back when the batch would have finished on a Cheetah.

    A batch that gets no reply (dropped on the link) or an error answer reads as MISO floating high (0xFF): every
    word in it is then missing, and the stream goes on; ``lost_batches`` counts them. Two in a row raise
    DeviceTimeout (link stalled or rig gone). The deadline is generous (a batch is 10 ms of sim time) so a loaded
    machine does not turn a slow reply into a lost frame.
    """

    MAX_PAYLOAD = 0xFFFF

    def __init__(self, port: str, bit_rate_hz: int, *, timeout_s: float = 2.0) -> None:
        super().__init__(port, bit_rate_hz)
        from .txlink import TxLink

        self._link = TxLink(port, timeout_s=timeout_s).open()
        self.lost_batches = 0
        self._lost_in_row = 0
        self._cache: tuple[int, bytes] | None = None

    def shift(self, batch: SpiBatch) -> bytes:
        from .errors import DeviceTimeout, ProtocolError

        if self._cache is not None and self._cache[0] == id(batch) and batch.frozen:
            payload = self._cache[1]
        else:
            try:
                payload = encode_batch(batch, self.bit_rate_hz, max_len=self.MAX_PAYLOAD)
            except ValueError as e:
                raise ConfigError(f"{self.port}: {e}", key="frames_per_batch",
                                  allowed="fewer frames per batch") from None
            self._cache = (id(batch), payload) if batch.frozen else None
        try:
            miso = self._link.spi(payload, BATCH_SELECT)
        except (DeviceTimeout, ProtocolError):
            self.lost_batches += 1
            self._lost_in_row += 1
            if self._lost_in_row >= 2:
                raise
            return b"\xff" * len(batch)
        self._lost_in_row = 0
        return miso[:len(batch)]

    def close(self) -> None:
        self._link.close()


def open_spi(port: str, *, bit_rate_hz: int, mode: int = 0) -> SpiTransport:
    """The SPI master a port string names (see the module doc)."""
    spec = parse_port(port)
    if spec.scheme == "cheetah":
        return CheetahTransport(port, bit_rate_hz, mode=mode)
    if spec.scheme == "spidev":
        return SpidevTransport(port, bit_rate_hz, mode=mode)
    if spec.scheme == "spi+tcp":
        return LinkTransport(port, bit_rate_hz)
    raise ConfigError("not an SPI port", key="port", value=port,
                      allowed="cheetah:N, spidev:BUS[.DEV,...], spi+tcp://host:port")
