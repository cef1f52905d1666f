"""The ``biotac`` device: up to three SynTouch BioTacs on one SPI adapter (Cheetah, spidev, or an emulator's link).

configure() reads each chip select's properties (firmware, flex version, serial number, CPU speed, as SynTouch's
library does); a chip select whose serial does not start "BT" has no sensor. Frames are then sampled with a sampling
sequence (``biotac.toml``; the default is 44 slots at 4400 slots/s = 100 frames/s): per slot, one sample command
broadcast to every sensor, ≥ 50 µs with chip select released, then each sensor read in turn. One SPI batch holds
``frames_per_batch`` frames, so a Cheetah shifts it with hardware timing.

Device time is the adapter's sampling schedule: slot n of the stream is sampled at ``n / slot_rate_hz`` s after
start(); every sample carries its own time. Bad words — a parity error, an error word (named), a silent sensor — are
counted and marked missing (raw -1, NaN); the stream goes on. A sensor that stops answering is reported once.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..base import DeviceInfo
from ..errors import ConfigError, DisconnectedError
from ..frames import FingertipFrame, FloatArray, IntArray
from ..interfaces import MultimodalFingertip
from ..registry import register_device
from ..spi import SpiBatch, SpiTransport, open_spi
from . import codec as bt

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BioTacOptions:
    #: sampling sequence name from biotac.toml: default (44 slots, 100 frames/s), sp_default, pressure
    sequence: str = bt.DEFAULT_SEQUENCE
    bit_rate_hz: int = bt.BIT_RATE_HZ
    #: frames per SPI batch (the ROS node uses 1 = 10 ms, SynTouch's example 5)
    frames_per_batch: int = 1
    #: fail configure() unless at least this many sensors answer (0: any number from 1)
    expect_sensors: int = 0


@dataclass(frozen=True)
class SensorInfo:
    index: int  # chip select bit (0 → 0x01)
    serial: str
    firmware: str
    flex_version: str
    cpu_speed_khz: int


@dataclass
class BioTacStats:
    """What went wrong, by kind; ``error_words`` by name."""

    words: int = 0
    parity_errors: int = 0
    silent_words: int = 0
    missing_samples: int = 0
    error_words: dict[str, int] | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"words": self.words, "parity_errors": self.parity_errors, "silent_words": self.silent_words,
                "missing_samples": self.missing_samples, "error_words": dict(self.error_words or {})}


class _Layout:
    """Where each channel sits in a frame of the sequence (slot indices), and the sample time offsets."""

    def __init__(self, seq: bt.SamplingSequence) -> None:
        self.seq = seq
        self.slots = len(seq.channels)
        sp = any((bt.electrode_index(c) or 0) >= bt.ELECTRODES_BIOTAC for c in seq.channels)
        self.n_electrodes = bt.ELECTRODES_SP if sp else bt.ELECTRODES_BIOTAC
        self.pac = np.array(seq.slots(bt.Channel.PAC), dtype=np.int64)
        self.scalar = {name: self._one(seq, ch) for name, ch in
                       (("pdc", bt.Channel.PDC), ("tdc", bt.Channel.TDC), ("tac", bt.Channel.TAC))}
        self.electrodes = np.array([self._one(seq, bt.electrode_channel(i)) for i in range(self.n_electrodes)],
                                   dtype=np.int64)
        self.slot_s = seq.slot_times_s()

    @staticmethod
    def _one(seq: bt.SamplingSequence, channel: int) -> int:
        """The slot of a once-per-frame channel (-1 when the sequence does not sample it; last one if repeated)."""
        s = seq.slots(channel)
        return s[-1] if s else -1


@register_device
class BioTac(MultimodalFingertip[BioTacOptions]):
    """SynTouch BioTac fingertips (up to three) on one SPI adapter: Total Phase Cheetah, Linux spidev, or a rig."""

    type_name: ClassVar[str] = "biotac"
    Options: ClassVar[type[Any]] = BioTacOptions
    port_help: ClassVar[str] = "cheetah:N, spidev:BUS[.DEV,...], or spi+tcp://HOST:PORT (emulated rig)"

    def __init__(self, port: str, options: BioTacOptions | None = None, *, name: str = "") -> None:
        super().__init__(port, options, name=name)
        self._spi: SpiTransport | None = None
        self._sensors: list[SensorInfo] = []
        self._absent: dict[int, str] = {}
        self._layout = _Layout(bt.sequence(self.options.sequence))
        self._queue: deque[FingertipFrame] = deque()
        self._frames: deque[tuple[FingertipFrame, ...]] = deque()
        self._frame_index = 0
        self._batch: SpiBatch | None = None
        self._batch_frames = 0
        self._silent: set[int] = set()
        self.stats = BioTacStats(error_words={})

    # -- lifecycle -----------------------------------------------------------------------------------------------
    def _do_open(self) -> None:
        if self.options.frames_per_batch < 1:
            raise ConfigError("frames_per_batch must be ≥ 1", key=f"devices.{self.name}.frames_per_batch",
                              value=self.options.frames_per_batch)
        self._spi = open_spi(self.port, bit_rate_hz=self.options.bit_rate_hz)

    def _do_configure(self) -> None:
        self._sensors = []
        self._absent = {}
        for k in range(min(bt.MAX_SENSORS, self._transport.chip_selects)):
            info = self.read_properties(k)
            if bt.serial_present(info.serial):
                self._sensors.append(info)
                log.info("%s: BioTac %d on CS 0x%02X: serial %s, firmware %s, flex %s, CPU %.1f MIPS", self.name,
                         k, bt.chip_select(k), info.serial, bt.format_firmware(info.firmware),
                         bt.format_flex(info.flex_version), info.cpu_speed_khz / 1000)
            else:
                self._absent[k] = info.serial
                log.info("%s: no BioTac on CS 0x%02X (serial reads %r)", self.name, bt.chip_select(k), info.serial)
        if not self._sensors:
            raise DisconnectedError(f"{self.name}: no BioTac answered on {self.port}: the serial numbers read "
                                    f"{[s for s in self._absent.values()]!r} (a sensor's starts 'BT'). Check the "
                                    "cable, the adapter's target power, and the chip selects.")
        if len(self._sensors) < self.options.expect_sensors:
            raise DisconnectedError(f"{self.name}: {len(self._sensors)} BioTac(s) answered on {self.port}, "
                                    f"{self.options.expect_sensors} expected; absent chip selects: "
                                    f"{sorted(bt.chip_select(k) for k in self._absent)}")
        self._batch, self._batch_frames = self._build_batch(self.options.frames_per_batch), \
            self.options.frames_per_batch

    def _do_start(self) -> None:
        self._queue.clear()
        self._frames.clear()
        self._frame_index = 0
        self._silent.clear()

    def _do_stop(self) -> None:
        self._queue.clear()
        self._frames.clear()

    def _do_close(self) -> None:
        if self._spi is not None:
            self._spi.close()
            self._spi = None

    @property
    def _transport(self) -> SpiTransport:
        if self._spi is None:
            raise DisconnectedError(f"{self.name}: SPI port {self.port} is not open")
        return self._spi

    # -- identity ------------------------------------------------------------------------------------------------
    @property
    def sensors(self) -> tuple[int, ...]:
        return tuple(s.index for s in self._sensors)

    @property
    def sensor_info(self) -> tuple[SensorInfo, ...]:
        return tuple(self._sensors)

    @property
    def sequence(self) -> bt.SamplingSequence:
        return self._layout.seq

    @property
    def frame_rate_hz(self) -> float:
        return self._layout.seq.frame_rate_hz

    def info(self) -> DeviceInfo:
        first = self._sensors[0] if self._sensors else None
        return DeviceInfo(type=self.type_name, port=self.port, model="SynTouch BioTac",
                          serial=",".join(s.serial for s in self._sensors),
                          firmware=bt.format_firmware(first.firmware) if first else "",
                          extra={"sensors": [vars(s) for s in self._sensors], "sequence": self._layout.seq.name,
                                 "frame_rate_hz": self.frame_rate_hz, "stats": self.stats.as_dict()})

    def read_properties(self, sensor: int) -> SensorInfo:
        """Read one chip select's properties (works on absent sensors too: their serial reads empty)."""
        text = {p: self._read_text(sensor, p) for p in
                (bt.Property.FIRMWARE_VERSION, bt.Property.FLEX_VERSION, bt.Property.SERIAL_NUMBER)}
        cpu = bt.decode_property_u16(self._read_property(sensor, bt.Property.CPU_SPEED, 2))
        return SensorInfo(sensor, text[bt.Property.SERIAL_NUMBER], text[bt.Property.FIRMWARE_VERSION],
                          text[bt.Property.FLEX_VERSION], cpu)

    def _read_property(self, sensor: int, prop: int, n: int) -> bytes:
        cs = bt.chip_select(sensor)
        b = SpiBatch()
        b.select(cs)
        b.shift(bt.property_command(prop))
        b.select(bt.CS_NONE)
        b.delay_ns(int(bt.AFTER_SAMPLE_DELAY_S * 1e9))
        b.select(cs)
        answer = b.shift(bytes(n))
        b.select(bt.CS_NONE)
        return self._transport.shift(b)[answer]

    def _read_text(self, sensor: int, prop: int) -> str:
        # serial numbers are 16 characters plus '\0'; read that much at once, more only if no terminator came
        data = self._read_property(sensor, prop, 24)
        if 0x00 not in data and 0xFF not in data:
            cs = bt.chip_select(sensor)
            b = SpiBatch()
            b.select(cs)
            more = b.shift(bytes(bt.PROPERTY_MAX_BYTES - len(data)))
            b.select(bt.CS_NONE)
            data += self._transport.shift(b)[more]
        return bt.decode_property_text(data)

    # -- streaming -----------------------------------------------------------------------------------------------
    def _slot(self, b: SpiBatch, command: int, mask: int) -> None:
        """One slot as SynTouch's library queues it: broadcast the command, release CS for the sampling delay, then
        clock a word out of each sensor in turn."""
        b.select(mask)
        b.shift(bytes((command, 0x00)))
        b.select(bt.CS_NONE)
        b.delay_ns(int(round(bt.AFTER_SAMPLE_DELAY_S * 1e9)))
        for s in self._sensors:
            b.select(bt.chip_select(s.index))
            b.shift(b"\x00\x00")
        b.select(bt.CS_NONE)

    def _build_batch(self, frames: int) -> SpiBatch:
        """One batch of ``frames`` frames; each slot padded so slots start every 1/slot_rate s."""
        seq = self._layout.seq
        mask = 0
        for s in self._sensors:
            mask |= bt.chip_select(s.index)
        probe = SpiBatch()
        self._slot(probe, seq.commands[0], mask)
        busy_ns = probe.duration_s(self.options.bit_rate_hz) * 1e9
        slot_ns = 1e9 / seq.slot_rate_hz
        gap_ns = bt.INTERWORD_DELAY_S * 1e9
        if busy_ns + gap_ns > slot_ns:
            raise ConfigError(f"{len(self._sensors)} sensors at {self.options.bit_rate_hz} Hz need "
                              f"{busy_ns + gap_ns:.0f} ns per slot, more than the {slot_ns:.0f} ns of "
                              f"{seq.slot_rate_hz:g} slots/s", key=f"devices.{self.name}.bit_rate_hz",
                              value=self.options.bit_rate_hz)
        b = SpiBatch()
        elapsed_ns = 0.0
        for n in range(frames * len(seq.channels)):
            self._slot(b, seq.commands[n % len(seq.channels)], mask)
            elapsed_ns += busy_ns
            pad = max(int(round((n + 1) * slot_ns - elapsed_ns)), int(gap_ns))  # rounded per slot: no drift
            b.delay_ns(pad)
            elapsed_ns += pad
        return b.freeze()

    def read_frame(self, timeout_s: float = 1.0) -> FingertipFrame:
        """The next frame of one sensor (frames come sensor by sensor, oldest first; ``seq`` is the frame index,
        the same for every sensor of one frame). Reading is synchronous: a frame is sampled when asked for, so the
        SPI master's own deadline applies (the rig link's 2 s), not ``timeout_s``."""
        self.require_running("read frames")
        if not self._queue:
            self._queue.extend(self.read_frames())
        return self._queue.popleft()

    def read_frames(self) -> tuple[FingertipFrame, ...]:
        """The next sample frame of every present sensor."""
        self.require_running("read frames")
        if not self._frames:
            self._frames.extend(self.read_frames_batch())
        return self._frames.popleft()

    def read_frames_batch(self) -> list[tuple[FingertipFrame, ...]]:
        """Shift one batch; its frames, each a tuple over the present sensors."""
        assert self._batch is not None
        miso = self._transport.shift(self._batch)
        return self._decode_batch(miso, self._batch_frames)

    def _decode_batch(self, miso: bytes, frames: int) -> list[tuple[FingertipFrame, ...]]:
        lay = self._layout
        n_s = len(self._sensors)
        per_slot = 2 + 2 * n_s
        raw = np.frombuffer(miso, dtype=np.uint8)
        if raw.size != frames * lay.slots * per_slot:
            raise DisconnectedError(f"{self.name}: SPI batch returned {raw.size} bytes, expected "
                                    f"{frames * lay.slots * per_slot}")
        raw = raw.reshape(frames * lay.slots, per_slot)
        slot_rate = lay.seq.slot_rate_hz
        per_sensor = []
        for j, s in enumerate(self._sensors):
            d = bt.decode_words(raw[:, 2 + 2 * j: 4 + 2 * j].ravel())
            self._count(s, d, frames * lay.slots)
            per_sensor.append((s, d.values.reshape(frames, lay.slots), d.status.reshape(frames, lay.slots)))
        out: list[tuple[FingertipFrame, ...]] = []
        for f in range(frames):
            index = self._frame_index
            self._frame_index += 1
            t0 = index * lay.slots / slot_rate
            times = t0 + lay.slot_s
            frame = []
            for s, values, status in per_sensor:
                frame.append(self._frame(s.index, index, t0, times, values[f], status[f]))
            out.append(tuple(frame))
            self.health.count("frames", len(frame))
        return out

    def _count(self, s: SensorInfo, d: bt.DecodedWords, n: int) -> None:
        st = self.stats
        st.words += n
        bad = d.status != bt.WordStatus.OK
        if not bad.any():
            if s.index in self._silent:
                self._silent.discard(s.index)
                log.warning("%s: BioTac %d (serial %s) answers again", self.name, s.index, s.serial)
            return
        parity = int(np.count_nonzero(d.status == bt.WordStatus.PARITY))
        silent = int(np.count_nonzero(d.status == bt.WordStatus.SILENT))
        st.parity_errors += parity
        st.silent_words += silent
        st.missing_samples += int(np.count_nonzero(bad))
        if parity:
            self.health.count("protocol_errors", parity)
        err = d.status == bt.WordStatus.ERROR_WORD
        if err.any():
            assert st.error_words is not None
            for w in d.words[err]:
                name = bt.error_word_name(int(w))
                st.error_words[name] = st.error_words.get(name, 0) + 1
            self.health.count("device_errors", int(np.count_nonzero(err)))
        if silent:
            self.health.count("timeouts", silent)
            if silent == n and s.index not in self._silent:
                self._silent.add(s.index)
                log.warning("%s: BioTac %d (serial %s) stopped answering at device time %.3f s; its samples are "
                            "marked missing until it answers again. Check its cable.", self.name, s.index, s.serial,
                            self._frame_index * self._layout.slots / self._layout.seq.slot_rate_hz)

    def _frame(self, sensor: int, index: int, t0: float, times: FloatArray, values: IntArray,
               status: Any) -> FingertipFrame:
        lay = self._layout

        def pick(slot: int) -> int:
            return int(values[slot]) if slot >= 0 else -1

        def tpick(slot: int) -> float:
            return float(times[slot]) if slot >= 0 else float("nan")

        pac = values[lay.pac] if lay.pac.size else np.zeros(0, dtype=np.int64)
        el = np.where(lay.electrodes >= 0, values[np.maximum(lay.electrodes, 0)], -1).astype(np.int64)
        el_t = np.where(lay.electrodes >= 0, times[np.maximum(lay.electrodes, 0)], np.nan)
        raw_pdc, raw_tdc, raw_tac = (pick(lay.scalar[k]) for k in ("pdc", "tdc", "tac"))
        return FingertipFrame(
            device_time_s=float(t0), seq=index, sensor=sensor,
            pdc_pa=float(bt.pdc_pa(raw_pdc)), pac_pa=bt.pac_pa(pac), pac_time_s=times[lay.pac].copy(),
            tdc_c=float(bt.tdc_c(raw_tdc)), tac_c_s=float(bt.tac_c_s(raw_tac)),
            electrodes_ohm=bt.electrode_ohm(el),
            raw_pdc=raw_pdc, raw_pac=pac.astype(np.int64), raw_tdc=raw_tdc, raw_tac=raw_tac, raw_electrodes=el,
            missing=int(np.count_nonzero(status != bt.WordStatus.OK)),
            channel_time_s={"pdc": np.array([tpick(lay.scalar["pdc"])]), "tdc": np.array([tpick(lay.scalar["tdc"])]),
                            "tac": np.array([tpick(lay.scalar["tac"])]), "electrodes": el_t})
