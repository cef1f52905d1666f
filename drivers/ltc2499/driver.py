"""``ltc2499-hsc``: Honeywell HSC pressure sensors read through an LTC2499 ADC over I2C (PressureChannels).

Ports: ``i2c:N`` is Linux I2C bus N through smbus2 raw transactions (``i2c_rdwr``; never ``read_i2c_block_data``,
whose command byte the chip would take as a channel select); ``i2c+tcp://HOST:PORT`` is the rig's transaction link.
Both carry the same transactions.

Scanning uses the chip's one-conversion pipeline: each transaction selects the *next* channel and reads the result of
the one selected before, so N channels take N conversions (N × 147 ms at 1x, N × 74 ms at 2x). While the chip
converts it NACKs; the driver sleeps until the earliest the conversion can end, then retries every
``nack_retry_s`` until ``deadline_s``. The chip has no clock of its own: frame and channel times are the host's
monotonic clock at each result (seconds since open), the only time base an I2C ADC has.
"""

from __future__ import annotations

import errno
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..base import DeviceInfo
from ..errors import ConfigError, DeviceTimeout, DisconnectedError, LifecycleError, MissingDependencyError
from ..frames import PressureFrame
from ..interfaces import PressureChannels
from ..ports import parse_port
from ..registry import register_device
from . import codec as c

_NACK_ERRNOS = {errno.EREMOTEIO, errno.ENXIO, errno.EIO, errno.EAGAIN}


class _Nack(Exception):
    pass


class _I2c(Protocol):
    def transfer(self, addr: int, write: bytes, read_len: int) -> bytes: ...
    def close(self) -> None: ...


class _SmbusI2c:
    """Linux I2C through smbus2 (imported only when an ``i2c:N`` port is opened)."""

    def __init__(self, bus: int) -> None:
        try:
            import smbus2
        except ImportError:
            raise MissingDependencyError("smbus2", "reading an LTC2499 on a Linux I2C bus") from None
        self._m = smbus2
        try:
            self._bus = smbus2.SMBus(bus)
        except OSError as e:
            raise DisconnectedError(f"cannot open /dev/i2c-{bus}: {e}. Is the i2c-dev module loaded and do you have "
                                    "permission (group i2c)?") from e

    def transfer(self, addr: int, write: bytes, read_len: int) -> bytes:
        msgs = []
        if write:
            msgs.append(self._m.i2c_msg.write(addr, list(write)))
        rd = self._m.i2c_msg.read(addr, read_len) if read_len else None
        if rd is not None:
            msgs.append(rd)
        try:
            self._bus.i2c_rdwr(*msgs)
        except OSError as e:
            if e.errno in _NACK_ERRNOS:
                raise _Nack() from None
            raise DisconnectedError(f"I2C transfer to 0x{addr:02X} failed: {e}") from e
        return bytes(rd) if rd is not None else b""

    def close(self) -> None:
        self._bus.close()


class _LinkI2c:
    """The rig's I2C transaction link."""

    def __init__(self, port: str, timeout_s: float) -> None:
        from ..txlink import TxLink

        self._link = TxLink(port, timeout_s=timeout_s).open()

    def transfer(self, addr: int, write: bytes, read_len: int) -> bytes:
        from ..txlink import NackError

        try:
            return self._link.i2c(addr, write, read_len)
        except NackError:
            raise _Nack() from None

    def close(self) -> None:
        self._link.close()


@dataclass(frozen=True)
class Ltc2499Options:
    address: int = c.DEFAULT_ADDRESS
    channels: tuple[int, ...] = tuple(range(14))  # single-ended inputs, one sensor each (7 bubbles × 2 fingers)
    speed: int = 1  # 1x or 2x
    rejection: str = "50/60"  # "50/60", "50", "60"
    vref_v: float = 4.096
    divider: float = 0.4  # sensor volts × divider = ADC input volts (see sensors.toml [board])
    sensor: str = "HSCDRRN160MDAA5"
    gain: tuple[float, ...] = ()  # per-channel calibration gain (empty: 1.0)
    offset_pa: tuple[float, ...] = ()  # per-channel zero offset subtracted (tare() sets it)
    nack_retry_s: float = 0.005
    deadline_s: float = 1.0  # per conversion (the slowest takes 164 ms): a chip still NACKing after this is stuck
    link_timeout_s: float = 1.0

    def validate(self) -> None:
        if not self.channels:
            raise ValueError("channels must name at least one input")
        for ch in self.channels:
            if not 0 <= ch <= 15:
                raise ValueError(f"channel {ch} outside 0..15")
        if self.speed not in (1, 2):
            raise ValueError(f"speed must be 1 or 2 (got {self.speed})")
        if self.rejection not in ("50/60", "50", "60"):
            raise ValueError(f"rejection must be '50/60', '50' or '60' (got {self.rejection!r})")
        if self.speed == 2 and self.rejection != "50/60":
            raise ValueError("2x speed needs rejection '50/60'")
        for name in ("gain", "offset_pa"):
            v = getattr(self, name)
            if v and len(v) != len(self.channels):
                raise ValueError(f"{name} has {len(v)} entries for {len(self.channels)} channels")
        if not 0 < self.divider <= 1:
            raise ValueError(f"divider must be in (0, 1] (got {self.divider})")


@register_device
class Ltc2499Hsc(PressureChannels[Ltc2499Options]):
    """LTC2499 24-bit I2C ADC reading Honeywell HSC pressure transducers: volts → Pa per channel."""

    type_name = "ltc2499-hsc"
    Options = Ltc2499Options
    port_help = "i2c:N (Linux I2C bus N, smbus2) or i2c+tcp://HOST:PORT (the rig's transaction link)"

    def __init__(self, port: str, options: Ltc2499Options | None = None, *, name: str = "") -> None:
        super().__init__(port, options, name=name)
        o = self.options
        self.sensor = c.load_sensor(o.sensor)
        self.rejection = c.Rejection(o.rejection)
        self.conversion_s = c.CONVERSION_S[(o.speed, self.rejection)]
        self._cfg = c.config_byte(o.speed, self.rejection)
        n = len(o.channels)
        self.gain = np.array(o.gain or [1.0] * n, dtype=np.float64)
        self.offset_pa = np.array(o.offset_pa or [0.0] * n, dtype=np.float64)
        self._i2c: _I2c | None = None
        self._t0 = 0.0
        self._last_tx = 0.0
        self._seq = 0
        self.nacks = 0  # NACKs while converting (expected: one or two per conversion)

    @property
    def channel_count(self) -> int:
        return len(self.options.channels)

    # -- lifecycle -------------------------------------------------------------------------------------------
    def _do_open(self) -> None:
        spec = parse_port(self.port)
        if spec.scheme == "i2c":
            try:
                bus = int(spec.target)
            except ValueError:
                raise ConfigError("I2C bus must be a number", key="port", value=self.port, allowed="i2c:1") from None
            self._i2c = _SmbusI2c(bus)
        elif spec.scheme == "i2c+tcp":
            self._i2c = _LinkI2c(self.port, self.options.link_timeout_s)
        else:
            raise ConfigError("not an I2C port", key="port", value=self.port, allowed=self.port_help)
        self._t0 = time.monotonic()

    def _do_configure(self) -> None:
        # select the first channel: its conversion starts after this STOP; also proves the chip is there
        self._select(self.options.channels[0])

    def _do_close(self) -> None:
        if self._i2c is not None:
            try:
                self._i2c.close()
            finally:
                self._i2c = None

    def info(self) -> DeviceInfo:
        return DeviceInfo(type=self.type_name, port=self.port, model=f"LTC2499 + {self.sensor.part}",
                          extra={"address": self.options.address, "channels": list(self.options.channels),
                                 "conversion_s": self.conversion_s[1], "speed": self.options.speed})

    # -- transactions ------------------------------------------------------------------------------------------
    def _transfer(self, write: bytes, read_len: int) -> bytes:
        """One transaction, retried on NACK (still converting) until the deadline."""
        if self._i2c is None:
            raise LifecycleError(f"{self.name}: port not open")
        earliest = self._last_tx + self.conversion_s[0]
        now = time.monotonic()
        if now < earliest:
            time.sleep(earliest - now)  # the conversion cannot be done before its minimum time
        deadline = time.monotonic() + self.options.deadline_s
        while True:
            try:
                data = self._i2c.transfer(self.options.address, write, read_len)
                self._last_tx = time.monotonic()
                return data
            except _Nack:
                self.nacks += 1
                if time.monotonic() >= deadline:
                    self.health.count("timeouts")
                    raise DeviceTimeout(f"{self.name}: LTC2499 at 0x{self.options.address:02X} on {self.port} "
                                        f"still NACKs after {self.options.deadline_s:.2f} s (absent, wrong address "
                                        "or stuck converting)") from None
                time.sleep(self.options.nack_retry_s)

    def _select(self, channel: int) -> None:
        self._transfer(bytes((c.select_single(channel), self._cfg)), 0)

    def read_raw(self, next_channel: int) -> bytes:
        """Select ``next_channel`` and read the result of the conversion in progress (the previous selection)."""
        return self._transfer(bytes((c.select_single(next_channel), self._cfg)), 4)

    # -- frames ----------------------------------------------------------------------------------------------
    def scan(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
        """One pass over the channels: (ADC volts, codes, times, range flags), pipeline kept full for the next."""
        chans = self.options.channels
        n = len(chans)
        volts = np.empty(n)
        codes = np.empty(n, dtype=np.int64)
        times = np.empty(n)
        flags: list[str] = []
        for i in range(n):
            raw = self.read_raw(chans[(i + 1) % n])
            v, code, flag = c.decode_word(raw, self.options.vref_v)
            volts[i], codes[i], times[i] = v, code, self._last_tx - self._t0
            flags.append(flag)
        return volts, codes, times, flags

    def read_frame(self, timeout_s: float = 1.0) -> PressureFrame:
        self.require_running("read_frame")
        adc_v, codes, times, flags = self.scan()
        sensor_v = adc_v / self.options.divider
        p = np.array([self.sensor.pressure_pa(v) for v in sensor_v])
        p = self.gain * p - self.offset_pa
        for i, f in enumerate(flags):
            if f:  # outside the ADC's range: the value is not a measurement
                p[i] = np.nan
                self.health.count("device_errors")
        self._seq += 1
        self.health.count("frames")
        return PressureFrame(device_time_s=float(times[-1]), seq=self._seq, pressure_pa=p, volts=sensor_v,
                             raw=codes, channel_time_s=times)

    def tare(self, frames: int = 1) -> None:
        """Take the mean of the next ``frames`` scans as each channel's zero (in calibrated Pa)."""
        acc = []
        for _ in range(max(1, frames)):
            f = self.read_frame()
            acc.append(f.pressure_pa + self.offset_pa)
        self.offset_pa = np.nanmean(np.array(acc), axis=0)

    def calibrate(self, gain: Sequence[float]) -> None:
        if len(gain) != self.channel_count:
            raise ConfigError(f"{self.name}: calibration needs {self.channel_count} gains, got {len(gain)}")
        self.gain = np.array(gain, dtype=np.float64)

    def read_temperature_k(self) -> float:
        """The chip's internal temperature sensor (one conversion), then back to scanning."""
        cfg_t = c.config_byte(self.options.speed if self.options.speed == 1 else 1, c.Rejection.HZ_50_60, True)
        first = self.options.channels[0]
        self._transfer(bytes((c.select_single(first), cfg_t)), 4)  # result of the pending channel: dropped
        raw = self._transfer(bytes((c.select_single(first), self._cfg)), 4)
        _, code, _ = c.decode_word(raw, self.options.vref_v)
        return c.temperature_k(code, self.options.vref_v)

