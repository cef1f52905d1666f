"""Emulated firmware of seed 002's Teensy gripper: two fingers × seven taxels, speaking TSG/1 (docs/teensy-protocol.md)
over a pty (USB CDC serial) or a CAN bus.

What is modelled here, on top of the physics scene's finger joints and per-taxel contact forces:

* the motor behind its gearhead: a current-limited velocity drive (the MC3001 controller's mode), grip force from
  current through torque constant, gear ratio, efficiency and pinion radius; backlash as lost motion between the motor
  side and the fingers (on reversal the motor turns through the gap before the fingers move);
* the encoder on the motor shaft (quantised), from which the firmware reports opening and velocity, with the
  firmware's backlash compensation for the last drive direction;
* the taxels: each taxel's contact force → ADC counts through a saturating piezoresistive curve, per-taxel spread of
  offset and sensitivity, noise, 12-bit quantisation; firmware calibration (mN per count) and tare; drift with use and
  temperature as seed 002 found (off by default);
* the firmware: line parser with optional/required CRC, error replies, limits, stream timer, the tactile test.

The firmware core (:class:`TeensyFirmware`) is independent of the rig: it gets bytes/CAN frames, is stepped with the
sim time, and talks to a :class:`GripperPlant`. :class:`TeensyGripperEmulator` binds it to the rig and the scene.
"""

from __future__ import annotations

import logging
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pybullet as pb

from touchstack.drivers.teensy import codec as c

from .device import CanChannel, Channel, DeviceEmulator, EmulatorContext, StreamChannel
from .registry import register_emulator

PARAMS_FILE = Path(__file__).with_name("teensy_firmware.toml")
log = logging.getLogger(__name__)


def load_params(overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The firmware/hardware parameters, with ``{"section.key": value}`` or nested overrides applied."""
    params: dict[str, Any] = tomllib.loads(PARAMS_FILE.read_text())
    flat: dict[str, Any] = {}
    for k, v in (overrides or {}).items():
        if isinstance(v, dict):
            flat.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        else:
            flat[k] = v
    for k, v in flat.items():
        sec, _, key = k.partition(".")
        if sec not in params or key not in params[sec]:
            raise ValueError(f"unknown teensy firmware parameter {k!r}; the parameters are those of {PARAMS_FILE.name}"
                             " as section.key")
        params[sec][key] = v
    return params


class GripperPlant(Protocol):
    """The mechanics the firmware drives (the physics scene's two-finger gripper)."""

    def finger_opening_m(self) -> float: ...

    def drive(self, velocity_m_s: float, max_force_n: float) -> None:
        """Drive the opening at this rate (negative closes) with at most this grip force, for the next step."""

    def applied_force_n(self) -> float:
        """The grip force the drive applied in the last step (≥ 0 when squeezing)."""

    def taxel_forces_n(self) -> np.ndarray:
        """(14,) normal force on each taxel footprint, finger A 0..6 then finger B 0..6."""


# --- hardware models ----------------------------------------------------------------------------------------------

class Motor:
    """Current-limited velocity drive through a gearhead with backlash, read by a motor-side encoder."""

    def __init__(self, p: dict[str, Any], rng: np.random.Generator) -> None:
        self.rng = rng
        self.newton_per_amp: float = (p["torque_constant_nm_a"] * p["gear_ratio"] * p["gear_efficiency"]
                               / (2.0 * p["pinion_radius_m"]))
        self.opening_per_rad_m = 2.0 * p["pinion_radius_m"] / p["gear_ratio"]
        self.counts_per_m: float = p["encoder_counts_per_rev"] / (2 * math.pi * self.opening_per_rad_m)
        self.backlash_m = float(p["backlash_m"])
        self.no_load_a = p["no_load_current_ma"] / 1000.0
        self.max_speed_m_s = p["max_speed_mm_s"] / 1000.0
        self.current_noise_a = p["current_noise_ma"] / 1000.0
        self.motor_m: float | None = None  # motor-side position in opening units
        self.engaged = 0  # +1 driving open, -1 driving closed, 0 inside the backlash gap
        self.current_a = 0.0
        self.spin_a = 0.0

    def step(self, plant: GripperPlant, v_cmd_m_s: float, force_cap_n: float, dt_s: float,
             current_mode: bool = False) -> None:
        finger = plant.finger_opening_m()
        if self.motor_m is None:
            self.motor_m = finger
        v = max(-self.max_speed_m_s, min(self.max_speed_m_s, v_cmd_m_s))
        d = 0 if v == 0.0 else (1 if v > 0 else -1)
        half = self.backlash_m / 2.0
        if d != 0 and d != self.engaged:  # reversing or starting: the motor turns through the gap first
            self.engaged = 0
            self.motor_m = min(max(self.motor_m, finger - half), finger + half) + v * dt_s
            if d * (self.motor_m - finger) >= half:
                self.engaged = d
        if self.engaged and (d == self.engaged or d == 0):  # the tooth is in contact: the fingers follow the motor
            self.motor_m = finger + self.engaged * half
            # FORCE is the MC3001's current mode (its speed limit the set rate), where the plant models the difference
            drive_current = getattr(plant, "drive_current", None) if current_mode else None
            (drive_current or plant.drive)(v, force_cap_n)
        else:
            plant.drive(0.0, 0.0)
        load_a = abs(plant.applied_force_n()) / self.newton_per_amp if self.engaged else 0.0
        self.spin_a = self.no_load_a if d != 0 else 0.0
        self.current_a = load_a + self.spin_a + float(self.rng.normal(0.0, self.current_noise_a))

    def encoder_counts(self) -> int:
        return int(math.floor((self.motor_m or 0.0) * self.counts_per_m))


class TaxelChain:
    """Contact force per taxel → ADC counts (saturating pad, spread, noise, drift) → firmware mN (gain, tare)."""

    def __init__(self, p: dict[str, Any], drift: dict[str, Any], rng: np.random.Generator, drift_on: bool) -> None:
        n = c.TAXELS
        self.rng = rng
        self.full = float(2 ** p["adc_bits"] - 1)
        self.offset = p["offset_counts"] + rng.normal(0.0, p["offset_spread_counts"], n)
        self.sens = p["sensitivity_counts_per_n"] * (1.0 + rng.normal(0.0, p["sensitivity_spread"], n))
        self.sat_n = float(p["saturation_n"])
        self.noise = float(p["noise_counts"])
        # factory calibration: the linear gain and zero that were right when the gripper left the bench
        self.gain_mn = 1000.0 / self.sens
        self.zero = self.offset.copy()
        self.drift = dict(drift)
        self.drift_on = drift_on
        self.wear = np.ones(n)
        self.temp_k = 0.0  # above calibration temperature
        self._ambient_k = 0.0
        self._loaded = False

    def step_drift(self, t_s: float, dt_s: float, loaded: bool) -> None:
        if not self.drift_on:
            return
        d = self.drift
        self._ambient_k += float(self.rng.normal(0.0, d["ambient_walk_k_per_sqrt_s"] * math.sqrt(dt_s)))
        self.temp_k = d["warmup_k"] * (1.0 - math.exp(-t_s / d["warmup_tau_s"])) + self._ambient_k
        if loaded and not self._loaded:  # one more squeeze cycle on every pad that carries load
            self.wear *= 1.0 - d["sensitivity_loss_per_squeeze"]
        self._loaded = loaded

    def counts(self, force_n: np.ndarray) -> np.ndarray:
        f = np.maximum(np.asarray(force_n, dtype=float), 0.0)  # = np.clip(.., 0, None) at a fraction of its call cost
        sens = self.sens * self.wear
        off = self.offset
        if self.drift_on:
            sens = sens * (1.0 + self.drift["sensitivity_per_k"] * self.temp_k)
            off = off + self.drift["offset_counts_per_k"] * self.temp_k
        v = off + sens * self.sat_n * (1.0 - np.exp(-f / self.sat_n)) + self.rng.normal(0.0, self.noise, f.shape)
        out: np.ndarray = np.minimum(np.maximum(np.rint(v), 0.0), self.full).astype(np.int64)
        return out

    def to_mn(self, counts: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.rint((counts - self.zero) * self.gain_mn).astype(np.int64)
        return out


# --- firmware -----------------------------------------------------------------------------------------------------

@dataclass
class TestRun:
    params: dict[str, float]
    phase: str = "APPROACH"
    t_start_s: float = 0.0
    t_phase_s: float = 0.0
    contact_m: float = float("nan")
    t_contact_s: float = float("nan")
    force_cap_n: float = 0.0
    result: str = ""
    end_force_n: float = 0.0
    end_deform_m: float = 0.0
    peak_sum_n: float = 0.0
    prev_rate_hz: float = 0.0
    hold_m: float = float("nan")


@dataclass
class Out:
    """What a command handler answers: reply values for the line binding, one integer for CAN."""

    values: list[str] = field(default_factory=list)
    can_value: int = 0
    info: list[str] = field(default_factory=list)


class Refused(Exception):
    def __init__(self, code: c.ErrorCode, text: str) -> None:
        super().__init__(text)
        self.code = code
        self.text = text


class TeensyFirmware:
    """The gripper's firmware and hardware. Feed it ``on_bytes``/``on_can`` and ``step(t_s)``; it writes through the
    ``write`` / ``send_can`` callables it was given."""

    def __init__(self, plant: GripperPlant, rng: np.random.Generator, *, dt_s: float,
                 write: Callable[[bytes], None] | None = None,
                 send_can: Callable[[int, bytes], None] | None = None,
                 params: dict[str, Any] | None = None, drift: bool | None = None, can_node: int = 1,
                 can_base: int = c.CAN_BASE, boot_s: float = 0.0) -> None:
        self.p = params or load_params()
        self.plant = plant
        self.dt_s = dt_s
        self._write = write
        self._send_can = send_can
        self.node = can_node
        self.can_base = can_base
        self.motor = Motor(self.p["motor"], rng)
        self.motor.motor_m = plant.finger_opening_m()
        drift_on = bool(self.p["drift"]["enabled"] if drift is None else drift)
        self.taxels = TaxelChain(self.p["taxels"], self.p["drift"], rng, drift_on)
        fingers = self.p["fingers"]
        self.min_open_m = float(fingers["min_opening_m"])
        self.max_open_m = float(fingers["max_opening_m"])
        self.hw_force_n = self.p["motor"]["max_current_ma"] / 1000.0 * self.motor.newton_per_amp
        self.ilim_ma: float = float(self.p["motor"]["default_current_limit_ma"])
        self.flim_n = min(float(fingers["default_force_limit_n"]), self.ilim_ma / 1000.0 * self.motor.newton_per_amp)
        self.vlim_m_s = fingers["default_speed_limit_mm_s"] / 1000.0
        self.require_crc = False
        self.rate_hz = 0.0
        self.test_params = {k: v[5] for k, v in c.TEST_PARAMS.items()}
        self.mode = "idle"  # idle | pos | vel | force | home
        self.target_m = 0.0
        self.speed_m_s = 0.0
        self.force_n = 0.0
        self.test: TestRun | None = None
        self.test_count = 0
        self._pending: list[Callable[[], None]] = []
        self.last_report: dict[str, str] = {}
        self.fault = ""
        self.seq = 0
        self.boot_s = boot_s  # sim time of power-up: the device clock (micros()) counts from here
        self.t_s = 0.0  # device time, s since power-up
        self._buf = bytearray()
        self._overflow = False
        self._next_frame_s = 0.0
        self._vel_f = 0.0
        self._prev_pos_m: float | None = None
        self._last_counts = np.zeros(c.TAXELS, dtype=np.int64)  # the held scan (ADC counts, firmware mN)
        self._last_mn = np.zeros(c.TAXELS, dtype=np.int64)
        # The 14-channel ADC scan runs on its own timer ([taxels] scan_hz) and for every frame, so each frame carries
        # a scan of its own control period at any stream rate; between scans the firmware (control, status, TARE)
        # holds the last.
        scan_hz = float(self.p["taxels"]["scan_hz"])
        if not scan_hz > 0.0:
            raise ValueError(f"teensy firmware: taxels.scan_hz must be > 0, got {scan_hz:g}")
        self.scan_period_s = 1.0 / scan_hz
        self._next_scan_s = 0.0
        self._scan_t_s = float("nan")  # device time of the held scan
        self._pads_loaded = False  # the held scan's pads carry load (wear in the drift model)
        self.scans = 0
        self._home_offset_m = 0.0
        self.line_errors = 0
        self._handlers: dict[str, Callable[[c.Command], Out]] = {
            "HELP": self._help, "VER": self._ver, "ID": self._ver, "OPEN": self._open, "CLOSE": self._close,
            "POS": self._pos, "VEL": self._vel, "FORCE": self._force, "STOP": self._stop, "FLIM": self._flim,
            "ILIM": self._ilim, "VLIM": self._vlim, "STREAM": self._stream, "GET": self._get, "TARE": self._tare,
            "CAL": self._cal, "HOME": self._home, "TEST": self._test, "CRC": self._crc, "STATUS": self._status,
        }

    # -- derived quantities ----------------------------------------------------------------------------------------
    @property
    def newton_per_amp(self) -> float:
        return self.motor.newton_per_amp

    def ilim_force_n(self) -> float:
        return self.ilim_ma / 1000.0 * self.newton_per_amp

    def opening_m(self) -> float:
        """Opening from the encoder, compensated for backlash in the last drive direction (as the firmware does)."""
        m = self.motor
        enc = m.encoder_counts() / m.counts_per_m
        comp = -m.engaged * m.backlash_m / 2.0
        return enc + comp - self._home_offset_m

    def grip_estimate_n(self) -> float:
        # the firmware knows the friction current it commands the motor through, not the true load
        i = self.motor.current_a - self.motor.spin_a
        return max(0.0, i) * self.newton_per_amp if self.motor.engaged < 0 or self._squeezing() else 0.0

    def _squeezing(self) -> bool:
        return self.mode == "force" or (self.test is not None and self.test.phase in ("SQUEEZE", "HOLD"))

    # -- channels --------------------------------------------------------------------------------------------------
    def send_line(self, line: bytes) -> None:
        if self._write is not None:
            self._write(line)

    def on_bytes(self, data: bytes) -> None:
        for b in data:
            if b in (0x0A, 0x0D):
                if self._overflow:
                    self.line_errors += 1
                    self.send_line(c.err_line(c.ErrorCode.LINE_TOO_LONG, "?",
                                              f"line longer than {c.MAX_LINE_BYTES} bytes discarded"))
                elif self._buf:
                    self._line(bytes(self._buf))
                self._buf.clear()
                self._overflow = False
            elif b in (0x08, 0x7F):  # backspace/delete from a terminal
                if self._buf:
                    self._buf.pop()
            elif not self._overflow:
                self._buf.append(b)
                if len(self._buf) > c.MAX_LINE_BYTES:
                    self._overflow = True
                    self._buf.clear()

    def _line(self, raw: bytes) -> None:
        try:
            line = c.unseal(raw)
        except c.CodecError as e:
            self.line_errors += 1
            self.send_line(c.err_line(e.code, "?", e.text))
            return
        if not line.body:
            return
        try:
            cmd = c.parse_command(line.body)
        except c.CodecError as e:
            self.send_line(c.err_line(e.code, "?", e.text))
            return
        if self.require_crc and not line.has_crc and not (cmd.name == "CRC" and cmd.args[:1] == ("OPTIONAL",)):
            self.send_line(c.err_line(c.ErrorCode.CHECKSUM_REQUIRED, cmd.name,
                                      "checksums are required (CRC REQUIRE); append *CCCC or send CRC OPTIONAL",
                                      cmd.req_id))
            return
        try:
            out = self._dispatch(cmd)
        except Refused as e:
            self.send_line(c.err_line(e.code, cmd.name, e.text, cmd.req_id))
            return
        for text in out.info:
            self.send_line(c.info_line(text))
        self.send_line(c.ok_line(cmd.name if cmd.name != "ID" else "VER", out.values, cmd.req_id))
        self._flush_events()

    def _flush_events(self) -> None:
        """Events a command caused go out after its reply."""
        pending, self._pending = self._pending, []
        for fn in pending:
            fn()

    def _dispatch(self, cmd: c.Command) -> Out:
        h = self._handlers.get(cmd.name)
        if h is None:
            raise Refused(c.ErrorCode.UNKNOWN_COMMAND, f"unknown command {cmd.name[:20]}; send HELP for the list")
        try:
            return h(cmd)
        except Refused:
            raise
        except Exception as e:  # the firmware never dies on a command; it reports
            self.fault = f"internal: {type(e).__name__}"
            raise Refused(c.ErrorCode.FAULT, f"internal error {type(e).__name__}: {e}") from None

    def on_can(self, arbitration_id: int, data: bytes) -> None:
        fn_node = c.split_can_id(arbitration_id, self.can_base)
        if fn_node is None or fn_node != (c.FN_COMMAND, self.node):
            return  # not for us
        try:
            cc = c.CanCommand.unpack(data)
        except c.CodecError:
            self._can(c.FN_REPLY, c.CanReply(data[0] if data else 0, data[1] if len(data) > 1 else 0,
                                             c.ErrorCode.BAD_ARGUMENT).pack())
            return
        try:
            try:
                cmd = c.can_to_command(cc)
            except c.CodecError as e:
                raise Refused(e.code, e.text) from None
            out = self._dispatch(cmd)
        except Refused as e:
            self._can(c.FN_REPLY, c.CanReply(cc.op, cc.req, int(e.code)).pack())
            return
        self._can(c.FN_REPLY, c.CanReply(cc.op, cc.req, 0, len(out.info), out.can_value).pack())
        self._flush_events()

    def _can(self, function: int, payload: bytes) -> None:
        if self._send_can is not None:
            self._send_can(c.can_id(function, self.node, self.can_base), payload)

    # -- helpers ---------------------------------------------------------------------------------------------------
    @staticmethod
    def _num(cmd: c.Command, i: int, what: str, lo: float, hi: float, default: float | None = None) -> float:
        if i >= len(cmd.args):
            if default is None:
                raise Refused(c.ErrorCode.BAD_ARGUMENT, f"{cmd.name} needs {what}")
            return default
        try:
            v = float(cmd.args[i])
        except ValueError:
            raise Refused(c.ErrorCode.BAD_ARGUMENT, f"{what} {cmd.args[i][:16]!r} is not a number") from None
        if not math.isfinite(v) or not lo <= v <= hi:
            raise Refused(c.ErrorCode.OUT_OF_RANGE, f"{what} {v:g} outside {lo:g}..{hi:g}")
        return v

    def _not_busy(self, cmd: c.Command) -> None:
        if self.test is not None:
            raise Refused(c.ErrorCode.BUSY, f"a tactile test is running; {cmd.name} refused (send STOP to abort)")
        if self.fault:
            raise Refused(c.ErrorCode.FAULT, f"fault {self.fault}; send STOP to clear")

    def _force_ok(self, force_n: float) -> None:
        if force_n > self.flim_n + 1e-9:
            raise Refused(c.ErrorCode.FORCE_LIMIT, f"force {force_n:g} N exceeds the force limit "
                                                   f"{self.flim_n:g} N (FLIM); motion refused")

    # -- commands --------------------------------------------------------------------------------------------------
    def _help(self, cmd: c.Command) -> Out:
        lines = list(c.help_lines())
        return Out([str(len(lines))], len(lines), lines)

    def _ver(self, cmd: c.Command) -> Out:
        ident = self.p["identity"]
        major, minor = (int(x) for x in c.PROTOCOL_VERSION.split("."))
        fw = [int(x) for x in ident["firmware"].split(".")]
        return Out([f"protocol=TSG/{c.PROTOCOL_VERSION}", f"model={ident['model']}", f"fw={ident['firmware']}",
                    f"serial={ident['serial']}", f"fingers={c.FINGERS}", f"taxels={c.TAXELS_PER_FINGER}"],
                   (major << 24) | (minor << 16) | (fw[0] << 8) | fw[1])

    def _open(self, cmd: c.Command) -> Out:
        self._not_busy(cmd)
        speed = self._num(cmd, 0, "speed_mm_s", 0.1, self.vlim_m_s * 1000.0, self.vlim_m_s * 1000.0)
        self._go_pos(self.max_open_m, speed / 1000.0)
        return Out([f"{self.max_open_m * 1000:.3f}"])

    def _close(self, cmd: c.Command) -> Out:
        self._not_busy(cmd)
        force = self._num(cmd, 0, "force_n", 0.0, self.hw_force_n, self.flim_n)
        self._force_ok(force)
        self.mode, self.force_n, self.speed_m_s = "force", force, self.vlim_m_s
        return Out([f"{force:.3f}"])

    def _pos(self, cmd: c.Command) -> Out:
        self._not_busy(cmd)
        target = self._num(cmd, 0, "opening_mm", self.min_open_m * 1000, self.max_open_m * 1000) / 1000.0
        speed = self._num(cmd, 1, "speed_mm_s", 0.1, self.vlim_m_s * 1000.0, self.vlim_m_s * 1000.0)
        self._go_pos(target, speed / 1000.0)
        return Out([f"{target * 1000:.3f}"], int(target * 1e6))

    def _go_pos(self, target_m: float, speed_m_s: float) -> None:
        self.mode, self.target_m, self.speed_m_s = "pos", target_m, speed_m_s

    def _vel(self, cmd: c.Command) -> Out:
        self._not_busy(cmd)
        lim = self.vlim_m_s * 1000.0
        v = self._num(cmd, 0, "speed_mm_s", -lim, lim)
        self.mode, self.speed_m_s = "vel", v / 1000.0
        return Out([f"{v:.3f}"])

    def _force(self, cmd: c.Command) -> Out:
        self._not_busy(cmd)
        f = self._num(cmd, 0, "force_n", 0.0, self.hw_force_n)
        self._force_ok(f)
        self.mode, self.force_n, self.speed_m_s = "force", f, self.vlim_m_s
        return Out([f"{f:.3f}"])

    def _stop(self, cmd: c.Command) -> Out:
        if self.test is not None:
            self._end_test("ABORTED")
        self.fault = ""
        self.mode = "idle"
        return Out()

    def _flim(self, cmd: c.Command) -> Out:
        if cmd.args:
            self._not_busy(cmd)
            hi = min(self.hw_force_n, self.ilim_force_n())
            self.flim_n = self._num(cmd, 0, "force_n", 0.0, hi)
        return Out([f"{self.flim_n:.3f}"], int(round(self.flim_n * 1000)))

    def _ilim(self, cmd: c.Command) -> Out:
        if cmd.args:
            self._not_busy(cmd)
            self.ilim_ma = self._num(cmd, 0, "current_ma", 0.0, float(self.p["motor"]["max_current_ma"]))
            self.flim_n = min(self.flim_n, self.ilim_force_n())
        return Out([f"{self.ilim_ma:.1f}", f"flim={self.flim_n:.3f}"], int(round(self.ilim_ma)))

    def _vlim(self, cmd: c.Command) -> Out:
        if cmd.args:
            self._not_busy(cmd)
            self.vlim_m_s = self._num(cmd, 0, "speed_mm_s", 0.1, self.motor.max_speed_m_s * 1000.0) / 1000.0
        return Out([f"{self.vlim_m_s * 1000:.3f}"], int(round(self.vlim_m_s * 1e6)))

    def _stream(self, cmd: c.Command) -> Out:
        if cmd.args:
            r = self._num(cmd, 0, "rate_hz", 0.0, 1000.0)
            if 0.0 < r < 0.1:
                raise Refused(c.ErrorCode.OUT_OF_RANGE, "rate_hz must be 0 (off) or 0.1..1000")
            self.rate_hz = r
            self._next_frame_s = self.t_s
        return Out([f"{self.rate_hz:g}"], int(round(self.rate_hz * 1000)))

    def _get(self, cmd: c.Command) -> Out:
        self._emit_frame()
        return Out([str(self.seq - 1 & 0xFFFF)], (self.seq - 1) & 0xFFFF)

    def _tare(self, cmd: c.Command) -> Out:
        self._not_busy(cmd)
        self.taxels.zero = self._last_counts.astype(float)
        return Out([str(c.TAXELS)])

    def _cal(self, cmd: c.Command) -> Out:
        t = self.taxels
        if not cmd.args:
            info = [f"taxel {i} gain_mn_per_count={t.gain_mn[i]:.4f} zero={t.zero[i]:.1f}" for i in range(c.TAXELS)]
            return Out([str(c.TAXELS)], c.TAXELS, info)
        self._not_busy(cmd)
        if cmd.args[0].upper() == "RESET":
            t.gain_mn = 1000.0 / t.sens
            t.zero = t.offset.copy()
            return Out(["RESET"])
        if cmd.args[0].upper() == "REF":  # a known force rests on one taxel now: gain = force / (counts - zero)
            sub = c.Command("CAL", cmd.args[1:])
            i = int(self._num(sub, 0, "taxel", 0, c.TAXELS - 1))
            f_n = self._num(sub, 1, "force_n", 0.01, 100.0)
            delta = float(self._last_counts[i] - t.zero[i])
            if delta < 5.0:
                raise Refused(c.ErrorCode.OUT_OF_RANGE, f"taxel {i} reads only {delta:.0f} counts above zero; "
                                                        "put the reference load on it (and TARE unloaded first)")
            t.gain_mn[i] = f_n * 1000.0 / delta
            return Out([str(i), f"{t.gain_mn[i]:.4f}"], int(round(t.gain_mn[i] * 1000)))
        i = int(self._num(cmd, 0, "taxel", 0, c.TAXELS - 1))
        g = self._num(cmd, 1, "gain_mn_per_count", 0.0001, 1000.0)
        t.gain_mn[i] = g
        return Out([str(i), f"{g:.4f}"], int(round(g * 1000)))

    def _home(self, cmd: c.Command) -> Out:
        self._not_busy(cmd)
        self.mode, self.speed_m_s, self.force_n = "home", min(self.vlim_m_s, 0.01), min(2.0, self.flim_n)
        self._home_t_s = self.t_s
        return Out()

    def _crc(self, cmd: c.Command) -> Out:
        if cmd.args:
            a = cmd.args[0].upper()
            if a not in ("REQUIRE", "OPTIONAL"):
                raise Refused(c.ErrorCode.BAD_ARGUMENT, "CRC takes REQUIRE or OPTIONAL")
            self.require_crc = a == "REQUIRE"
        return Out(["REQUIRE" if self.require_crc else "OPTIONAL"], int(self.require_crc))

    def _status(self, cmd: c.Command) -> Out:
        phase = self.test.phase if self.test else "-"
        return Out([f"mode={self.mode}", f"test={phase}", f"opening_mm={self.opening_m() * 1000:.3f}",
                    f"flim={self.flim_n:.3f}", f"ilim={self.ilim_ma:.1f}", f"vlim={self.vlim_m_s * 1000:.3f}",
                    f"stream={self.rate_hz:g}", f"crc={'REQUIRE' if self.require_crc else 'OPTIONAL'}",
                    f"fault={self.fault or 'none'}", f"line_errors={self.line_errors}"], self._status_bits())

    def _test(self, cmd: c.Command) -> Out:
        if cmd.args[:1] == ("LAST",):  # the last end report again (a host that lost the EV line asks for it)
            last = self.last_report
            if not last:
                return Out([f"n={self.test_count}", "result=NONE"], self.test_count << 8 | 0xFF)
            return Out([f"{k}={v}" for k, v in last.items()],
                       int(last["n"]) << 8 | c.TEST_RESULTS.index(last["result"]))
        if cmd.args[:1] == ("?",):  # CAN GET of one parameter
            k = cmd.kwargs[0][0]
            v = self.test_params[k]
            return Out([f"{k}={v:g}"], int(round(v * c.TEST_PARAMS[k][1])))
        new = dict(self.test_params)
        for k, raw in cmd.kwargs:
            spec = c.TEST_PARAMS.get(k)
            if spec is None:
                raise Refused(c.ErrorCode.BAD_ARGUMENT, f"unknown test parameter {k[:16]!r}; allowed: "
                                                        + ", ".join(c.TEST_PARAMS))
            try:
                v = float(raw)
            except ValueError:
                raise Refused(c.ErrorCode.BAD_ARGUMENT, f"{k}={raw[:16]!r} is not a number") from None
            if not math.isfinite(v) or not spec[3] <= v <= spec[4]:
                raise Refused(c.ErrorCode.OUT_OF_RANGE, f"{k}={v:g} outside {spec[3]:g}..{spec[4]:g} {spec[2]}")
            new[k] = v
        unknown = [a for a in cmd.args if a.upper() != "SET"]
        if unknown:
            raise Refused(c.ErrorCode.BAD_ARGUMENT, f"TEST takes key=value arguments, got {unknown[0][:16]!r}")
        if new["force"] > new["fmax"]:
            raise Refused(c.ErrorCode.OUT_OF_RANGE, f"force={new['force']:g} N above fmax={new['fmax']:g} N")
        if cmd.args[:1] == ("SET",):  # CAN SET: remember only
            self.test_params = new
            k = cmd.kwargs[0][0]
            return Out([f"{k}={new[k]:g}"], int(round(new[k] * c.TEST_PARAMS[k][1])))
        self._not_busy(cmd)
        self._force_ok(new["fmax"])
        self.test_params = new
        self.test = TestRun(dict(new), t_start_s=self.t_s, t_phase_s=self.t_s, prev_rate_hz=self.rate_hz)
        self.test_count += 1
        self.rate_hz = new["rate"]
        self._next_frame_s = self.t_s
        self.mode = "test"
        self._pending.append(self._event_phase)
        return Out(["STARTED", f"n={self.test_count}"] + [f"{k}={v:g}" for k, v in new.items()],
                   self.test_count)

    # -- events ----------------------------------------------------------------------------------------------------
    def _event_phase(self) -> None:
        assert self.test is not None
        self.send_line(c.event_line("TEST", [self.test.phase], {"t_s": f"{self.t_s:.3f}"}))
        self._can(c.FN_EVENT, c.CanEvent(c.EV_PHASE, c.TEST_PHASES.index(self.test.phase)).pack())

    def _phase(self, name: str) -> None:
        assert self.test is not None
        self.test.phase, self.test.t_phase_s = name, self.t_s
        self._event_phase()

    def _end_test(self, result: str) -> None:
        tr = self.test
        assert tr is not None
        if not tr.result:  # ended before an end condition (STOP): the state now
            tr.end_force_n = self.grip_estimate_n()
            if math.isfinite(tr.contact_m):
                tr.end_deform_m = max(0.0, tr.contact_m - self.opening_m())
        tr.result = result
        vals = {"n": str(self.test_count), "result": result, "force_n": f"{tr.end_force_n:.3f}", "deform_mm": f"{tr.end_deform_m * 1000:.3f}",
                "contact_mm": f"{tr.contact_m * 1000:.3f}" if math.isfinite(tr.contact_m) else "nan",
                "t_contact_s": f"{tr.t_contact_s - tr.t_start_s:.3f}" if math.isfinite(tr.t_contact_s) else "nan",
                "duration_s": f"{self.t_s - tr.t_start_s:.3f}", "peak_sum_n": f"{tr.peak_sum_n:.3f}",
                "hold_force_n": f"{self.grip_estimate_n():.3f}"}
        self.last_report = vals
        self.send_line(c.event_line("TEST", ["DONE"], vals))
        contact_100um = int(round(tr.contact_m * 1e4)) if math.isfinite(tr.contact_m) else 0
        self._can(c.FN_EVENT, c.CanEvent(c.EV_TEST_DONE, c.TEST_RESULTS.index(result), int(tr.end_force_n * 1000),
                                         int(tr.end_deform_m * 1e6), contact_100um).pack())
        self.test = None
        self.rate_hz = tr.prev_rate_hz
        if result != "ABORTED" and tr.params["release"] >= 0.5:
            self._go_pos(self.max_open_m, self.vlim_m_s)
        else:
            self.mode = "idle"

    # -- the control loop ------------------------------------------------------------------------------------------
    def step(self, t_s: float) -> None:
        """One control period (the physics step): scan the taxels when due, run the mode, drive the motor, stream."""
        t_s = t_s - self.boot_s
        self.t_s = t_s
        try:
            frame_due = self.rate_hz > 0.0 and t_s + 1e-9 >= self._next_frame_s
            if t_s + 1e-9 >= self._next_scan_s:  # the scan timer
                self._scan()
                self._next_scan_s = max(self._next_scan_s + self.scan_period_s, t_s + self.scan_period_s / 2)
            elif frame_due:  # a frame reads the ADC itself and restarts the scan timer
                self._scan()
                self._next_scan_s = t_s + self.scan_period_s
            self._control()
        except Exception as e:  # a firmware never dies; it stops the motor and reports
            log.exception("teensy firmware: control step failed; motor stopped, FAULT reported")
            self.fault = f"{type(e).__name__}"
            self.mode, self.test = "idle", None
            self.plant.drive(0.0, 0.0)
            self.send_line(c.event_line("FAULT", [self.fault]))
            self._can(c.FN_EVENT, c.CanEvent(c.EV_FAULT, int(c.ErrorCode.FAULT)).pack())
        if self.rate_hz > 0.0 and t_s + 1e-9 >= self._next_frame_s:
            self._emit_frame()
            period = 1.0 / self.rate_hz
            self._next_frame_s = max(self._next_frame_s + period, t_s + period / 2)

    def _scan(self) -> None:
        """Read the 14 taxels through the ADC chain now; the firmware holds the result until the next scan."""
        forces = self.plant.taxel_forces_n()
        counts = self.taxels.counts(forces)
        self._last_counts = counts
        self._last_mn = self.taxels.to_mn(counts)
        self._pads_loaded = bool(forces.sum() > 0.5)
        self._scan_t_s = self.t_s
        self.scans += 1

    def _control(self) -> None:
        """One control period on the held scan: the mode's drive command, the motor, the pads' wear."""
        pos = self.opening_m()
        if self._prev_pos_m is not None:
            raw_v = (pos - self._prev_pos_m) / self.dt_s
            a = min(1.0, self.dt_s / self.p["motor"]["velocity_filter_s"])
            self._vel_f += a * (raw_v - self._vel_f)
        self._prev_pos_m = pos
        flim_cap = min(self.flim_n, self.ilim_force_n())
        v_cmd, cap = 0.0, flim_cap
        if self.mode == "pos":
            err = self.target_m - pos
            v_cmd = max(-self.speed_m_s, min(self.speed_m_s, self.p["motor"]["position_gain_1_s"] * err))
            if abs(err) < 2e-5:
                v_cmd = 0.0
        elif self.mode == "vel":
            v_cmd = self.speed_m_s
            if (v_cmd > 0 and pos >= self.max_open_m) or (v_cmd < 0 and pos <= self.min_open_m):
                v_cmd = 0.0
        elif self.mode == "force":
            v_cmd, cap = -self.speed_m_s, min(self.force_n, flim_cap)
        elif self.mode == "home":
            v_cmd, cap = -self.speed_m_s, self.force_n
            if self.t_s - self._home_t_s > 0.3 and abs(self._vel_f) < 1e-4:  # stalled at the closed stop
                self._home_offset_m += pos - self.min_open_m
                self.mode = "idle"
        elif self.mode == "test" and self.test is not None:
            v_cmd, cap = self._test_control(pos, flim_cap)
        self.motor.step(self.plant, v_cmd, cap, self.dt_s, current_mode=self.mode == "force")
        self.taxels.step_drift(self.t_s, self.dt_s, self._pads_loaded)

    def _test_control(self, pos: float, flim_cap: float) -> tuple[float, float]:
        tr = self.test
        assert tr is not None
        p = tr.params
        fmax = min(p["fmax"], flim_cap)
        taxel_n = self._last_mn / 1000.0
        per_finger = max(taxel_n[:c.TAXELS_PER_FINGER].sum(), taxel_n[c.TAXELS_PER_FINGER:].sum())
        grip = self.grip_estimate_n()
        tr.peak_sum_n = max(tr.peak_sum_n, float(taxel_n.sum()))
        speed = p["speed"] / 1000.0
        if tr.phase == "APPROACH":
            if taxel_n.max() >= p["contact"]:
                tr.contact_m, tr.t_contact_s = pos, self.t_s
                tr.force_cap_n = max(0.2, grip)
                self._phase("SQUEEZE")
            elif pos <= self.min_open_m + 0.0005:
                self._end_phase_hold("NO_CONTACT")
                return 0.0, 0.0
            # approach with a small force cap: contact must not bruise (seed 002: "without changing their shape")
            return -speed, min(1.0, fmax)
        if tr.phase == "SQUEEZE":
            deform = tr.contact_m - pos
            if max(grip, per_finger) > fmax:
                self._end_phase_hold("FORCE_LIMIT")
            elif deform >= p["dmax"] / 1000.0:
                self._end_phase_hold("DEFORM_LIMIT")
            elif grip >= p["force"] and tr.force_cap_n >= p["force"]:
                self._end_phase_hold("ACQUIRED")
            else:  # ramp the force cap: add force gradually until the target is reached
                tr.force_cap_n = min(p["force"], tr.force_cap_n + 10.0 * self.dt_s)
                return -speed / 3.0, tr.force_cap_n
            return 0.0, tr.force_cap_n
        if tr.phase == "HOLD":
            if self.t_s - tr.t_phase_s >= p["hold"]:
                self._end_test(tr.result)
                return 0.0, 0.0
            if tr.result == "NO_CONTACT":
                return 0.0, 0.0
            # the position loop holds where the squeeze ended (a gearmotor does not back off by itself)
            err = tr.hold_m - pos
            v = max(-speed, min(speed, self.p["motor"]["position_gain_1_s"] * err)) if abs(err) > 2e-5 else 0.0
            return v, tr.force_cap_n
        return 0.0, 0.0

    def _end_phase_hold(self, result: str) -> None:
        """The test's end condition: remember the state it ended in, then hold there."""
        tr = self.test
        assert tr is not None
        tr.result = result
        tr.hold_m = self.opening_m()
        tr.end_force_n = self.grip_estimate_n()
        if math.isfinite(tr.contact_m):
            tr.end_deform_m = max(0.0, tr.contact_m - tr.hold_m)
        self._phase("HOLD")

    def _status_bits(self) -> int:
        s = 0
        if abs(self._vel_f) > 5e-4:
            s |= c.STATUS_MOVING
        if self._last_mn.max(initial=0) >= 100:
            s |= c.STATUS_CONTACT
        applied = abs(self.plant.applied_force_n())
        if self.motor.engaged and applied > 0.0 and applied >= 0.97 * min(self.flim_n, self.ilim_force_n()):
            s |= c.STATUS_FORCE_LIMITED
        if self.test is not None:
            s |= c.STATUS_TEST
        if self.fault:
            s |= c.STATUS_FAULT
        if self.motor.current_a * 1000 >= 0.97 * self.ilim_ma:
            s |= c.STATUS_CURRENT_LIMITED
        return s

    def sample(self) -> c.Sample:
        """The frame now. A frame reads the ADC itself unless this control period has scanned already (a stream
        frame's step scans before its control; GET, or a stream that came back as a test ended, scan here)."""
        if self._scan_t_s != self.t_s:
            self._scan()
        t_us = int(round(self.t_s * 1e6)) & 0xFFFFFFFF
        return c.Sample(self.seq & 0xFFFF, t_us, max(0, int(round(self.opening_m() * 1e6))),
                        int(round(self._vel_f * 1e6)), int(round(self.motor.current_a * 1000)),
                        int(round(self.grip_estimate_n() * 1000)), self._status_bits(),
                        tuple(int(v) for v in self._last_mn))

    def _emit_frame(self) -> None:
        s = self.sample()
        self.seq += 1
        self.send_line(c.sample_line(s))
        if self._send_can is not None:
            for fn, payload in c.sample_to_can(s):
                self._can(fn, payload)


class ScenePlant:
    """The physics scene's two-finger gripper as the firmware's plant: the jaw actuator (opening, force-capped
    velocity drive) and the two pads' per-taxel contact forces (left pad = finger A, right = finger B; taxel i runs
    from the palm to the tip). A rig drift fault (``ctx.faults.drift``, N) adds to every taxel's force.

    With a rotor (``reflected_mass_kg`` > 0) and a compliant train (``train_stiffness_n_m`` > 0) the drive is a
    two-mass model in opening coordinates: the MC3001's current-limited velocity loop (or its current mode, for FORCE)
    accelerates the rotor's inertia reflected through the gearhead; the rotor drives the fingers through the gear
    train and the 3D-printed fingers' bending, a spring with the gearhead's loss as damping, whose force the fingers
    get (pybullet torque mode). A drive that arrives fast winds the spring past the current limit before the rotor
    stops: the impact of seed 000 Fig. 6, lasting tens of milliseconds as on the real gripper, not one physics step.
    Without a train stiffness the rotor's mass rides on the fingers (a rigid train: the impact is one solver step).
    """

    FINGER_RATE_S = 0.005  # smoothing of the fingers' rate in the train's damper

    def __init__(self, gripper: Any, ctx: EmulatorContext, reflected_mass_kg: float = 0.0,
                 train_stiffness_n_m: float = 0.0, train_damping_ratio: float = 0.2,
                 velocity_loop_s: float = 0.005) -> None:
        self.jaw = gripper.jaw
        self.rotor_kg = reflected_mass_kg if train_stiffness_n_m > 0.0 else 0.0
        self.k_n_m = train_stiffness_n_m
        self.c_n_s_m = 2.0 * train_damping_ratio * math.sqrt(train_stiffness_n_m * reflected_mass_kg)
        self.loop_s = velocity_loop_s
        self.dt_s = ctx.world.dt_s
        self.rotor_m: float | None = None  # rotor position and rate in opening units
        self.rotor_m_s = 0.0
        self.finger_m_s = 0.0
        self.motor_n = 0.0  # the motor's force on the rotor along +opening, last step
        if reflected_mass_kg > 0.0 and self.rotor_kg == 0.0:
            # rigid train: the rotor's inertia moves with the fingers, carried as finger mass, half on each
            for j in self.jaw.joints:
                m0 = pb.getDynamicsInfo(j.body, j.index, physicsClientId=ctx.world.client)[0]
                pb.changeDynamics(j.body, j.index, mass=m0 + reflected_mass_kg / len(self.jaw.joints),
                                 physicsClientId=ctx.world.client)
        pads = gripper.pads
        if "left" not in pads or "right" not in pads or any(pads[k].geometry.n_taxels != c.TAXELS_PER_FINGER
                                                            for k in ("left", "right")):
            raise ValueError(f"teensy-gripper {ctx.name}: the scene gripper needs pads 'left' and 'right' with "
                             f"{c.TAXELS_PER_FINGER} taxels each (assets/grippers/teensy.toml)")
        self.pads = (pads["left"], pads["right"])
        self.ctx = ctx

    def finger_opening_m(self) -> float:
        return float(self.jaw.position)

    def drive(self, velocity_m_s: float, max_force_n: float) -> None:
        self._drive(velocity_m_s, max_force_n, current_mode=False)

    def drive_current(self, velocity_m_s: float, max_force_n: float) -> None:
        """Current mode: the motor pushes with ``max_force_n`` toward ``velocity_m_s``'s sign, up to that rate."""
        self._drive(velocity_m_s, max_force_n, current_mode=True)

    def _drive(self, velocity_m_s: float, max_force_n: float, current_mode: bool) -> None:
        cap = max(0.0, max_force_n)
        if self.rotor_kg <= 0.0:
            self.jaw.set_velocity(velocity_m_s, cap)
            return
        x_f, v_f = float(self.jaw.position), float(self.jaw.velocity)
        if self.rotor_m is None or abs(self.rotor_m - x_f) > 0.005:  # power-up, or the fingers were reset
            self.rotor_m, self.rotor_m_s, self.finger_m_s = x_f, v_f, v_f
        dt, m = self.dt_s, self.rotor_kg
        # the fingers' rate as the damper sees it, smoothed over a few steps: a damper this strong on 60 g fingers,
        # explicit in pybullet's step, would ring at the step rate on their step-to-step jitter
        self.finger_m_s += (v_f - self.finger_m_s) * min(1.0, dt / self.FINGER_RATE_S)
        spring = self.k_n_m * (self.rotor_m - x_f)
        # the train's force on the fingers (+opening): the spring, and the gearhead's loss as a damper on the rotor's
        # motion relative to them
        train = spring + self.c_n_s_m * (self.rotor_m_s - self.finger_m_s)
        # velocity loop: carry the load and accelerate toward the set rate, within the current limit; current
        # mode: the limit itself until the rotor reaches the set rate (a force step, not a lunge at that rate)
        self.motor_n = max(-cap, min(cap, train + m * (velocity_m_s - self.rotor_m_s) / self.loop_s))
        if current_mode and velocity_m_s * (velocity_m_s - self.rotor_m_s) > 0.0:  # below the speed limit
            self.motor_n = math.copysign(cap, velocity_m_s)
        self.rotor_m_s += dt * (self.motor_n - train) / m
        self.rotor_m += dt * self.rotor_m_s
        self.jaw.set_force(-train)  # positive squeezes

    def applied_force_n(self) -> float:
        if self.rotor_kg <= 0.0:
            return float(self.jaw.effort)
        return -self.motor_n

    def taxel_forces_n(self) -> np.ndarray:
        f = np.concatenate([np.asarray(pad.taxel_forces_n(), dtype=float) for pad in self.pads])
        drift = self.ctx.faults.drift.at(self.ctx.world.time_s)
        return f + drift if drift else f


# --- the rig binding ----------------------------------------------------------------------------------------------

@register_emulator("teensy-gripper")
class TeensyGripperEmulator(DeviceEmulator):
    """Rig device: options ``link`` ("serial" | "can"), ``can_channel``, ``can_node``, ``drift`` (bool), ``params``
    (overrides of teensy_firmware.toml as ``{"section.key": value}``), ``gripper`` (the scene's gripper name)."""

    driver_type = "teensy-gripper"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        o = ctx.options
        self.link_kind = str(o.get("link", "serial"))
        if self.link_kind not in ("serial", "can"):
            raise ValueError(f"teensy-gripper {ctx.name}: link must be 'serial' or 'can', got {self.link_kind!r}")
        self.can_channel = str(o.get("can_channel", "239.74.163.2"))
        self.can_node = int(o.get("can_node", 1))
        self.params = load_params(o.get("params"))
        self.drift = o.get("drift")
        self.fw: TeensyFirmware | None = None

    def channel(self) -> Channel:
        if self.link_kind == "can":
            return CanChannel(interface="udp_multicast", channel=self.can_channel)
        # Teensy native USB CDC: the baud setting is ignored; full-speed bulk moves ~1.2 MB/s, polled every 1 ms
        return StreamChannel(kind="pty", baud=12_000_000, usb_latency_s=0.001)

    def port_options(self) -> dict[str, Any]:
        return {"can_node": self.can_node} if self.link_kind == "can" else {}

    def _plant(self) -> GripperPlant:
        scene = getattr(self.world, "scene", None)
        gripper = getattr(scene, "gripper", None)
        if gripper is None:
            raise ValueError(f"teensy-gripper {self.ctx.name}: the rig has no scene gripper; set [scene] gripper = "
                             '"teensy" in the rig file')
        mp = self.params["motor"]
        reflected = mp.get("rotor_inertia_kg_m2", 0.0) * (mp["gear_ratio"] / (2.0 * mp["pinion_radius_m"])) ** 2
        return ScenePlant(gripper, self.ctx, reflected, float(mp.get("train_stiffness_n_m", 0.0)),
                          float(mp.get("train_damping_ratio", 0.2)), float(mp.get("velocity_loop_s", 0.005)))

    def start(self) -> None:
        link = self.ctx.link
        self.fw = TeensyFirmware(
            self._plant(), self.ctx.rng, dt_s=self.world.dt_s,
            write=link.write if self.link_kind == "serial" else None,
            send_can=(lambda i, d: link.send_can(i, d)) if self.link_kind == "can" else None,
            params=self.params, drift=None if self.drift is None else bool(self.drift), can_node=self.can_node,
            boot_s=self.world.time_s)

    def step(self, t_s: float) -> None:
        if self.fw is not None:
            self.fw.step(t_s)

    def on_bytes(self, data: bytes, t_s: float) -> None:
        if self.fw is not None:
            self.fw.on_bytes(data)

    def on_can(self, arbitration_id: int, data: bytes, t_s: float) -> None:
        if self.fw is not None:
            self.fw.on_can(arbitration_id, data)

    def unplugged(self) -> None:
        if self.fw is not None:  # USB power lost: the motor stops; replugging powers up a fresh firmware (start())
            self.fw.plant.drive(0.0, 0.0)
            self.fw = None
