"""Driver of seed 002's Teensy two-finger tactile gripper (protocol TSG/1, docs/teensy-protocol.md).

One class, :class:`TeensyGripper`, is the :class:`Gripper`; its tactile stream is the :class:`TactileArray` at
``gripper.tactile`` (same connection, same frames, its own queue). The port picks the link:

* a serial device or pyserial URL (``/dev/ttyACM0``, the rig's pty symlink): line protocol with CRC-16 on every line;
* ``can://INTERFACE/CHANNEL`` (any python-can interface): the CAN binding, node ``can_node``.

A reader thread decodes everything the device sends. Corrupted or malformed lines/frames are counted
(``health.protocol_errors``; a lost stream frame also in ``health.drops``) and skipped; sequence gaps count as drops.
Safety limits (position, speed, force) are checked here before anything is sent.
"""

from __future__ import annotations

import collections
import math
import threading
import time
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..base import Device, DeviceInfo
from ..errors import (ChecksumError, ConfigError, DeviceReportedError, DeviceTimeout, DisconnectedError,
                      LifecycleError, ProtocolError, SafetyLimitError)
from ..frames import FloatArray, GripperLimits, GripperState, PadGeometry, TactileFrame, TactileGeometry
from ..interfaces import Gripper, TactileArray
from ..ports import parse_port
from ..registry import register_device
from ..transport import open_can, open_serial
from . import codec as c

MODEL_FILE = Path(__file__).with_name("tg2x7.toml")
#: error replies that mean our (sealed) line arrived damaged, e.g. a flipped bit turned its '*' into another byte
_LINE_DAMAGED = (c.ErrorCode.CHECKSUM, c.ErrorCode.CHECKSUM_REQUIRED, c.ErrorCode.LINE_TOO_LONG)


def _model() -> dict[str, Any]:
    return tomllib.loads(MODEL_FILE.read_text())


@dataclass(frozen=True)
class TeensyOptions:
    stream_rate_hz: float = 100.0  # frames/s while started (the seed sampled every 300 ms: 3.3 Hz)
    baudrate: int = 115200  # ignored by the Teensy's native USB; used on a UART adapter
    can_node: int = 1
    timeout_s: float = 1.0  # per request, wall time (a dead link, not a device-time deadline)
    retries: int = 2
    max_force_n: float = 15.0  # safety: grip force limit, also written to the device (FLIM)
    #: motor current limit written to the device (ILIM) before FLIM; 0 keeps the device's own. The grip force the
    #: firmware accepts is capped by what this current produces (about 20 N at the 400 mA default).
    current_limit_ma: float = 0.0
    max_velocity_m_s: float = 0.05
    min_position_m: float = 0.0
    max_position_m: float = 0.110
    require_crc: bool = True  # make the device reject host lines without checksum while we drive it
    queue_frames: int = 20000  # undelivered frames kept per stream; older ones are counted as drops

    def validate(self) -> None:
        if not 0.0 <= self.stream_rate_hz <= 1000.0:
            raise ValueError("stream_rate_hz must be within 0..1000")
        if not 0 <= self.can_node <= 15:
            raise ValueError("can_node must be within 0..15")
        if self.max_force_n <= 0 or self.max_velocity_m_s <= 0 or self.min_position_m >= self.max_position_m:
            raise ValueError("limits must be positive and min_position_m < max_position_m")


@dataclass(frozen=True)
class TactileTestResult:
    """What the device reported at the end of a tactile test, and every frame streamed during it."""

    result: str  # ACQUIRED, DEFORM_LIMIT, FORCE_LIMIT, NO_CONTACT, ABORTED, FAULT
    force_n: float
    deformation_m: float
    contact_opening_m: float
    times_s: FloatArray  # (N,) device time of each frame
    taxels_n: FloatArray  # (N, 14) finger A 0..6, finger B 0..6
    opening_m: FloatArray  # (N,)
    grip_n: FloatArray  # (N,)
    current_a: FloatArray  # (N,)
    end: dict[str, str] = field(default_factory=dict)  # every key=value of the device's end event


class _Tactile(TactileArray[TeensyOptions]):
    """The gripper's 14 taxels as a tactile array. Its lifecycle follows the gripper it belongs to."""

    type_name = "teensy-gripper-tactile"

    def __init__(self, parent: "TeensyGripper") -> None:
        super().__init__(parent.port, parent.options, name=f"{parent.name}.tactile")
        self._parent = parent
        self.health = parent.health
        self._q: collections.deque[TactileFrame] = collections.deque()

    @property
    def geometry(self) -> TactileGeometry:
        return self._parent.tactile_geometry

    def read_frame(self, timeout_s: float = 1.0) -> TactileFrame:
        self._parent.require_running("read tactile frames")
        frame: TactileFrame = self._parent._pop(self._q, timeout_s)
        return frame

    def tare(self) -> None:
        self._parent.tare()


@register_device
class TeensyGripper(Gripper[TeensyOptions]):
    """Seed 002's Teensy gripper, 2 fingers x 7 taxels, over USB serial or CAN (TSG/1)."""

    type_name = "teensy-gripper"
    Options = TeensyOptions
    port_help = "/dev/ttyACM0 (or the rig's pty symlink), socket://host:port, or can://INTERFACE/CHANNEL"

    def __init__(self, port: str, options: TeensyOptions | None = None, *, name: str = "") -> None:
        super().__init__(port, options, name=name)
        model = _model()
        self._model = model
        o = self.options
        self._limits = GripperLimits(o.min_position_m, o.max_position_m, o.max_velocity_m_s, o.max_force_n)
        self.tactile_geometry = TactileGeometry(tuple(
            PadGeometry(p["name"], p["rows"], p["cols"], (p["pitch_m"][0], p["pitch_m"][1]), p.get("link", ""))
            for p in model["pads"]), units="N")
        self.tactile = _Tactile(self)
        self._spec = parse_port(port)
        self._is_can = self._spec.scheme == "can"
        self._ser: Any = None
        self._bus: Any = None
        self._reader: threading.Thread | None = None
        self._alive = threading.Event()
        self._cond = threading.Condition()
        self._q: collections.deque[GripperState] = collections.deque()
        self._replies: dict[int, Any] = {}
        self._events: collections.deque[c.Event] = collections.deque(maxlen=256)
        self._req = 0
        self._send_lock = threading.Lock()
        self._asm = c.CanFrameAssembler()
        self._seq_raw: int | None = None
        self._seq = 0
        self._t_raw: int | None = None
        self._t_us = 0
        self._delivered = 0
        self._collector: list[tuple[float, c.Sample]] | None = None
        self._ident: dict[str, str] = {}
        self._link_error: BaseException | None = None
        self._prev_seq = 0
        self.rejected_lines = 0  # corrupted/malformed lines or CAN frames the driver skipped

    # -- interface properties --------------------------------------------------------------------------------------
    @property
    def limits(self) -> GripperLimits:
        return self._limits

    def companions(self) -> tuple[Device[Any], ...]:
        return (self.tactile,)

    def info(self) -> DeviceInfo:
        return DeviceInfo(type=self.type_name, port=self.port, model=self._ident.get("model", ""),
                          serial=self._ident.get("serial", ""), firmware=self._ident.get("fw", ""),
                          extra={"protocol": self._ident.get("protocol", ""), "link": "can" if self._is_can else
                                 "serial"})

    # -- lifecycle -------------------------------------------------------------------------------------------------
    def _do_open(self) -> None:
        if self._is_can:
            self._bus = open_can(self._spec)
        else:
            self._ser = open_serial(self.port, self.options.baudrate, timeout_s=0.05)
            self._ser.reset_input_buffer()
        self._alive.set()
        self._reader = threading.Thread(target=self._read_loop, name=f"{self.name}-reader", daemon=True)
        self._reader.start()

    def _do_configure(self) -> None:
        self.request("STREAM", "0")
        ver = self.request("VER")
        if self._is_can:
            major = (int(ver) >> 24) & 0xFF
            minor = (int(ver) >> 16) & 0xFF
            self._ident = {"protocol": f"TSG/{major}.{minor}", "fw": f"{(int(ver) >> 8) & 0xFF}.{int(ver) & 0xFF}"}
        else:
            assert isinstance(ver, c.Reply)
            self._ident = ver.fields()
            major = int(self._ident.get("protocol", "TSG/0").partition("/")[2].partition(".")[0] or 0)
        if major != self._model["protocol_major"]:
            raise ProtocolError(f"{self.name}: device speaks {self._ident.get('protocol')}, this driver TSG/"
                                f"{self._model['protocol_major']}.x; update the driver or the firmware")
        if self.options.require_crc and not self._is_can:
            self.request("CRC", "REQUIRE")
        self.request("VLIM", f"{self.options.max_velocity_m_s * 1000:g}")
        if self.options.current_limit_ma > 0:
            self.request("ILIM", f"{self.options.current_limit_ma:g}")
        self.request("FLIM", f"{self.options.max_force_n:g}")

    def _do_start(self) -> None:
        if self.options.stream_rate_hz > 0:
            self.request("STREAM", f"{self.options.stream_rate_hz:g}")

    def _do_stop(self) -> None:
        try:
            self.request("STREAM", "0")
            self.request("STOP")
        except (DeviceTimeout, DisconnectedError, DeviceReportedError):
            pass  # stopping must not fail on a link that is already gone

    def _do_close(self) -> None:
        try:
            if self._alive.is_set() and not self._is_can and self.options.require_crc:
                self.request("CRC", "OPTIONAL")  # leave the gripper typeable for a person at a terminal
        except (DeviceTimeout, DisconnectedError, DeviceReportedError, LifecycleError):
            pass
        self._alive.clear()
        if self._reader is not None:
            self._reader.join(timeout=2.0)
            self._reader = None
        if self._ser is not None:
            self._ser.close()
            self._ser = None
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None

    # -- requests --------------------------------------------------------------------------------------------------
    def request(self, name: str, *args: str, retries: int | None = None, timeout_s: float | None = None,
                **kwargs: str) -> Any:
        """Send one command and wait for its reply. Returns the :class:`codec.Reply` (serial) or the reply's integer
        value (CAN). Raises DeviceReportedError for an error reply, DeviceTimeout when nothing answers."""
        if not self._alive.is_set():
            raise LifecycleError(f"{self.name}: port not open; call open() first")
        if self._link_error is not None:
            raise DisconnectedError(f"{self.name}: link lost: {self._link_error}")
        tries = (self.options.retries if retries is None else retries) + 1
        timeout = self.options.timeout_s if timeout_s is None else timeout_s
        cmd = c.Command(name, tuple(args), tuple(kwargs.items()))
        with self._send_lock:
            if not self._is_can:
                rid = self._next_id()
                line = c.command_line(replace(cmd, req_id=rid), with_crc=True)
                return self._transact(name, lambda: self._write(line), rid, tries, timeout)
            try:
                frames = c.command_to_can(cmd, 0)
            except (c.CodecError, ValueError) as e:
                raise SafetyLimitError(f"{self.name}: {name} has no CAN form: {e}; nothing sent") from None
            result: Any = None
            for cc in frames:  # e.g. TEST: one SET per parameter, then TEST, each its own transaction
                rid = self._next_id()
                msg = replace(cc, req=rid).pack()
                result = self._transact(name, lambda m=msg: self._send_can(m), rid, tries, timeout)  # type: ignore[misc]
            return result

    def _next_id(self) -> int:
        self._req = (self._req + 1) % (256 if self._is_can else 65536)
        return self._req

    def _transact(self, name: str, send: Callable[[], None], rid: int, tries: int, timeout_s: float) -> Any:
        for attempt in range(tries):
            if attempt:
                self.health.count("retries")
            with self._cond:
                self._replies.pop(rid, None)
                self._replies.pop(-1, None)
            send()
            got = self._wait_reply(rid, timeout_s)
            if got is None:
                self.health.count("timeouts")
                continue
            if isinstance(got, str):  # "resend": the device could not read our line
                continue
            checked = self._check(name, got, attempt)
            if isinstance(checked, str):
                continue
            return checked
        raise DeviceTimeout(f"{self.name}: no valid reply to {name} within {timeout_s:g} s ({tries} tries); is the "
                            "gripper powered and on this port?")

    def _write(self, line: bytes) -> None:
        try:
            self._ser.write(line)
        except (OSError, ValueError) as e:
            raise DisconnectedError(f"{self.name}: write failed: {e}") from e
        except Exception as e:  # serial.SerialException
            raise DisconnectedError(f"{self.name}: write failed: {e}") from e

    def _send_can(self, payload: bytes) -> None:
        import can

        try:
            self._bus.send(can.Message(arbitration_id=c.can_id(c.FN_COMMAND, self.options.can_node), data=payload,
                                       is_extended_id=False))
        except (can.CanError, OSError) as e:
            raise DisconnectedError(f"{self.name}: CAN send failed: {e}") from e

    def _wait_reply(self, rid: int, timeout_s: float) -> Any:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                if rid in self._replies:
                    return self._replies.pop(rid)
                if -1 in self._replies:  # the device could not read a line (checksum): resend ours
                    self._replies.pop(-1)
                    return "resend"
                left = deadline - time.monotonic()
                if left <= 0 or self._link_error is not None:
                    return None
                self._cond.wait(left)

    def _check(self, name: str, got: Any, attempt: int) -> Any:
        if isinstance(got, c.ErrorReply) and got.code in _LINE_DAMAGED:
            return "resend"  # we always seal our lines: the device got a damaged copy of this one
        if isinstance(got, c.ErrorReply):
            if attempt and got.code == c.ErrorCode.BUSY and name == "TEST":
                return c.Reply("TEST", ("STARTED",), got.req_id)  # our first TEST did arrive; its reply was lost
            self.health.count("device_errors")
            raise DeviceReportedError(self.name, got.code, f"{got.code_name}: {got.text}")
        if isinstance(got, c.CanReply):
            if got.code:
                if attempt and got.code == c.ErrorCode.BUSY and name == "TEST":
                    return 0
                self.health.count("device_errors")
                try:
                    cname = c.ErrorCode(got.code).name
                except ValueError:
                    cname = f"E{got.code}"
                raise DeviceReportedError(self.name, got.code, f"{cname} (answering {name} over CAN)")
            return got.value
        return got

    # -- reading ---------------------------------------------------------------------------------------------------
    def _read_loop(self) -> None:
        try:
            if self._is_can:
                self._read_can()
            else:
                self._read_serial()
        except Exception as e:  # port gone: wake every waiter with the reason
            if self._alive.is_set():
                self._link_error = e
        finally:
            with self._cond:
                self._cond.notify_all()

    def _read_serial(self) -> None:
        buf = bytearray()
        while self._alive.is_set():
            chunk = self._ser.read(max(1, self._ser.in_waiting or 1))
            if not chunk:
                continue
            buf += chunk
            while True:
                nl = buf.find(b"\n")
                if nl < 0:
                    if len(buf) > 4 * c.MAX_LINE_BYTES:  # no newline for far too long: corrupted, resync
                        self._reject(bytes(buf[:8]))
                        buf.clear()
                    break
                raw = bytes(buf[:nl + 1])
                del buf[:nl + 1]
                if raw.strip():
                    self._line(raw)

    def _line(self, raw: bytes) -> None:
        try:
            item = c.parse_device_line(raw)
        except c.CodecError:
            self._reject(raw)
            return
        self._item(item)

    def _reject(self, raw: bytes) -> None:
        # a lost stream frame shows up as a sequence gap and is counted as a drop there
        self.rejected_lines += 1
        self.health.count("protocol_errors")

    def _read_can(self) -> None:
        node = self.options.can_node
        while self._alive.is_set():
            msg = self._bus.recv(timeout=0.05)
            if msg is None or msg.is_error_frame or msg.is_remote_frame:
                continue
            fn_node = c.split_can_id(msg.arbitration_id)
            if fn_node is None or fn_node[1] != node:
                continue
            fn, _ = fn_node
            data = bytes(msg.data)
            try:
                if fn == c.FN_REPLY:
                    rep = c.CanReply.unpack(data)
                    with self._cond:
                        self._replies[rep.req] = rep
                        self._cond.notify_all()
                elif fn == c.FN_EVENT:
                    self._item(c.can_event_to_event(c.CanEvent.unpack(data)))
                elif c.FN_FRAME <= fn < c.FN_FRAME + c.FRAME_PARTS:
                    s = self._asm.feed(fn, data)  # an incomplete set shows up as a sequence gap
                    if s is not None:
                        self._item(s)
            except c.CodecError:
                self._reject(b"")

    def _item(self, item: c.DeviceLine) -> None:
        if isinstance(item, c.Sample):
            self._sample(item)
        elif isinstance(item, (c.Reply, c.ErrorReply)):
            with self._cond:
                self._replies[item.req_id] = item
                self._cond.notify_all()
        elif isinstance(item, c.Event):
            with self._cond:
                self._events.append(item)
                self._cond.notify_all()

    def _sample(self, s: c.Sample) -> None:
        seq_mod = 256 if self._is_can else 65536
        if self._seq_raw is None:
            self._seq, self._t_us = s.seq, s.t_us
        else:
            self._seq = c.unwrap(self._seq_raw, self._seq, s.seq, seq_mod)
            gap = self._seq - self._prev_seq - 1
            if gap > 0:
                self.health.count("drops", gap)
            self._t_us = c.unwrap(self._t_raw or 0, self._t_us, s.t_us, 2 ** 32)
        self._seq_raw, self._t_raw, self._prev_seq = s.seq, s.t_us, self._seq
        t_s = self._t_us * 1e-6
        forces = np.asarray(s.taxels_mn, dtype=np.float64) / 1000.0
        raw = np.asarray(s.taxels_mn, dtype=np.int64)
        n = c.TAXELS_PER_FINGER
        state = GripperState(t_s, self._delivered, s.position_um * 1e-6, s.velocity_um_s * 1e-6, s.grip_mn / 1000.0,
                             s.current_ma / 1000.0, {"status": s.status, "device_seq": self._seq,
                                                     "taxel_sum_n": float(forces.sum())})
        tac = TactileFrame(t_s, self._delivered, (forces[:n].reshape(7, 1), forces[n:].reshape(7, 1)),
                           (raw[:n].reshape(7, 1), raw[n:].reshape(7, 1)), self.tactile_geometry)
        self._delivered += 1
        self.health.count("frames")
        with self._cond:
            for q, fr in ((self._q, state), (self.tactile._q, tac)):
                q.append(fr)  # type: ignore[arg-type]
                if len(q) > self.options.queue_frames:
                    q.popleft()
                    self.health.count("drops")
            if self._collector is not None:
                self._collector.append((t_s, s))
            self._cond.notify_all()

    def _pop(self, q: collections.deque[Any], timeout_s: float) -> Any:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not q:
                if self._link_error is not None:
                    raise DisconnectedError(f"{self.name}: link lost: {self._link_error}")
                left = deadline - time.monotonic()
                if left <= 0:
                    self.health.count("timeouts")
                    raise DeviceTimeout(f"{self.name}: no frame within {timeout_s:g} s (stream rate "
                                        f"{self.options.stream_rate_hz:g} Hz); is the stream on?")
                self._cond.wait(left)
            return q.popleft()

    def read_frame(self, timeout_s: float = 1.0) -> GripperState:
        self.require_running("read frames")
        return self._pop(self._q, timeout_s)  # type: ignore[no-any-return]

    # -- commands --------------------------------------------------------------------------------------------------
    def command_position(self, position_m: float) -> None:
        self.check_position(position_m)
        self.request("POS", f"{position_m * 1000:.3f}")

    def command_velocity(self, velocity_m_s: float) -> None:
        self.check_velocity(velocity_m_s)
        self.request("VEL", f"{velocity_m_s * 1000:.3f}")

    def command_effort(self, effort_n: float) -> None:
        self.check_effort(effort_n)
        self.request("FORCE", f"{effort_n:.3f}")

    def stop_motion(self) -> None:
        self.request("STOP")

    def set_effort_limit(self, effort_n: float) -> None:
        """FLIM: the firmware caps every following motion's grip force here (never above ``max_force_n``)."""
        self.check_effort(effort_n)
        self.request("FLIM", f"{effort_n:.3f}")

    def open_jaws(self) -> None:
        self.request("OPEN")

    def close_jaws(self, effort_n: float | None = None) -> None:
        f = self.limits.max_effort_n if effort_n is None else effort_n
        self.check_effort(f)
        self.request("CLOSE", f"{f:.3f}")

    def tare(self) -> None:
        self.request("TARE")

    def set_stream_rate(self, rate_hz: float) -> None:
        if not 0.0 <= rate_hz <= 1000.0:
            raise SafetyLimitError(f"{self.name}: stream rate {rate_hz:g} Hz outside 0..1000; nothing sent")
        self.request("STREAM", f"{rate_hz:g}")

    # -- the tactile test (seed 002 §5.1) ----------------------------------------------------------------------
    def run_tactile_test(self, *, contact_n: float = 0.15, force_n: float = 4.0, max_force_n: float = 10.0,
                         max_deformation_m: float = 0.006, speed_m_s: float = 0.015, hold_s: float = 0.6,
                         rate_hz: float = 100.0, release: bool = True, timeout_s: float = 60.0,
                         on_frame: Callable[[float, c.Sample], None] | None = None) -> TactileTestResult:
        """Close until contact, add force until ``force_n`` is acquired, never beyond ``max_force_n`` or
        ``max_deformation_m`` past first contact; the device streams frames meanwhile and reports its end state.
        ``timeout_s`` is wall time for a device that never reports (a dead link)."""
        self.require_running("run a tactile test")
        if max_force_n > self.limits.max_effort_n:
            raise SafetyLimitError(f"{self.name}: max_force_n {max_force_n:g} N exceeds the driver's limit "
                                   f"{self.limits.max_effort_n:g} N; nothing sent")
        if not 0 < force_n <= max_force_n:
            raise SafetyLimitError(f"{self.name}: force_n {force_n:g} N must be within (0, max_force_n]")
        self.check_velocity(speed_m_s)
        if not 0 < max_deformation_m <= self.limits.max_position_m:
            raise SafetyLimitError(f"{self.name}: max_deformation_m {max_deformation_m:g} m out of range")
        frames: list[tuple[float, c.Sample]] = []
        n_before = self._last_test_number()
        with self._cond:
            self._events.clear()
            self._collector = frames
        try:
            self.request("TEST", contact=f"{contact_n:g}", force=f"{force_n:g}", fmax=f"{max_force_n:g}",
                         dmax=f"{max_deformation_m * 1000:g}", speed=f"{speed_m_s * 1000:g}", hold=f"{hold_s:g}",
                         rate=f"{rate_hz:g}", release="1" if release else "0")
            done = self._wait_done(timeout_s, frames, on_frame, n_before + 1)
        finally:
            with self._cond:
                self._collector = None
        return self._result(done, frames)

    def _last_test_number(self) -> int:
        got = self.request("TEST", "LAST")
        if isinstance(got, c.Reply):
            return int(got.fields().get("n", "0"))
        return int(got) >> 8

    def _poll_last(self, n: int) -> c.Event | None:
        """The device's last end report, if it is that of test ``n`` (its EV line was lost or corrupted)."""
        got = self.request("TEST", "LAST")
        if isinstance(got, c.Reply):
            f = got.fields()
            if f.get("n") != str(n) or f.get("result", "NONE") == "NONE":
                return None
            return c.Event("TEST", ("DONE",), tuple((k, v) for k, v in f.items()))
        if int(got) >> 8 != n or int(got) & 0xFF >= len(c.TEST_RESULTS):
            return None
        return c.Event("TEST", ("DONE",), (("n", str(n)), ("result", c.TEST_RESULTS[int(got) & 0xFF])))

    def _wait_done(self, timeout_s: float, frames: list[tuple[float, c.Sample]],
                   on_frame: Callable[[float, c.Sample], None] | None, n: int) -> c.Event:
        deadline = time.monotonic() + timeout_s
        seen = 0
        quiet_since = time.monotonic()
        saw_test = False
        while True:
            poll = False
            with self._cond:
                if len(frames) > seen:
                    quiet_since = time.monotonic()
                    for _, s in frames[seen:]:
                        if s.status & c.STATUS_TEST:
                            saw_test = True
                        elif saw_test:
                            poll = True  # frames say the test is over
                    if on_frame is not None:
                        for t_s, s in frames[seen:]:
                            on_frame(t_s, s)
                    seen = len(frames)
                for ev in self._events:
                    if ev.kind == "TEST" and ev.words[:1] == ("DONE",) and ev.get("n", str(n)) == str(n):
                        return ev
                    if ev.kind == "FAULT":
                        raise DeviceReportedError(self.name, int(c.ErrorCode.FAULT), " ".join(ev.words))
                if self._link_error is not None:
                    raise DisconnectedError(f"{self.name}: link lost during the tactile test: {self._link_error}")
                if time.monotonic() - quiet_since > 0.5:  # the stream went quiet: the test may have ended
                    poll = True
                    quiet_since = time.monotonic()
                if not poll:
                    self._cond.wait(0.05)
            if poll:
                done = self._poll_last(n)
                if done is not None:
                    return done
            if time.monotonic() > deadline:
                try:
                    self.request("STOP")
                except Exception:
                    pass
                raise DeviceTimeout(f"{self.name}: tactile test did not report its end within {timeout_s:g} s")

    def _result(self, done: c.Event, frames: list[tuple[float, c.Sample]]) -> TactileTestResult:
        def num(key: str) -> float:
            try:
                return float(done.get(key, "nan"))
            except ValueError:
                return math.nan
        n = len(frames)
        return TactileTestResult(
            result=done.get("result", "?"), force_n=num("force_n"), deformation_m=num("deform_mm") / 1000.0,
            contact_opening_m=num("contact_mm") / 1000.0,
            times_s=np.array([t for t, _ in frames], dtype=np.float64),
            taxels_n=np.array([s.taxels_mn for _, s in frames], dtype=np.float64).reshape(n, c.TAXELS) / 1000.0,
            opening_m=np.array([s.position_um for _, s in frames], dtype=np.float64) * 1e-6,
            grip_n=np.array([s.grip_mn for _, s in frames], dtype=np.float64) / 1000.0,
            current_a=np.array([s.current_ma for _, s in frames], dtype=np.float64) / 1000.0,
            end=dict(done.values))


__all__ = ["TactileTestResult", "TeensyGripper", "TeensyOptions", "ChecksumError", "ConfigError"]
