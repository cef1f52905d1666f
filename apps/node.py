"""DeviceNode: serves one configured driver on the bus.

It runs the driver's lifecycle, publishes every frame as the family's messages (touchstack.apps.mapping), executes
commands arriving on ``.../cmd/<name>``, publishes health as diagnostic_msgs/DiagnosticArray on ``.../health``, holds a
liveliness token on ``touchstack/<rig>/<device>`` and answers ``.../info`` with device info, streams, commands,
health and the message definitions of every type it uses.

A driver that delivers a second kind of frame exposes it as an attribute holding another family's interface (the
Teensy gripper's ``gripper.tactile`` is a TactileArray); the node serves such companions on the same device's keys,
with their own streams and commands, one read thread each. Their lifecycle follows the device's.

Bad input from a device never stops the node: timeouts and protocol errors are counted (by the driver) and reading
goes on; a disconnect closes the driver and reopens it with back-off, counted in ``reconnects``.
Commands run on one worker thread, one at a time, concurrently with the read loop; drivers' command methods must be
callable while another thread waits in ``read_frame`` (the drivers' own readers make that so).
"""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import socket
import threading
from dataclasses import asdict
from typing import Any

import zenoh

from touchstack.drivers.base import Device, State
from touchstack.drivers.errors import DeviceTimeout, DisconnectedError, LifecycleError, TouchstackError
from touchstack.drivers.interfaces import Streaming

from . import bus, messages
from .mapping import DIAGNOSTICS, MAPPINGS, CommandSpec, Context, FamilyMapping, StreamSpec, mapping_for

log = logging.getLogger(__name__)

#: diagnostic_msgs/DiagnosticStatus levels
OK, WARN, ERROR, STALE = 0, 1, 2, 3


class DeviceNode:
    def __init__(self, session: zenoh.Session, rig: str, name: str, device: Device[Any], *,
                 health_period_s: float = 1.0, read_timeout_s: float = 0.5, reconnect_delay_s: float = 0.5,
                 max_reconnect_delay_s: float = 5.0) -> None:
        self.session = session
        self.rig = rig
        self.name = name
        self.device = device
        self.mapping = mapping_for(device)
        self.family: str = getattr(device, "family")
        #: (streaming interface, its family mapping): the device first, then its companions
        self.sources: list[tuple[Any, FamilyMapping]] = [(device, self.mapping)] + [
            (c, mapping_for(c)) for c in companions(device)]
        self.health_period_s = health_period_s
        self.read_timeout_s = read_timeout_s
        self.reconnect_delay_s = reconnect_delay_s
        self.max_reconnect_delay_s = max_reconnect_delay_s
        self.key = bus.device_key(rig, name)
        self.counters = {"published": 0, "reconnects": 0, "read_errors": 0, "node_errors": 0, "commands": 0,
                         "command_errors": 0}
        self.last_error = ""
        self.last_device_time_s = float("nan")
        self._stop = threading.Event()
        self._commands: queue.Queue[tuple[str, Any] | None] = queue.Queue()
        self._count_lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._entities: list[Any] = []
        self._publishers: dict[str, bus.StreamPublisher] = {}
        self._health: bus.StreamPublisher | None = None
        self._command_specs: dict[str, tuple[CommandSpec, Any]] = {}
        for src, mp in self.sources:
            for c in mp.commands:
                self._command_specs.setdefault(c.name, (c, src))
        self._reconnect_lock = threading.Lock()
        self._generation = 0
        self._ctx = Context(device=name)
        self._description: dict[str, Any] = {}
        self._last_health: dict[str, int] = {}

    # -- lifecycle -------------------------------------------------------------------------------------------------
    def start(self) -> None:
        """Open, configure and start the driver, then declare everything on the bus and start serving. On failure
        nothing stays declared and the driver is closed."""
        self._bring_up()
        try:
            self._declare_and_run()
        except BaseException:
            self.stop()
            raise

    def _declare_and_run(self) -> None:
        for spec in self.stream_specs():
            if spec.name in self._publishers or spec.name in ("health", "info", "cmd"):
                raise TypeError(f"{self.device.type_name}: stream name {spec.name!r} used twice or reserved")
            self._publishers[spec.name] = bus.StreamPublisher(
                self.session, bus.stream_key(self.rig, self.name, spec.name), spec.typename)
        self._health = bus.StreamPublisher(self.session, bus.stream_key(self.rig, self.name, "health"), DIAGNOSTICS)
        cmd_keys = f"{self.key}/cmd/*"
        self._entities += [
            self.session.declare_subscriber(cmd_keys, lambda s: self._commands.put(("put", s))),
            self.session.declare_queryable(cmd_keys, lambda q: self._commands.put(("query", q))),
            self.session.declare_queryable(bus.info_key(self.rig, self.name), self._answer_info),
            self.session.liveliness().declare_token(self.key),
        ]
        loops: list[tuple[Any, str]] = [((lambda s=src, mp=mp: self._read_loop(s, mp)), f"read-{src.name}")
                                        for src, mp in self.sources]
        loops += [(self._command_loop, "cmd"), (self._health_loop, "health")]
        for target, tname in loops:
            t = threading.Thread(target=target, name=f"{self.name}-{tname}", daemon=True)
            t.start()
            self._threads.append(t)

    def stop(self) -> None:
        """Stop serving, undeclare everything, leave the device stopped and closed."""
        self._stop.set()
        self._commands.put(None)
        for t in self._threads:
            t.join(timeout=self.read_timeout_s + 2.0)
        for e in reversed(self._entities):
            try:
                e.undeclare()
            except zenoh.ZError:
                pass
        for p in [*self._publishers.values(), *([self._health] if self._health else [])]:
            try:
                p.undeclare()
            except zenoh.ZError:
                pass
        self._publishers.clear()
        self._health = None
        self._entities.clear()
        self._threads.clear()
        self.device.close()

    def __enter__(self) -> DeviceNode:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _bring_up(self) -> None:
        self.device.close()
        self.device.open()
        try:
            self.device.configure()
            self.device.start()
        except BaseException:
            self.device.close()
            raise
        info = self.device.info()
        self._ctx = Context(device=self.name, serial=info.serial)
        self._description = {}
        for src, mp in self.sources:
            self._description.update(mp.describe(src, self.name))

    # -- streaming -------------------------------------------------------------------------------------------------
    def _read_loop(self, source: Any, mapping: FamilyMapping) -> None:
        delay = self.reconnect_delay_s
        while not self._stop.is_set():
            generation = self._generation
            try:
                frame = source.read_frame(timeout_s=self.read_timeout_s)
            except DeviceTimeout:
                continue
            except DisconnectedError as e:
                self._note(f"disconnected: {e}")
                ok = self._reconnect(delay, generation)
                delay = self.reconnect_delay_s if ok else min(delay * 2, self.max_reconnect_delay_s)
                continue
            except LifecycleError:  # another read loop is reconnecting the device
                self._stop.wait(self.reconnect_delay_s)
                continue
            except TouchstackError as e:  # protocol/CRC/device errors: counted by the driver, reading goes on
                self._count("read_errors")
                self._note(f"{type(e).__name__}: {e}")
                continue
            try:
                self.publish_frame(frame, mapping)
            except Exception as e:  # a conversion bug must not stop the stream; it is counted and reported
                self._count("node_errors")
                self._note(f"cannot publish frame: {type(e).__name__}: {e}")
                log.exception("%s: cannot publish frame", self.name)

    def publish_frame(self, frame: Any, mapping: FamilyMapping | None = None) -> None:
        self.last_device_time_s = frame.device_time_s
        for stream, typename, msg in (mapping or self.mapping).convert(frame, self._ctx):
            pub = self._publishers[stream]
            # the attachment's device time is the message's own stamp (pressure channels sample at their own times)
            header = getattr(msg, "header", None)
            t = messages.time_s(header.stamp) if header is not None else frame.device_time_s
            pub.put(messages.encode(msg, typename), t)
            self._count("published")

    def _reconnect(self, delay_s: float, generation: int) -> bool:
        """Close and reopen the device, once per disconnect however many read loops saw it."""
        if self._stop.wait(delay_s):
            return False
        with self._reconnect_lock:
            if generation != self._generation:
                return True  # another loop already brought it back
            try:
                self._bring_up()
            except TouchstackError as e:
                self._note(f"reconnect failed: {e}")
                return False
            self._generation += 1
            self._count("reconnects")
            return True

    def _count(self, name: str) -> None:
        with self._count_lock:
            self.counters[name] += 1

    def _note(self, text: str) -> None:
        self.last_error = text
        log.warning("%s: %s", self.name, text)

    # -- commands --------------------------------------------------------------------------------------------------
    def _command_loop(self) -> None:
        while True:
            item = self._commands.get()
            if item is None or self._stop.is_set():
                return
            kind, obj = item
            name = str(obj.key_expr).rsplit("/", 1)[-1]
            try:
                reply = self.execute(name, obj.payload.to_bytes() if obj.payload is not None else b"",
                                     bus.typename_of(obj.encoding))
            except Exception as e:  # every failure goes back to the caller, none stops the node
                self._count("command_errors")
                text = f"{self.key}/cmd/{name}: {type(e).__name__}: {e}"
                self._note(text)
                if kind == "query":
                    obj.reply_err(text)
                    obj.drop()
                continue
            if kind == "query":
                obj.reply(obj.key_expr, reply)
                obj.drop()

    def execute(self, name: str, payload: bytes, typename: str | None = None) -> str:
        """Decode and run one command; returns the reply text, raises on an unknown command, bad payload, or the
        driver's refusal (e.g. SafetyLimitError)."""
        found = self._command_specs.get(name)
        if found is None:
            raise KeyError(f"unknown command {name!r}; {self.device.type_name} accepts: "
                           f"{', '.join(self._command_specs) or 'no commands'}")
        spec, target = found
        if typename is not None and typename != spec.typename:
            raise TypeError(f"payload type {typename} does not match {spec.typename}")
        msg = messages.decode(payload or messages.encode(messages.make(spec.typename), spec.typename), spec.typename)
        self.device.require_running(f"execute {name}")
        self._count("commands")
        return spec.run(target, msg)

    # -- info and health -------------------------------------------------------------------------------------------
    def describe(self) -> dict[str, Any]:
        info = asdict(self.device.info())
        streams = [{"name": s.name, "key": bus.stream_key(self.rig, self.name, s.name), "type": s.typename,
                    "doc": s.doc} for s in self.stream_specs()]
        streams.append({"name": "health", "key": bus.stream_key(self.rig, self.name, "health"), "type": DIAGNOSTICS,
                        "doc": f"driver and node counters, every {self.health_period_s:g} s"})
        commands = [{"name": c.name, "key": bus.cmd_key(self.rig, self.name, c.name), "type": c.typename,
                     "doc": c.doc} for c, _ in self._command_specs.values()]
        types = sorted({s["type"] for s in streams} | {c["type"] for c in commands})
        return {
            "rig": self.rig, "device": self.name, "type": self.device.type_name, "family": self.family,
            "port": self.device.port, "state": self.device.state.value, "info": info,
            "node": {"zid": str(self.session.zid()), "host": socket.gethostname(), "pid": os.getpid()},
            "streams": streams, "commands": commands, "health": self.health(),
            "last_device_time_s": self.last_device_time_s, "last_error": self.last_error,
            "message_definitions": {t: messages.message_definition(t) for t in types},
            **self._description,
        }

    def stream_specs(self) -> list[StreamSpec]:
        return [spec for src, mp in self.sources for spec in mp.streams(src, self.name)]

    def _answer_info(self, query: zenoh.Query) -> None:
        try:
            body = json.dumps(_json_safe(self.describe()), default=str, allow_nan=False)
            query.reply(bus.info_key(self.rig, self.name), body, encoding=zenoh.Encoding.APPLICATION_JSON)
        except Exception as e:  # never let a query kill the callback thread
            query.reply_err(f"{self.key}: cannot describe: {e}")

    def health(self) -> dict[str, int]:
        with self._count_lock:
            return {**self.device.health.snapshot(), **self.counters}

    #: counters whose growth since the previous health message makes it a warning
    WARN_ON = ("drops", "protocol_errors", "timeouts", "device_errors", "read_errors", "node_errors",
               "command_errors", "reconnects")

    def health_message(self) -> Any:
        """OK while running with no new errors since the previous health message, WARN when some counter in
        :attr:`WARN_ON` grew, ERROR when the driver is not running (e.g. during a reconnect)."""
        h = self.health()
        before, self._last_health = self._last_health, h
        running = self.device.state is State.RUNNING
        grew = any(h[k] > before.get(k, 0) for k in self.WARN_ON if k in h)
        level = ERROR if not running else (WARN if grew else OK)
        status = messages.make(
            "diagnostic_msgs/msg/DiagnosticStatus", level=level, name=self.key, hardware_id=self.device.port,
            message=self.last_error or self.device.state.value,
            values=[messages.make("diagnostic_msgs/msg/KeyValue", key=k, value=str(v)) for k, v in h.items()])
        return messages.make(DIAGNOSTICS, header=messages.header(self.last_device_time_s, self.name), status=[status])

    def _health_loop(self) -> None:
        while not self._stop.wait(self.health_period_s):
            try:
                t = self.last_device_time_s if math.isfinite(self.last_device_time_s) else 0.0
                if self._health is not None:
                    self._health.put(messages.encode(self.health_message(), DIAGNOSTICS), t)
            except Exception:
                log.exception("%s: cannot publish health", self.name)


def companions(device: Device[Any]) -> list[Streaming[Any, Any]]:
    """The other families' interfaces a driver declares (``Device.companions``, e.g. ``gripper.tactile``); a driver
    merely holding another driver (a gripper on a servo bus) does not publish it."""
    return [c for c in device.companions() if isinstance(c, Streaming) and getattr(c, "family", "") in MAPPINGS]


def _json_safe(value: Any) -> Any:
    """NaN and infinities become null: strict JSON, readable by any client (NaN is Python's extension)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value
