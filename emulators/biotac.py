"""Emulated SynTouch BioTacs on one SPI adapter: the SPI slave of each sensor (parity, error words, the 50 µs sampling
delay, property answers) and two signal sources.

* ``source = "physics"`` (default): :class:`~touchstack.emulators.biotac_physics.PhysicsSource` turns the contacts on
  each BioTac's pad in the rig's scene into fluid pressure, vibration, electrode impedances and core temperature.
* ``source = "replay:<npz file>:<trial>"``: :class:`ReplaySource` plays a ``biotac_penn`` recording. The sensor's
  sample clock is its count of sampling commands (slots, 4400 per recorded second): slot n plays the recording at
  n / 4400 s, i.e. frame n // 44 for the 100 Hz channels and PAC sample n // 2 (2200 Hz). A host sampling with the
  default sequence therefore receives the recording value for value, whatever the link's timing; another sequence
  sees the recording at its true pace. Sensor k plays ``finger_k``; at the end the recording starts over.

Protocol (protocols/biotac.md): sensors see a chip-select mask per SPI shift (0x07 = all, a command broadcast).
Each sensor works in 16-bit words: a sample command ``1SSSSSSP`` starts a conversion; the next word clocked out of
that sensor carries the result, or an error word (0xA5xx) when the command had bad parity (A545), named no channel
(A558), was not a command (A53F), came too soon after the previous word (A52E), or when the read came less than 50 µs
after the command (A52D). ``0x61, id`` starts a property answer, clocked out one byte per byte (text up to '\\0').
Sensors not fitted, or silenced by a fault, leave MISO floating high (0xFF).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from touchstack.drivers import spi_codec
from touchstack.drivers.biotac import codec as bt

from .device import DeviceEmulator, EmulatorContext, TransactionChannel
from .registry import register_emulator

_EPS_S = 1e-9
_IDLE = 0xFF
_WORDS = [bytes(w) for w in bt.WORD_TABLE.tolist()]  # encoded word of every 12-bit value


class SignalSource(Protocol):
    def sample(self, sensor: int, channel: int, t_s: float, slot: int) -> int:
        """Raw 12-bit count of ``channel`` on ``sensor`` for a conversion started at ``t_s``; ``slot`` is the
        sensor's count of sampling commands before this one (its sample clock)."""
        ...

    def step(self, t_s: float) -> None:
        """Advance to simulation time ``t_s`` (after a physics step)."""
        ...


# --- replay ---------------------------------------------------------------------------------------------------

class ReplaySource:
    """Recorded counts from a biotac_penn npz trial at the sensor's sample clock (see the module docstring)."""

    FINGERS = ("finger_0", "finger_1")
    SLOTS_PER_FRAME = 44  # the recordings were made with the default sequence: 44 slots per 100 Hz frame
    SLOTS_PER_PAC = 2

    def __init__(self, path: str | Path, trial: str) -> None:
        p = Path(path)
        if not p.exists():
            raise FileNotFoundError(f"BioTac replay: no file {p}; expected a biotac_penn .npz "
                                    "(see shared/data/README.md)")
        with np.load(p) as z:
            trials = sorted({k.split("__")[0] for k in z.files})
            if trial not in trials:
                raise KeyError(f"BioTac replay: trial {trial!r} not in {p.name}; trials: {', '.join(trials)}")
            self.streams: list[dict[int, np.ndarray]] = []
            for finger in self.FINGERS:
                pre = f"{trial}__{finger}__"
                st: dict[int, np.ndarray] = {
                    bt.Channel.PAC: z[pre + "pac"].astype(np.int64).ravel(),
                    bt.Channel.PDC: z[pre + "pdc"].astype(np.int64),
                    bt.Channel.TAC: z[pre + "tac"].astype(np.int64),
                    bt.Channel.TDC: z[pre + "tdc"].astype(np.int64),
                }
                el = z[pre + "electrodes"].astype(np.int64)
                for i in range(el.shape[1]):
                    st[bt.electrode_channel(i)] = el[:, i].copy()
                self.streams.append(st)
        self.path = p
        self.trial = trial
        self.frames = len(self.streams[0][bt.Channel.PDC])
        self.slots = self.frames * self.SLOTS_PER_FRAME  # one pass through the recording

    def sample(self, sensor: int, channel: int, t_s: float, slot: int) -> int:
        if sensor >= len(self.streams):
            return bt.FULL_SCALE // 2
        data = self.streams[sensor].get(channel)
        if data is None:  # a channel the recording lacks (HAL, E20+): mid-scale
            return bt.FULL_SCALE // 2
        n = slot % self.slots
        i = n // self.SLOTS_PER_PAC if channel == bt.Channel.PAC else n // self.SLOTS_PER_FRAME
        return int(data[i])

    def frame_of(self, slot: int) -> int:
        """The recorded frame slot ``slot`` plays."""
        return (slot % self.slots) // self.SLOTS_PER_FRAME

    def step(self, t_s: float) -> None:
        pass


def parse_source(spec: str) -> tuple[str, str, str]:
    """``physics`` | ``replay:<npz>:<trial>`` → (kind, path, trial)."""
    if spec == "physics":
        return "physics", "", ""
    kind, sep, rest = spec.partition(":")
    if kind == "replay" and sep:
        path, sep2, trial = rest.rpartition(":")
        if sep2 and path and trial:
            return "replay", path, trial
    raise ValueError(f"BioTac source {spec!r} not understood; use 'physics' or 'replay:<npz file>:<trial>' "
                     "(e.g. replay:/work/shared/data/biotac_penn/cork.npz:cork_pdc100_1cm_01)")


# --- the SPI slave of one sensor ----------------------------------------------------------------------------------

@dataclass
class SlaveCounts:
    samples: int = 0
    parity_errors: int = 0  # commands received with bad parity
    error_words: int = 0  # error words sent
    injected: int = 0  # responses corrupted by the emulator's own fault options


@dataclass
class SensorSlave:
    index: int
    properties: dict[int, bytes]
    source: SignalSource
    channels: frozenset[int]
    rng: np.random.Generator
    parity_fault_rate: float = 0.0  # probability a data word leaves with a flipped bit
    error_word_rate: float = 0.0  # probability a read answers A545 instead of data
    silent_after_s: float | None = None  # stops answering (MISO floats) from this time on
    counts: SlaveCounts = field(default_factory=SlaveCounts)
    _out: bytes = b"\x01\x01"  # the word the next read shifts out
    _pending: tuple[int, float, int] | None = None  # (channel, command end time, slot) of a conversion in progress
    slot: int = 0  # sampling commands received: the sensor's sample clock
    _last_word_end_s: float = -1.0
    _last_data: bytes | None = None
    _prop: bytearray | None = None  # property answer being clocked out

    def power_cycle(self) -> None:
        self._out, self._pending, self._prop, self._last_data = b"\x01\x01", None, None, None
        self._last_word_end_s = -1.0

    def shift(self, mosi: bytes, t_s: float, byte_s: float) -> bytes:
        """This sensor is selected for ``mosi`` starting at ``t_s``; returns what it drives on MISO."""
        if self.silent_after_s is not None and t_s >= self.silent_after_s:
            return bytes([_IDLE]) * len(mosi)
        if len(mosi) == 2 and self._prop is None:  # the common case: one word
            return self._word(mosi[0], mosi[1], t_s, t_s + 2 * byte_s)
        out = bytearray()
        i, t = 0, t_s
        while i < len(mosi):
            if self._prop is not None and mosi[i] != 0x00:
                self._prop = None  # a new command ends a property answer the host stopped reading
            if self._prop is not None:
                out.append(self._prop.pop(0) if self._prop else _IDLE)
                if not self._prop:
                    self._prop = None
                i += 1
                t += byte_s
                continue
            if i + 1 >= len(mosi):  # half a word: the sensor's shift register waits for 16 clocks
                out.append(_IDLE)
                break
            out += self._word(mosi[i], mosi[i + 1], t, t + 2 * byte_s)
            i += 2
            t += 2 * byte_s
        return bytes(out)

    def _respond(self, t_s: float) -> bytes:
        if self._pending is not None:
            channel, t_cmd, slot = self._pending
            self._pending = None
            if t_s - t_cmd < bt.AFTER_SAMPLE_DELAY_S - _EPS_S:
                self._out = self._error(bt.ERR_INSUFFICIENT_SAMPLING_DELAY)
            else:
                value = int(self.source.sample(self.index, channel, t_cmd, slot))
                self.counts.samples += 1
                word = _WORDS[0 if value < 0 else bt.FULL_SCALE if value > bt.FULL_SCALE else value]
                self._last_data = word
                if self.error_word_rate and self.rng.random() < self.error_word_rate:
                    self.counts.injected += 1
                    word = self._error(bt.ERR_PARITY)
                elif self.parity_fault_rate and self.rng.random() < self.parity_fault_rate:
                    self.counts.injected += 1
                    b = bytearray(word)
                    b[int(self.rng.integers(0, 2))] ^= 1 << int(self.rng.integers(0, 8))
                    word = bytes(b)
                self._out = word
        return self._out

    def _error(self, code: int) -> bytes:
        self.counts.error_words += 1
        return bt.error_word_bytes(code)

    def _word(self, b0: int, b1: int, t_start: float, t_end: float) -> bytes:
        out = self._respond(t_start)
        too_soon = t_start - self._last_word_end_s < bt.INTERWORD_DELAY_S - _EPS_S
        self._last_word_end_s = t_end
        if b0 == 0x00:  # a read: nothing to do
            return out
        if b0 not in (bt.READ_COMMAND, bt.RESEND_COMMAND):
            self.slot += 1  # every command word takes a slot of the sample clock, good or bad
        if b0 & 0x80:
            if not bt.parity_ok(b0):
                self.counts.parity_errors += 1
                self._out = self._error(bt.ERR_PARITY)
            elif too_soon:
                self._out = self._error(bt.ERR_INSUFFICIENT_DELAY)
            else:
                ch = bt.command_channel(b0)
                if ch in self.channels:
                    self._pending = (int(ch), t_end, self.slot - 1)
                else:
                    self._out = self._error(bt.ERR_CHANNEL_NOT_RECOGNISED)
        elif b0 == bt.READ_COMMAND:
            answer = self.properties.get(b1)
            if answer is None:
                self._out = self._error(bt.ERR_UNKNOWN_COMMAND)
            else:
                self._prop = bytearray(answer)
        elif b0 == bt.RESEND_COMMAND:
            self._out = self._last_data if self._last_data is not None else self._error(bt.ERR_NOTHING_TO_RESEND)
        else:
            self._out = self._error(bt.ERR_UNKNOWN_COMMAND)
        return out


def _text(s: str) -> bytes:
    return s.encode("ascii") + b"\x00"


def sensor_properties(serial: str, firmware: str, flex: str, cpu_khz: int,
                      seq: bt.SamplingSequence) -> dict[int, bytes]:
    rate = int(seq.slot_rate_hz)
    return {
        bt.Property.SERIAL_NUMBER: _text(serial),
        bt.Property.FIRMWARE_VERSION: _text(firmware),
        bt.Property.FLEX_VERSION: _text(flex),
        bt.Property.CPU_SPEED: bytes((cpu_khz >> 8, cpu_khz & 0xFF)),
        bt.Property.SAMPLING_FREQUENCY: bytes((rate >> 8, rate & 0xFF)),
        bt.Property.SAMPLING_PATTERN: seq.commands + b"\x00",
    }


# --- the adapter's bus --------------------------------------------------------------------------------------------

class BioTacBus:
    """Up to three sensors sharing MOSI/MISO/SCLK, one chip select each."""

    _selected: dict[int, list[SensorSlave]]

    def __init__(self, slaves: list[SensorSlave | None], bit_rate_hz: float) -> None:
        if len(slaves) > bt.MAX_SENSORS:
            raise ValueError(f"at most {bt.MAX_SENSORS} BioTacs per adapter, got {len(slaves)}")
        self.slaves = slaves
        self.byte_s = 8.0 / bit_rate_hz
        self._batches: dict[bytes, spi_codec.SpiBatch] = {}
        self.bad_batches = 0
        self._selected = {m: [s for k, s in enumerate(slaves) if s is not None and m & (1 << k)] for m in range(256)}

    def shift(self, mosi: bytes, chip_select: int, t_s: float) -> bytes:
        byte_s = self.byte_s
        outs = [s.shift(mosi, t_s, byte_s) for s in self._selected[chip_select & 0xFF]]
        if not outs:
            return bytes([_IDLE]) * len(mosi)
        if len(outs) == 1:
            return outs[0]
        # several sensors driving MISO at once (a broadcast): wired AND, as an open-drain line would read
        return bytes(a & b for a, b in zip(outs[0], outs[1])) if len(outs) == 2 else \
            bytes(a & b & c for a, b, c in zip(*outs))

    def run_batch(self, payload: bytes, t_s: float) -> bytes:
        """An adapter batch from the link (``spi_codec``): executed on the simulation clock from ``t_s``."""
        batch = self._batches.get(payload)
        if batch is None:
            try:
                batch = spi_codec.decode_batch(payload)
            except ValueError:
                self.bad_batches += 1  # garbled on the way (a link fault): the adapter runs nothing, MISO floats
                return b"\xff" * len(payload)
            if len(self._batches) > 8:
                self._batches.clear()
            self._batches[payload] = batch
        parts = [self.shift(seg.mosi, seg.select, t_s + seg.start_s) for seg in batch.segments(8.0 / self.byte_s)]
        miso = b"".join(parts)  # segments are contiguous: each starts where the previous one ended
        return miso + b"\xff" * (len(payload) - len(miso))


DEFAULT_SERIALS = ("BT1207A2J13B0041", "BT1207A2J13B0042", "BT1207A2J13B0043")


@register_emulator("biotac")
class BioTacEmulator(DeviceEmulator):
    """Options (rig file ``[devices.NAME]`` or ``--set NAME.key=value``):

    ``source`` physics | replay:<npz>:<trial>; ``sensors`` how many are fitted (1..3, default 2); ``serials`` list;
    ``firmware`` (default "0211"), ``flex`` ("10"), ``cpu_khz`` (40000); ``pads`` the scene's pad names per sensor
    (physics); faults: ``parity_fault_rate``, ``error_word_rate``, ``silent_sensor`` with ``silent_after_s``.
    """

    driver_type = "biotac"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        o = ctx.options
        n = int(o.get("sensors", 2))
        if not 1 <= n <= bt.MAX_SENSORS:
            raise ValueError(f"biotac emulator: sensors must be 1..{bt.MAX_SENSORS}, got {n}")
        self.bit_rate_hz = int(o.get("bit_rate_hz", bt.BIT_RATE_HZ))
        kind, path, trial = parse_source(str(o.get("source", "physics")))
        self.source: SignalSource
        if kind == "replay":
            self.source = ReplaySource(path, trial)
        else:
            from .biotac_physics import PhysicsSource

            self.source = PhysicsSource(ctx, n)
        serials = list(o.get("serials", DEFAULT_SERIALS))
        seq = bt.sequence(bt.DEFAULT_SEQUENCE)
        channels = frozenset(int(c) for c in bt.Channel if c < bt.Channel.E20 and c != bt.Channel.STREAM)
        silent = o.get("silent_sensor")
        slaves: list[SensorSlave | None] = []
        fault_seed = int(ctx.rng.integers(2**31))
        for k in range(n):
            serial = serials[k] if k < len(serials) else DEFAULT_SERIALS[k]
            props = sensor_properties(str(serial), str(o.get("firmware", "0211")), str(o.get("flex", "10")),
                                      int(o.get("cpu_khz", 40000)), seq)
            slaves.append(SensorSlave(
                k, props, self.source, channels, np.random.default_rng([fault_seed, 7, k]),
                parity_fault_rate=float(o.get("parity_fault_rate", 0.0)),
                error_word_rate=float(o.get("error_word_rate", 0.0)),
                silent_after_s=float(o.get("silent_after_s", 0.0)) if silent is not None and int(silent) == k
                else None))
        self.bus = BioTacBus(slaves, self.bit_rate_hz)

    def channel(self) -> TransactionChannel:
        return TransactionChannel(protocol="spi", bit_rate_hz=self.bit_rate_hz)

    def port_options(self) -> dict[str, Any]:
        return {"bit_rate_hz": self.bit_rate_hz}

    def unplugged(self) -> None:
        """Power cut: conversions in progress and property answers are lost (the replay's place is kept)."""
        for s in self.bus.slaves:
            if s is not None:
                s.power_cycle()

    def step(self, t_s: float) -> None:
        self.source.step(t_s)

    def on_spi(self, mosi: bytes, chip_select: int, t_s: float) -> bytes:
        if chip_select == spi_codec.BATCH_SELECT:
            return self.bus.run_batch(mosi, t_s)
        return self.bus.shift(mosi, chip_select, t_s)

    def on_transaction(self, request: bytes, t_s: float) -> bytes:
        return self.bus.shift(request, bt.CS_ALL, t_s)
