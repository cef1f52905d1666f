"""Dynamixel servos on one half-duplex port: ``dynamixel-bus`` (ServoBus) and ``dynamixel-gripper`` (a jaw servo).

One transaction at a time (the bus is half duplex): send an instruction, collect the status packets it asks for,
within a deadline of the wire time both ways plus each servo's return delay plus ``timeout_s``. Lost, corrupted or
foreign bytes are counted and skipped (the decoder resynchronises on the next header); a transaction that got no
valid answer is retried ``retries`` times, then raises :class:`DeviceTimeout` (or the last protocol error).

Values: ``read``/``write`` take control-table names (``goal_position``) or roles, raw integers in the item's own units;
``ServoState`` frames carry SI (rad centred on the encoder's middle, rad/s, load as a fraction of the maximum torque and
as an estimated torque from the stall torque). Goals outside an item's range, or outside the limits the servo holds
(position limits, velocity limit, PWM/current limit) are refused before anything is sent.
"""

from __future__ import annotations

import glob
import logging
import os
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..base import DeviceInfo
from ..errors import (
    ChecksumError,
    ConfigError,
    DeviceReportedError,
    DeviceTimeout,
    DisconnectedError,
    LifecycleError,
    ProtocolError,
    SafetyLimitError,
)
from ..frames import GripperLimits, GripperState, ServoState
from ..interfaces import Gripper, ServoBus
from ..registry import register_device
from ..transport import open_serial
from . import codec as c
from .tables import ControlTable, Item, table_for, table_for_model

log = logging.getLogger(__name__)

try:  # what a vanished serial port raises: OSError, pyserial's SerialException (an OSError), termios.error
    import termios

    _PORT_ERRORS: tuple[type[BaseException], ...] = (OSError, termios.error)
except ImportError:  # pragma: no cover - not POSIX
    _PORT_ERRORS = (OSError,)

#: contiguous blocks read for a state frame, per protocol: (first role, last role) spans
_STATE_SPAN = {1: ("present_position", "realtime_tick"), 2: ("realtime_tick", "present_position")}


@dataclass(frozen=True)
class DynamixelOptions:
    protocol: float = 2.0
    baud: int = 57600
    ids: tuple[int, ...] = ()  # servos on the bus; empty = scan ids 0..scan_max_id at configure
    scan_max_id: int = 20
    model: str = ""  # model to assume when a model number is unknown ("MX-28", "XM430-W350"); "" = refuse
    retries: int = 3  # extra attempts after a failed transaction
    timeout_s: float = 0.1  # per transaction, on top of the wire time
    stream_rate_hz: float = 50.0  # read_frame pacing (0 = as fast as the bus allows)
    return_delay_s: float = 0.0005  # assumed until read from the servos (MX-28 default 250 × 2 µs)

    def validate(self) -> None:
        if self.protocol not in (1.0, 2.0):
            raise ValueError(f"protocol must be 1.0 or 2.0 (got {self.protocol})")
        if self.retries < 0:
            raise ValueError(f"retries must be ≥ 0 (got {self.retries})")
        if self.timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0 (got {self.timeout_s})")
        if self.baud <= 0:
            raise ValueError(f"baud must be > 0 (got {self.baud})")
        for i in self.ids:
            if not 0 <= i <= c.MAX_ID[int(self.protocol)]:
                raise ValueError(f"servo id {i} outside 0..{c.MAX_ID[int(self.protocol)]}")


def usb_latency_timer_ms(port: str) -> int | None:
    """The FTDI latency timer of a USB-serial port (ms), or None when the port has none (pty, native UART).

    It adds up to this much to every reply; ROBOTIS and LeRobot recommend 1 ms (`echo 1 > .../latency_timer`)."""
    try:
        name = os.path.basename(os.path.realpath(port))
    except OSError:
        return None
    for path in glob.glob(f"/sys/bus/usb-serial/devices/{name}/latency_timer"):
        try:
            with open(path) as f:
                return int(f.read().strip())
        except (OSError, ValueError):
            return None
    return None


@dataclass
class _Servo:
    id: int
    table: ControlTable
    limits: dict[str, int] = field(default_factory=dict)  # present values of the items other bounds refer to
    return_level: int = 2
    hardware_error: int = 0


@register_device
class DynamixelBus(ServoBus[DynamixelOptions]):
    """ROBOTIS Dynamixel servos (Protocol 1.0 or 2.0) on one half-duplex serial bus, addressed by id."""

    type_name = "dynamixel-bus"
    Options = DynamixelOptions
    port_help = "a serial device (/dev/ttyUSB0, /dev/serial/by-id/...) or the rig's pty symlink"

    def __init__(self, port: str, options: DynamixelOptions | None = None, *, name: str = "") -> None:
        super().__init__(port, options, name=name)
        self.protocol = int(self.options.protocol)
        self._ser: Any = None
        self._dec = c.StreamDecoder(self.protocol, status=True)
        self._lock = threading.RLock()
        self.servos: dict[int, _Servo] = {}
        self.latency_timer_ms: int | None = None
        self._byte_s = 10.0 / self.options.baud
        self._seq = 0
        self._tick_last: int | None = None
        self._tick_base_ms = 0
        self._next_frame_s = 0.0

    # -- lifecycle -------------------------------------------------------------------------------------------------
    def _do_open(self) -> None:
        self._ser = open_serial(self.port, self.options.baud, timeout_s=0.0)
        self.latency_timer_ms = usb_latency_timer_ms(self.port)
        if self.latency_timer_ms is not None and self.latency_timer_ms > 1:
            log.warning("%s: USB latency timer is %d ms; every reply waits up to that long. Set it to 1 ms: "
                        "echo 1 | sudo tee /sys/bus/usb-serial/devices/%s/latency_timer", self.port,
                        self.latency_timer_ms, os.path.basename(os.path.realpath(self.port)))

    def _do_configure(self) -> None:
        ids = list(self.options.ids) or list(range(0, self.options.scan_max_id + 1))
        found: dict[int, int] = {}
        for i in ids:
            try:
                found[i] = self._ping(i, retries=self.options.retries if self.options.ids else 0)
            except DeviceTimeout:
                if self.options.ids:
                    raise DeviceTimeout(f"{self.name}: servo {i} does not answer on {self.port} at "
                                        f"{self.options.baud} baud, Protocol {self.protocol}.0. Check its id, "
                                        "baud rate, protocol, power and wiring.") from None
        if not found:
            raise DeviceTimeout(f"{self.name}: no servo answered on {self.port} (ids {ids[0]}..{ids[-1]}, "
                                f"{self.options.baud} baud, Protocol {self.protocol}.0)")
        for i, model_number in found.items():
            self._add_servo(i, model_number)

    def _add_servo(self, servo_id: int, model_number: int) -> None:
        table = table_for(self.protocol, model_number)
        if table is None:
            if not self.options.model:
                raise ConfigError(f"servo {servo_id} reports model number {model_number}, which has no control "
                                  f"table under Protocol {self.protocol}.0; set option 'model' to the nearest one",
                                  key="model")
            table = table_for_model(self.options.model, self.protocol)
        s = _Servo(servo_id, table)
        self.servos[servo_id] = s
        self._refresh_limits(s)

    def _refresh_limits(self, s: _Servo) -> None:
        """Read the items that other items' bounds refer to, the status return level and return delay."""
        refs = {b.lstrip("-") for it in s.table.items.values() for b in (it.min, it.max) if isinstance(b, str)}
        if s.table.has("operating_mode"):
            refs.add("operating_mode")
        for name in sorted(refs):
            s.limits[name] = self._read_item(s, s.table.item(name))
        if s.table.has("status_return_level"):
            s.return_level = self._read_item(s, s.table.item("status_return_level"))
        s.limits["_torque_on"] = self._read_item(s, s.table.item("torque_enable"))

    def _do_close(self) -> None:
        if self._ser is not None:
            try:
                self._ser.close()
            finally:
                self._ser = None

    def info(self) -> DeviceInfo:
        models = sorted({s.table.model for s in self.servos.values()})
        return DeviceInfo(type=self.type_name, port=self.port, model=", ".join(models),
                          extra={"protocol": self.protocol, "baud": self.options.baud,
                                 "ids": sorted(self.servos), "latency_timer_ms": self.latency_timer_ms})

    # -- transactions -------------------------------------------------------------------------------------------
    def _send(self, packet: bytes) -> None:
        if self._ser is None:
            raise LifecycleError(f"{self.name}: port not open")
        try:
            self._ser.reset_input_buffer()
            self._ser.write(packet)
        except _PORT_ERRORS as e:
            # the adapter went away (unplugged, or the rig's pty was recreated): reopen once, then give up
            self._reopen(e)
            try:
                self._ser.reset_input_buffer()
                self._ser.write(packet)
            except _PORT_ERRORS as e2:
                raise DisconnectedError(f"{self.name}: writing to {self.port} failed: {e2}") from e2
        self._dec.reset()

    def _reopen(self, cause: BaseException) -> None:
        try:
            self._ser.close()
        except _PORT_ERRORS:
            pass
        try:
            self._ser = open_serial(self.port, self.options.baud, timeout_s=0.0)
        except DisconnectedError as e:
            raise DisconnectedError(f"{self.name}: {self.port} is gone ({cause}); reopening failed: {e}") from e
        self.health.count("reconnects")
        log.warning("%s: reopened %s after %s", self.name, self.port, cause)

    def _collect(self, want: Sequence[int], reply_bytes: int, tx_bytes: int,
                 reply_params: int | Mapping[int, int] | None = None) -> dict[int, c.Packet]:
        """Status packets from the ids in ``want`` (in any order), until all came or the deadline passed. A reply
        of the wrong length is a late answer to an earlier, timed-out transaction: skipped, not taken."""
        wire_s = (tx_bytes + reply_bytes) * self._byte_s + len(want) * self.options.return_delay_s
        deadline = time.monotonic() + wire_s + self.options.timeout_s
        got: dict[int, c.Packet] = {}
        bad: c.BadPacket | None = None
        while len(got) < len(want):
            now = time.monotonic()
            if now >= deadline:
                break
            try:
                n = self._ser.in_waiting
                data = self._ser.read(n) if n else b""
            except _PORT_ERRORS as e:
                raise DisconnectedError(f"{self.name}: reading from {self.port} failed: {e}") from e
            if not data:
                time.sleep(min(0.0005, max(0.0, deadline - now)))
                continue
            for item in self._dec.feed(data):
                if isinstance(item, c.BadPacket):
                    self.health.count("protocol_errors")
                    if item.reason == "checksum":
                        bad = item
                elif item.id in want and item.id not in got and (
                        reply_params is None or item.error
                        or len(item.params) == (reply_params if isinstance(reply_params, int)
                                                else reply_params.get(item.id, len(item.params)))):
                    got[item.id] = item
                else:
                    self.health.count("protocol_errors")  # an echo, a stray or a duplicate answer
        if len(got) < len(want) and bad is not None and not got:
            raise ChecksumError(f"{self.name}: answer from servo {bad.id} failed its "
                                f"{'checksum' if self.protocol == 1 else 'CRC'} ({bad.raw.hex(' ')})")
        return got

    def transact(self, servo_id: int, inst: int, params: bytes = b"", *, want: Sequence[int] | None = None,
                 reply_params: int | Mapping[int, int] = 0, retries: int | None = None) -> dict[int, c.Packet]:
        """Send one instruction, return the status packets of ``want`` (default: ``servo_id`` unless broadcast).

        Retries on timeouts, bad checks and the servo's own checksum complaint; raises the servo's command errors."""
        if want is None:
            want = [] if servo_id == c.BROADCAST_ID else [servo_id]
        pkt = c.encode_instruction(self.protocol, servo_id, inst, params)
        overhead = 6 if self.protocol == 1 else 11
        reply_bytes = sum(overhead + (reply_params if isinstance(reply_params, int) else reply_params.get(i, 0))
                          for i in want)
        attempts = 1 + (self.options.retries if retries is None else retries)
        last: Exception | None = None
        with self._lock:
            for attempt in range(attempts):
                if attempt:
                    self.health.count("retries")
                self._send(pkt)
                if not want:
                    # nobody answers: wait out the packet on the wire so the next one does not collide
                    time.sleep(len(pkt) * self._byte_s)
                    return {}
                try:
                    got = self._collect(want, reply_bytes, len(pkt), reply_params)
                except ChecksumError as e:
                    last = e
                    continue
                if len(got) < len(want):
                    missing = [i for i in want if i not in got]
                    self.health.count("timeouts")
                    last = DeviceTimeout(f"{self.name}: no status from servo(s) {missing} within "
                                         f"{self.options.timeout_s * 1000:.0f} ms on {self.port}")
                    continue
                retry = False
                for p in got.values():
                    err = p.error or 0
                    if err:
                        self._note_error(p.id, err)
                    if self._is_checksum_complaint(err):
                        retry = True
                    elif c.is_command_error(self.protocol, err):
                        self.health.count("device_errors")
                        raise DeviceReportedError(f"{self.name} servo {p.id}", err,
                                                  c.describe_error(self.protocol, err))
                if retry:
                    last = ChecksumError(f"{self.name}: a servo reported our packet corrupted")
                    continue
                return got
        assert last is not None
        raise last

    def _is_checksum_complaint(self, err: int) -> bool:
        if self.protocol == 1:
            return bool(err & c.Error1.CHECKSUM)
        return (err & 0x7F) == c.Error2.CRC

    def _note_error(self, servo_id: int, err: int) -> None:
        s = self.servos.get(servo_id)
        hw = err & ~(c.Error1.ANGLE_LIMIT | c.Error1.RANGE | c.Error1.CHECKSUM | c.Error1.INSTRUCTION) \
            if self.protocol == 1 else err & c.ALERT_BIT
        if s is not None and hw and hw != s.hardware_error:
            self.health.count("device_errors")
            log.warning("%s: servo %d reports %s", self.name, servo_id, c.describe_error(self.protocol, err))
        if s is not None:
            s.hardware_error = hw

    # -- ServoBus --------------------------------------------------------------------------------------------------
    def _ping(self, servo_id: int, *, retries: int | None = None) -> int:
        got = self.transact(servo_id, c.Inst.PING, reply_params=0 if self.protocol == 1 else 3, retries=retries)
        p = got[servo_id]
        if self.protocol == 2:
            if len(p.params) < 3:
                raise ProtocolError(f"{self.name}: ping reply of servo {servo_id} too short")
            return p.params[0] | (p.params[1] << 8)
        # Protocol 1.0 ping carries no model number: read address 0, as the SDK does
        data = self._read_raw_locked(servo_id, 0, 2, retries=retries)
        return data[0] | (data[1] << 8)

    def ping(self, servo_id: int) -> int:
        self._require_open("ping")
        return self._ping(servo_id)

    def scan(self, ids: Sequence[int] = range(0, 253), *, retries: int = 0) -> dict[int, int]:
        """Ping each id once (``retries`` more on a noisy bus)."""
        self._require_open("scan")
        found: dict[int, int] = {}
        for i in ids:
            try:
                found[i] = self._ping(i, retries=retries)
            except DeviceTimeout:
                continue
        return found

    def _require_open(self, action: str) -> None:
        if self._ser is None:
            raise LifecycleError(f"{self.name}: cannot {action}: the port is not open (call open() first)")

    def servo(self, servo_id: int) -> _Servo:
        try:
            return self.servos[servo_id]
        except KeyError:
            raise ConfigError(f"{self.name}: servo {servo_id} is not on this bus", key="ids",
                              allowed=", ".join(map(str, sorted(self.servos))) or "(none found)") from None

    def table(self, servo_id: int) -> ControlTable:
        return self.servo(servo_id).table

    def read_raw(self, servo_id: int, address: int, length: int) -> bytes:
        self._require_open("read")
        return self._read_raw_locked(servo_id, address, length)

    def _read_raw_locked(self, servo_id: int, address: int, length: int, *, retries: int | None = None) -> bytes:
        got = self.transact(servo_id, c.Inst.READ, c.read_params(self.protocol, address, length),
                            reply_params=length, retries=retries)
        data = got[servo_id].params
        if len(data) != length:
            self.health.count("protocol_errors")
            raise ProtocolError(f"{self.name}: servo {servo_id} answered {len(data)} bytes for a {length}-byte read")
        return data

    def _read_item(self, s: _Servo, it: Item) -> int:
        return it.decode(c.bytes_to_int(self._read_raw_locked(s.id, it.address, it.size)))

    def read(self, servo_id: int, item: str) -> int:
        """One item's value (signed where the item is), in its raw unit."""
        self._require_open("read")
        s = self.servo(servo_id)
        return self._read_item(s, s.table.item(item))

    def read_si(self, servo_id: int, item: str) -> float:
        it = self.table(servo_id).item(item)
        return it.to_si(self.read(servo_id, item))

    def check_value(self, servo_id: int, item: str, value: int) -> Item:
        """Raise SafetyLimitError unless ``value`` may be written to ``item`` of this servo now."""
        s = self.servo(servo_id)
        it = s.table.item(item)
        if not it.writable:
            raise SafetyLimitError(f"{self.name}: {it.name} of servo {servo_id} is read-only; nothing sent")
        lo, hi = s.table.bounds(it.name, s.limits)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise SafetyLimitError(f"{self.name}: {it.name} = {value} outside [{lo}, {hi}] for servo {servo_id} "
                                   f"({s.table.model}); nothing sent")
        te = s.table.role("torque_enable")
        if s.table.facts.get("torque_lock_eeprom") and it.area == "EEPROM" and te is not None \
                and s.limits.get("_torque_on", 0):
            raise SafetyLimitError(f"{self.name}: {it.name} is in EEPROM, writable only with torque off "
                                   f"(write torque_enable = 0 to servo {servo_id} first); nothing sent")
        return it

    def write(self, servo_id: int, item: str, value: int) -> None:
        self._require_open("write")
        it = self.check_value(servo_id, item, value)
        s = self.servo(servo_id)
        data = c.int_to_bytes(it.encode(value), it.size)
        want = [servo_id] if s.return_level >= 2 else []
        self.transact(servo_id, c.Inst.WRITE, c.write_params(self.protocol, it.address, data), want=want)
        self._remember(s, it, value)

    def _remember(self, s: _Servo, it: Item, value: int) -> None:
        if it.name in s.limits:
            s.limits[it.name] = value
        if it is s.table.role("torque_enable"):
            s.limits["_torque_on"] = value
        if it is s.table.role("status_return_level"):
            s.return_level = value

    def write_si(self, servo_id: int, item: str, value_si: float) -> None:
        it = self.table(servo_id).item(item)
        self.write(servo_id, item, it.from_si(value_si))

    def _same_item(self, item: str, ids: Iterable[int]) -> Item:
        items = {i: self.table(i).item(item) for i in ids}
        spans = {(it.address, it.size) for it in items.values()}
        if len(spans) != 1:
            raise ConfigError(f"{self.name}: {item!r} sits at different addresses on servos {sorted(items)}; "
                              "use bulk_read/bulk_write")
        return next(iter(items.values()))

    def sync_read(self, item: str, ids: Sequence[int]) -> dict[int, int]:
        """One item of many servos in one transaction (Protocol 2.0 SYNC_READ; under 1.0, where MX firmware has no
        sync read, a BULK_READ of the same item)."""
        self._require_open("sync_read")
        it = self._same_item(item, ids)
        raw = self.sync_read_raw(it.address, it.size, ids)
        return {i: it.decode(c.bytes_to_int(d)) for i, d in raw.items()}

    def sync_read_raw(self, address: int, length: int, ids: Sequence[int]) -> dict[int, bytes]:
        if self.protocol == 1:
            return {i: d for (i, _), d in self.bulk_read_raw([(i, address, length) for i in ids]).items()}
        got = self.transact(c.BROADCAST_ID, c.Inst.SYNC_READ, c.sync_read_params(address, length, ids),
                            want=list(ids), reply_params=length)
        return {i: self._check_len(got[i], length) for i in ids}

    def _check_len(self, p: c.Packet, length: int) -> bytes:
        if len(p.params) != length:
            self.health.count("protocol_errors")
            raise ProtocolError(f"{self.name}: servo {p.id} answered {len(p.params)} bytes, expected {length}")
        return p.params

    def sync_write(self, item: str, values: Mapping[int, int]) -> None:
        self._require_open("sync_write")
        it = self._same_item(item, values)
        for i, v in values.items():
            self.check_value(i, item, v)
        data = {i: c.int_to_bytes(it.encode(v), it.size) for i, v in values.items()}
        self.transact(c.BROADCAST_ID, c.Inst.SYNC_WRITE, c.sync_write_params(self.protocol, it.address, it.size, data))
        for i, v in values.items():
            self._remember(self.servo(i), it, v)

    def bulk_read_raw(self, entries: Sequence[tuple[int, int, int]]) -> dict[tuple[int, int], bytes]:
        """``[(id, address, length)]`` in one BULK_READ → ``{(id, address): data}`` (one entry per id)."""
        ids = [e[0] for e in entries]
        if len(set(ids)) != len(ids):
            raise ConfigError(f"{self.name}: bulk read takes each servo once (got ids {ids})")
        got = self.transact(c.BROADCAST_ID, c.Inst.BULK_READ, c.bulk_read_params(self.protocol, entries),
                            want=ids, reply_params={e[0]: e[2] for e in entries})
        return {(i, a): self._check_len(got[i], n) for i, a, n in entries}

    def bulk_read(self, items: Mapping[int, str]) -> dict[int, int]:
        """A different item per servo in one transaction: ``{id: item}`` → ``{id: value}``."""
        self._require_open("bulk_read")
        its = {i: self.table(i).item(name) for i, name in items.items()}
        raw = self.bulk_read_raw([(i, it.address, it.size) for i, it in its.items()])
        return {i: it.decode(c.bytes_to_int(raw[(i, it.address)])) for i, it in its.items()}

    def bulk_write(self, values: Mapping[int, tuple[str, int]]) -> None:
        """``{id: (item, value)}`` in one BULK_WRITE (Protocol 2.0 only; under 1.0 one WRITE each)."""
        self._require_open("bulk_write")
        its = {i: self.check_value(i, name, v) for i, (name, v) in values.items()}
        if self.protocol == 1:
            for i, (name, v) in values.items():
                self.write(i, name, v)
            return
        entries = [(i, it.address, c.int_to_bytes(it.encode(values[i][1]), it.size)) for i, it in its.items()]
        self.transact(c.BROADCAST_ID, c.Inst.BULK_WRITE, c.bulk_write_params(entries))
        for i, it in its.items():
            self._remember(self.servo(i), it, values[i][1])

    def reboot(self, servo_id: int) -> None:
        """Restart the servo (Protocol 2.0); RAM returns to its initial values, torque off."""
        self._require_open("reboot")
        if self.protocol == 1:
            raise ProtocolError(f"{self.name}: Protocol 1.0 has no REBOOT; power-cycle the servo instead")
        self.transact(servo_id, c.Inst.REBOOT)
        if servo_id in self.servos:
            self.servos[servo_id].limits["_torque_on"] = 0

    def factory_reset(self, servo_id: int, option: int = c.RESET_EXCEPT_ID_BAUD) -> None:
        """Reset the control table to factory values. Under 2.0 ``option`` keeps the id (0x01) or id and baud (0x02,
        the default here so the servo stays reachable); 0xFF resets everything. Under 1.0 the whole table resets
        (id 1, 57600 baud): the servo may vanish from this bus."""
        self._require_open("factory_reset")
        params = b"" if self.protocol == 1 else bytes((option,))
        self.transact(servo_id, c.Inst.FACTORY_RESET, params)
        s = self.servos.get(servo_id)
        if s is not None:
            time.sleep(0.05)
            try:
                self._refresh_limits(s)
                s.limits["_torque_on"] = 0
            except DeviceTimeout:
                del self.servos[servo_id]

    # -- frames --------------------------------------------------------------------------------------------------
    def read_state(self, ids: Sequence[int] | None = None) -> ServoState:
        """Present position, velocity and load of ``ids`` (default all) in one sync read, as a ServoState."""
        self.require_running("read_state")
        ids = list(ids if ids is not None else sorted(self.servos))
        tables = {self.servos[i].table.key for i in ids}
        if len(tables) != 1:
            raise ConfigError(f"{self.name}: state reads need one model per call (got {sorted(tables)})")
        t = self.servos[ids[0]].table
        first, last = (t.item(r) for r in _STATE_SPAN[self.protocol])
        start, end = first.address, last.address + last.size
        raw = self.sync_read_raw(start, end - start, ids)
        load_item = t.role("present_load") or t.item("present_current")
        vals: dict[str, list[int]] = {"present_position": [], "present_velocity": [], "present_load": [],
                                      "realtime_tick": []}
        for i in ids:
            d = raw[i]
            for key, it in (("present_position", t.item("present_position")),
                            ("present_velocity", t.item("present_velocity")),
                            ("present_load", load_item), ("realtime_tick", t.item("realtime_tick"))):
                off = it.address - start
                vals[key].append(it.decode(c.bytes_to_int(d[off:off + it.size])))
        pos = np.array(vals["present_position"], dtype=np.float64)
        vel = np.array(vals["present_velocity"], dtype=np.float64)
        load = np.array(vals["present_load"], dtype=np.float64)
        position_rad = (pos - t.center) * t.position_scale_rad
        velocity_rad_s = vel * t.item("present_velocity").si_scale
        if load_item.si_unit == "A":  # X series: current → torque through the stall torque constant
            current_a = load * load_item.si_scale
            kt = t.stall_torque_nm / float(t.facts["stall_current_a"])
            effort = current_a * kt
            frac = effort / t.stall_torque_nm
        else:
            frac = load * load_item.si_scale
            effort = frac * t.stall_torque_nm
        self._seq += 1
        self.health.count("frames")
        return ServoState(device_time_s=self._device_time_s(vals["realtime_tick"][0]), seq=self._seq,
                          ids=tuple(ids), position_rad=position_rad, velocity_rad_s=velocity_rad_s,
                          load_fraction=frac, effort_nm=effort,
                          raw={k: np.array(v, dtype=np.int64) for k, v in vals.items()})

    def _device_time_s(self, tick_ms: int) -> float:
        """Unwrap the servo's Realtime Tick (ms, wraps at 32767): device time, not host time."""
        if self._tick_last is not None and tick_ms < self._tick_last:
            self._tick_base_ms += 32768
        self._tick_last = tick_ms
        return (self._tick_base_ms + tick_ms) / 1000.0

    def read_frame(self, timeout_s: float = 1.0) -> ServoState:
        """One state frame (a fresh sync read), paced at ``stream_rate_hz``."""
        self.require_running("read_frame")
        if self.options.stream_rate_hz > 0:
            now = time.monotonic()
            wait = self._next_frame_s - now
            if wait > timeout_s:
                raise DeviceTimeout(f"{self.name}: next frame due in {wait:.3f} s, after the {timeout_s} s timeout")
            if wait > 0:
                time.sleep(wait)
            self._next_frame_s = max(now, self._next_frame_s) + 1.0 / self.options.stream_rate_hz
        return self.read_state()

    # -- SI goals ------------------------------------------------------------------------------------------------
    def position_raw(self, servo_id: int, position_rad: float) -> int:
        t = self.table(servo_id)
        return int(round(position_rad / t.position_scale_rad)) + t.center

    def set_goal_position_rad(self, servo_id: int, position_rad: float) -> None:
        self.write(servo_id, "goal_position", self.position_raw(servo_id, position_rad))

    def set_profile_velocity_rad_s(self, servo_id: int, velocity_rad_s: float) -> None:
        """The speed the servo moves to its goal at (0 = as fast as it can)."""
        t = self.table(servo_id)
        it = t.item("velocity_profile")
        raw = int(round(abs(velocity_rad_s) / it.si_scale))
        if velocity_rad_s != 0 and raw == 0:
            raw = 1  # 0 would mean "no limit"
        self.write(servo_id, it.name, raw)

    def set_torque_limit_fraction(self, servo_id: int, fraction: float) -> None:
        """Bound the torque (1.0: Torque Limit; MX 2.0: Goal PWM; X series: Goal Current) as a fraction of its max."""
        s = self.servo(servo_id)
        it = s.table.item("torque_limit")
        top = s.limits.get(s.table.roles.get("max_torque", ""), it.max if isinstance(it.max, int) else 1023)
        if not 0.0 <= fraction <= 1.0:
            raise SafetyLimitError(f"{self.name}: torque limit fraction {fraction} outside [0, 1]; nothing sent")
        self.write(servo_id, it.name, int(round(fraction * int(top))))

    def torque(self, servo_id: int, on: bool) -> None:
        self.write(servo_id, "torque_enable", 1 if on else 0)


# --- a jaw gripper on one servo ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DynamixelGripperOptions(DynamixelOptions):
    jaw_id: int = 1
    open_position_rad: float = 0.0  # servo angle (rad from the encoder centre) where the jaws are fully open
    closed_position_rad: float = -1.2  # ... and where they touch
    max_opening_m: float = 0.08  # jaw opening at open_position_rad
    max_velocity_m_s: float = 0.05
    effort_lever_m: float = 0.02  # torque → grip force: F = τ / lever
    max_effort_n: float = 60.0

    def validate(self) -> None:
        super().validate()
        if self.open_position_rad == self.closed_position_rad:
            raise ValueError("open_position_rad and closed_position_rad must differ")
        if self.max_opening_m <= 0 or self.effort_lever_m <= 0:
            raise ValueError("max_opening_m and effort_lever_m must be > 0")


@register_device
class DynamixelGripper(Gripper[DynamixelGripperOptions]):
    """A parallel-jaw gripper driven by one Dynamixel in position mode; opening is linear in the servo angle."""

    type_name = "dynamixel-gripper"
    Options = DynamixelGripperOptions
    port_help = DynamixelBus.port_help

    def __init__(self, port: str, options: DynamixelGripperOptions | None = None, *, name: str = "") -> None:
        super().__init__(port, options, name=name)
        o = self.options
        bus_opts = DynamixelOptions(protocol=o.protocol, baud=o.baud, ids=(o.jaw_id,), model=o.model,
                                    retries=o.retries, timeout_s=o.timeout_s, stream_rate_hz=o.stream_rate_hz,
                                    return_delay_s=o.return_delay_s)
        self.bus = DynamixelBus(port, bus_opts, name=f"{self.name}.bus")
        self.health = self.bus.health
        self._m_per_rad = o.max_opening_m / (o.open_position_rad - o.closed_position_rad)

    @property
    def limits(self) -> GripperLimits:
        o = self.options
        return GripperLimits(0.0, o.max_opening_m, o.max_velocity_m_s, o.max_effort_n)

    def _do_open(self) -> None:
        self.bus.open()

    def _do_configure(self) -> None:
        self.bus.configure()

    def _do_start(self) -> None:
        self.bus.start()
        self.bus.torque(self.options.jaw_id, True)

    def _do_stop(self) -> None:
        try:
            self.stop_motion()
        finally:
            self.bus.stop()

    def _do_close(self) -> None:
        self.bus.close()

    def info(self) -> DeviceInfo:
        i = self.bus.info()
        return DeviceInfo(type=self.type_name, port=self.port, model=i.model, extra=i.extra)

    def _angle(self, opening_m: float) -> float:
        return self.options.closed_position_rad + opening_m / self._m_per_rad

    def command_position(self, position_m: float) -> None:
        self.check_position(position_m)
        self.bus.set_goal_position_rad(self.options.jaw_id, self._angle(position_m))

    def command_velocity(self, velocity_m_s: float) -> None:
        self.check_velocity(velocity_m_s)
        jid = self.options.jaw_id
        if velocity_m_s == 0:
            self.stop_motion()
            return
        self.bus.set_profile_velocity_rad_s(jid, abs(velocity_m_s / self._m_per_rad))
        target = self.limits.max_position_m if velocity_m_s > 0 else self.limits.min_position_m
        self.bus.set_goal_position_rad(jid, self._angle(target))

    def set_effort_limit(self, effort_n: float) -> None:
        """Cap the servo's torque (Torque Limit / Goal PWM / Goal Current) at ``effort_n`` of grip force for every
        following move; nothing moves."""
        self.check_effort(effort_n)
        torque_nm = effort_n * self.options.effort_lever_m
        frac = min(1.0, torque_nm / self.bus.table(self.options.jaw_id).stall_torque_nm)
        self.bus.set_torque_limit_fraction(self.options.jaw_id, frac)

    def command_effort(self, effort_n: float) -> None:
        """Close with at most ``effort_n``: the torque cap, then a goal at fully closed (the servo stalls on the
        item at the cap)."""
        self.set_effort_limit(effort_n)
        self.bus.set_goal_position_rad(self.options.jaw_id, self._angle(0.0))

    def stop_motion(self) -> None:
        jid = self.options.jaw_id
        present = self.bus.read(jid, "present_position")
        lo, hi = self.bus.table(jid).bounds("goal_position", self.bus.servo(jid).limits)
        present = max(lo if lo is not None else present, min(hi if hi is not None else present, present))
        self.bus.write(jid, "goal_position", present)

    def read_frame(self, timeout_s: float = 1.0) -> GripperState:
        st = self.bus.read_frame(timeout_s)
        angle, rate, effort = float(st.position_rad[0]), float(st.velocity_rad_s[0]), float(st.effort_nm[0])
        return GripperState(device_time_s=st.device_time_s, seq=st.seq,
                            position_m=(angle - self.options.closed_position_rad) * self._m_per_rad,
                            velocity_m_s=rate * self._m_per_rad,
                            effort_n=abs(effort) / self.options.effort_lever_m,
                            extra={"load_fraction": float(st.load_fraction[0])})
