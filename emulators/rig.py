"""The emulated rig: one pybullet world on a simulation clock, the device emulators attached to it, each served on a
real OS channel (pty, TCP socket, python-can bus, I2C/SPI transaction link), with a wire model and fault injection.

Threads. One physics thread (or the caller, in manual mode) runs every emulator callback, in device order, at step
boundaries: at the boundary ``t`` it applies queued fault commands, takes what the I/O threads queued (stamped ``t``),
delivers the bytes whose wire time has passed (``on_bytes``, ``on_can``, ``on_transaction``), steps the world, calls
``step(t + dt)`` and releases host-bound bytes whose wire time has passed. I/O threads only move bytes. So the same
seed and the same host input at the same simulation times give bit-identical device output, at any clock speed.

Clock. ``speed=1.0`` is real time, ``speed=X`` X times real time, ``speed=None`` as fast as possible. By default the
sim never waits for a host: a request is taken at the step after it arrived and answered after its wire time in
simulation time, so even in fast mode a reply comes back within a few steps' worth of wall time. What a faster clock changes is
how much simulation time passes while a host is busy elsewhere (a host that sleeps 10 ms of wall time at 20x misses
200 ms of a stream); hosts must take time from device timestamps, which is what touchstack drivers do. In manual mode
(``manual=True``) nothing runs until the caller calls :meth:`Rig.advance`: lockstep for tests. Host-paced
(``max_lead_s``): the sim runs at most that far past the last host input, then waits for the next one.

    with Rig("teensy-gripper", seed=3, speed=None) as rig:   # a built-in rig, a TOML path or a dict
        port = rig.port("gripper")          # e.g. /tmp/touchstack-teensy-gripper-1234/gripper
        rig.faults.drop("gripper", probability=0.1, count=5)
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, TypeVar

from touchstack.drivers import txlink_codec as tc
from touchstack.drivers.errors import ConfigError

from .channels import CanEndpoint, Endpoint, IoLoop, PtyEndpoint, TcpEndpoint, TxLinkEndpoint
from .device import (CanChannel, DeviceEmulator, EmulatorContext, StreamChannel, TransactionChannel,
                     TransactionNack)
from .faults import DIRECTIONS, KINDS, ByteFault, DelayFault, DeviceFaults, Drift, FaultCommand
from .registry import emulator_class
from .rigfile import RigSpec, load_rig
from .stage import Stage
from .wire import CanWire, StreamWire
from .world import World

log = logging.getLogger(__name__)
FAST_SWITCH_INTERVAL_S = 0.0002  # CPython's GIL switch interval while a rig runs as fast as it can (see Rig._run)
T = TypeVar("T")


class _FastSwitchInterval:
    """The short switch interval holds while any rig of this process runs as fast as it can; the interval from
    before the first comes back after the last."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._running = 0
        self._saved_s = sys.getswitchinterval()

    def enter(self) -> None:
        with self._lock:
            if self._running == 0:
                self._saved_s = sys.getswitchinterval()
                sys.setswitchinterval(min(self._saved_s, FAST_SWITCH_INTERVAL_S))
            self._running += 1

    def exit(self) -> None:
        with self._lock:
            self._running -= 1
            if self._running == 0:
                sys.setswitchinterval(self._saved_s)


_FAST_SWITCH = _FastSwitchInterval()


@dataclass
class TraceEvent:
    t_s: float
    direction: str  # "to_host" (released to the OS) or "to_device" (delivered to the emulator)
    data: bytes


class _SlotLink:
    """What an emulator answers through (``ctx.link``)."""

    def __init__(self, slot: "DeviceSlot") -> None:
        self._slot = slot

    def write(self, data: bytes) -> None:
        self._slot.device_wrote(bytes(data))

    def send_can(self, arbitration_id: int, data: bytes, is_extended_id: bool = False) -> None:
        self._slot.device_sent_can(arbitration_id, bytes(data), is_extended_id)


@dataclass
class DeviceSlot:
    """One device in a running rig: its emulator, channel, wire model and faults."""

    name: str
    rig: "Rig"
    emulator: DeviceEmulator
    channel: StreamChannel | CanChannel | TransactionChannel
    faults: DeviceFaults
    endpoint: Endpoint
    stream_wire: StreamWire | None = None
    can_wire: CanWire | None = None
    trace: list[TraceEvent] | None = None
    _can_in: list[tuple[float, int, int, bytes, bool]] = field(default_factory=list)  # (due, seq, id, data, ext)
    _replies: deque[tuple[float, int, bytes]] = field(default_factory=deque)  # (release, conn, reply bytes)
    _can_seq: int = 0

    _event_s: float | None = None  # set while an emulator handles host input: the time that input arrived

    @property
    def now_s(self) -> float:
        """What the emulator's writes are scheduled from: the arrival time of the input it is answering (inside
        on_bytes/on_can), else the step boundary. So a reply that fits in the rest of the step leaves at this
        boundary, and a transaction takes its wire time, not whole steps."""
        return self._event_s if self._event_s is not None else self.rig.world.time_s

    # -- emulator → host ------------------------------------------------------------------------------------
    def device_wrote(self, data: bytes) -> None:
        if self.stream_wire is None:
            raise TypeError(f"{self.name}: link.write() needs a StreamChannel; this device declared {self.channel}")
        if self.faults.silent:
            self.faults.counts.stalled_discarded += len(data)
            return
        t = self.now_s
        self.stream_wire.device_sent(data, t, self.faults.extra_delay_s("to_host", t))

    def device_sent_can(self, arbitration_id: int, data: bytes, extended: bool) -> None:
        if self.can_wire is None:
            raise TypeError(f"{self.name}: link.send_can() needs a CanChannel; this device declared {self.channel}")
        if len(data) > 8:
            raise ValueError(f"{self.name}: a classic CAN frame carries at most 8 bytes, got {len(data)}")
        if self.faults.silent:
            self.faults.counts.stalled_discarded += 1
            return
        t = self.now_s
        self.can_wire.device_sent(arbitration_id, data, extended, t, self.faults.extra_delay_s("to_host", t))

    # -- step boundary --------------------------------------------------------------------------------------
    def before_step(self, t: float) -> None:
        self.faults.update(t)
        inbound = self.endpoint.inbound
        f = self.faults
        if self.stream_wire is not None:
            while inbound:
                data = inbound.popleft()
                if f.silent:
                    f.counts.stalled_discarded += len(data)
                    continue
                data = f.filter_bytes(data, "to_device")
                self.stream_wire.host_sent(data, t, f.extra_delay_s("to_device", t))
            due, arrived_s = self.stream_wire.due_to_device_at(t)
            if due and not f.silent:
                if self.trace is not None:
                    self.trace.append(TraceEvent(arrived_s, "to_device", due))
                self._event_s = arrived_s
                try:
                    self.emulator.on_bytes(due, arrived_s)
                finally:
                    self._event_s = None
            self._release_stream(t)
        elif self.can_wire is not None:
            while inbound:
                aid, data, ext = inbound.popleft()
                if f.silent:
                    f.counts.stalled_discarded += 1
                    continue
                kept = f.filter_frame(data, "to_device")
                if kept is None:
                    continue
                arrive_s = self.can_wire.host_sent_at(t, len(kept), ext) + f.extra_delay_s("to_device", t)
                self._can_seq += 1
                self._can_in.append((arrive_s, self._can_seq, aid, kept, ext))
            if self._can_in:
                self._can_in.sort()
                while self._can_in and self._can_in[0][0] <= t + 1e-12:
                    arrived_s, _, aid, data, ext = self._can_in.pop(0)
                    arrived_s = min(arrived_s, t)
                    if self.trace is not None:
                        self.trace.append(TraceEvent(arrived_s, "to_device", aid.to_bytes(4, "big") + data))
                    self._event_s = arrived_s
                    try:
                        self.emulator.on_can(aid, data, arrived_s)
                    finally:
                        self._event_s = None
            self._release_can(t)
        else:
            while inbound:
                conn, req = inbound.popleft()
                self._transaction(conn, req, t)
            self._release_replies(t)

    def after_step(self, t: float) -> None:
        f = self.faults
        if not f.silent:
            self.emulator.step(t)
        if self.stream_wire is not None:
            self._release_stream(t)
        elif self.can_wire is not None:
            self._release_can(t)
        else:
            self._release_replies(t)

    def _release_stream(self, t: float) -> None:
        assert self.stream_wire is not None
        out = self.stream_wire.due_to_host(t)
        if out:
            out = self.faults.filter_bytes(out, "to_host")
            if out:
                if self.trace is not None:
                    self.trace.append(TraceEvent(t, "to_host", out))
                self.endpoint.send(out)

    def _release_can(self, t: float) -> None:
        assert self.can_wire is not None
        for aid, data, ext in self.can_wire.due_to_host(t):
            kept = self.faults.filter_frame(data, "to_host")
            if kept is None:
                continue
            if self.trace is not None:
                self.trace.append(TraceEvent(t, "to_host", aid.to_bytes(4, "big") + kept))
            self.endpoint.send((aid, kept, ext))

    # -- transactions ---------------------------------------------------------------------------------------
    def _transaction(self, conn: int, req: tc.Request, t: float) -> None:
        f = self.faults
        if f.silent:
            f.counts.stalled_discarded += 1
            return
        write = f.filter_frame(req.write, "to_device")
        if write is None:
            return  # the request was lost on the bus: the host times out
        ch = self.channel
        assert isinstance(ch, TransactionChannel)
        want = tc.OP_I2C if ch.protocol == "i2c" else tc.OP_SPI
        if req.op != want:
            reply = tc.Reply(tc.BAD_REQUEST, req.seq, f"{self.name} is an {ch.protocol.upper()} device".encode())
        elif req.op == tc.OP_I2C and ch.address is not None and req.addr != ch.address:
            reply = tc.Reply(tc.NACK, req.seq)
        else:
            try:
                if req.op == tc.OP_I2C:
                    data = self.emulator.on_i2c(req.addr, write, req.read_len, t)
                else:
                    data = self.emulator.on_spi(write, req.addr, t)
                data = bytes(data)[:req.read_len].ljust(req.read_len, b"\xff")
                reply = tc.Reply(tc.OK, req.seq, data)
            except TransactionNack:
                reply = tc.Reply(tc.NACK, req.seq)
            except Exception as e:  # an emulator bug answers an error; it never takes the rig down
                log.exception("%s: on_transaction failed", self.name)
                reply = tc.Reply(tc.ERROR, req.seq, f"{type(e).__name__}: {e}".encode()[:1000])
        if self.trace is not None:
            self.trace.append(TraceEvent(t, "to_device", req.encode()))
        if reply.data:
            kept = f.filter_frame(reply.data, "to_host")
            if kept is None:
                return
            reply = tc.Reply(reply.status, reply.seq, kept)
        elif f.filter_frame(b"", "to_host") is None:
            return
        release = t + req.bit_count() / ch.bit_rate_hz + f.extra_delay_s("to_host", t)
        self._replies.append((release, conn, reply.encode()))

    def _release_replies(self, t: float) -> None:
        while self._replies and self._replies[0][0] <= t + 1e-12:
            _, conn, payload = self._replies.popleft()
            if self.trace is not None:
                self.trace.append(TraceEvent(t, "to_host", payload))
            self.endpoint.send((conn, payload))

    # -- faults ---------------------------------------------------------------------------------------------
    def unplug(self) -> None:
        if self.faults.unplugged:
            return
        self.faults.unplugged = True
        self.endpoint.close()
        self._reset_wire()
        self.emulator.unplugged()

    def replug(self) -> None:
        if not self.faults.unplugged:
            return
        self._reset_wire()
        self.endpoint.inbound.clear()
        self.endpoint.open()
        self.faults.unplugged = False
        self.emulator.start()  # powered up again

    def _reset_wire(self) -> None:
        if self.stream_wire is not None:
            self.stream_wire.reset()
        if self.can_wire is not None:
            self.can_wire.reset()
        self._can_in.clear()
        self._replies.clear()

    def status(self) -> dict[str, Any]:
        return {"port": self.endpoint.port, "emulator": type(self.emulator).__name__,
                "overrun_bytes": self.endpoint.overrun, "connections": self.endpoint.clients,
                **self.faults.describe()}


def _build_scene(world: World, scene: dict[str, Any]) -> Any:
    """The physics engineer's ``scene.build_scene(world, scene)``; an empty world while that does not exist."""
    try:
        mod = importlib.import_module("touchstack.emulators.scene")
    except ModuleNotFoundError as e:
        if e.name != "touchstack.emulators.scene":
            raise
        mod = None
    build = getattr(mod, "build_scene", None)
    if build is None:
        if scene:
            log.warning("rig has a [scene] but touchstack.emulators.scene.build_scene is not available; "
                        "running with an empty world")
        return None
    return build(world, scene)


class FaultControl:
    """Fault injection on a running rig. Each call takes effect at the next step boundary (it returns once it
    has), so the effect lands at a well-defined simulation time."""

    def __init__(self, rig: "Rig") -> None:
        self._rig = rig

    def _send(self, device: str, fault: str, **params: Any) -> dict[str, Any]:
        return self._rig.command(FaultCommand(device, fault, params))

    def drop(self, device: str, probability: float = 1.0, count: int | None = None,
             direction: str = "to_host") -> dict[str, Any]:
        """Drop bytes (stream), frames (CAN) or transactions (I2C/SPI) with ``probability``, at most ``count``."""
        return self._send(device, "drop", probability=probability, count=count, direction=direction)

    def corrupt(self, device: str, probability: float = 1.0, count: int | None = None,
                direction: str = "to_host") -> dict[str, Any]:
        """Flip one random bit in hit bytes (stream) or in a hit frame's / reply's payload."""
        return self._send(device, "corrupt", probability=probability, count=count, direction=direction)

    def delay(self, device: str, delay_s: float, duration_s: float | None = None,
              direction: str = "to_host") -> dict[str, Any]:
        """Add ``delay_s`` to everything sent in ``direction`` for ``duration_s`` of simulation time (None: until
        cleared)."""
        return self._send(device, "delay", delay_s=delay_s, duration_s=duration_s, direction=direction)

    def stall(self, device: str, duration_s: float | None = None) -> dict[str, Any]:
        """The device stops hearing and answering (firmware hang): no callbacks, its output is discarded."""
        return self._send(device, "stall", duration_s=duration_s)

    def unstall(self, device: str) -> dict[str, Any]:
        return self._send(device, "unstall")

    def unplug(self, device: str) -> dict[str, Any]:
        """Close the channel (pty master closed and symlink removed; sockets closed): hosts see a disconnect."""
        return self._send(device, "unplug")

    def replug(self, device: str) -> dict[str, Any]:
        """Recreate the channel at the same symlink / port; the emulator's ``start()`` runs again (power-up)."""
        return self._send(device, "replug")

    def drift(self, device: str, rate_per_s: float = 0.0, offset: float = 0.0) -> dict[str, Any]:
        """Set the drift the emulator reads from ``ctx.faults.drift`` (in its primary physical unit)."""
        return self._send(device, "drift", rate_per_s=rate_per_s, offset=offset)

    def clear(self, device: str, what: str | None = None) -> dict[str, Any]:
        """Remove one fault (``what``: drop, corrupt, delay, stall, drift) or, by default, all of them."""
        return self._send(device, "clear", what=what)


class Rig:
    """A running rig (a context manager). ``rig`` is a TOML path, a built-in rig name or a parsed dict."""

    def __init__(self, rig: str | Path | dict[str, Any] | RigSpec, *, seed: int | None = None,
                 speed: float | None = 1.0, sets: list[str] | None = None, device_dir: str | Path | None = None,
                 gui: bool = False, trace: bool = False, manual: bool = False,
                 max_lead_s: float | None = None) -> None:
        self.spec = rig if isinstance(rig, RigSpec) else load_rig(rig, sets)
        if max_lead_s is not None and max_lead_s <= 0:
            raise ConfigError("max_lead_s must be > 0 (or None: never wait for hosts)", key="max_lead_s",
                              value=max_lead_s)
        self.max_lead_s = max_lead_s
        self._last_host_s = 0.0
        if speed is not None and speed <= 0:
            raise ConfigError("speed must be > 0 (or None for as fast as possible)", key="speed", value=speed)
        self.seed = self.spec.seed if seed is None else seed
        self.speed = speed
        self.gui = gui
        self.manual = manual
        self._trace = trace
        self.device_dir = Path(device_dir) if device_dir else Path(f"/tmp/touchstack-{self.spec.name}-{os.getpid()}")
        self._made_dir = False
        self.world: World = None  # type: ignore[assignment]  # set by start()
        self.scene: Any = None
        self.stage: Stage | None = None
        self.slots: dict[str, DeviceSlot] = {}
        self.faults = FaultControl(self)
        self.loop: IoLoop | None = None
        self._cmds: deque[tuple[FaultCommand, Future[dict[str, Any]]]] = deque()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.RLock()  # manual advance vs commands from other threads
        self._wall0 = 0.0
        self._sim0 = 0.0
        self._started = False
        self._stopped = False
        self._control: Any = None
        self.error: BaseException | None = None

    # -- lifecycle ------------------------------------------------------------------------------------------
    def __enter__(self) -> "Rig":
        self.start()
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.stop()

    def start(self) -> "Rig":
        if self._started:
            return self
        self._started = True
        try:
            self._build()
        except BaseException:
            self.stop()
            raise
        return self

    def _build(self) -> None:
        for mod in self.spec.plugins:
            try:
                importlib.import_module(mod)
            except ImportError as e:
                raise ConfigError(f"cannot import plugin module: {e}", source=self.spec.source, key="plugins",
                                  value=mod) from None
        classes: dict[str, type[DeviceEmulator]] = {}
        for name, dev in self.spec.devices.items():
            try:
                classes[name] = emulator_class(dev.emulator)
            except KeyError as e:
                raise ConfigError(str(e.args[0]), source=self.spec.source, key=f"devices.{name}.emulator") from None
        if not self.device_dir.exists():
            self.device_dir.mkdir(parents=True)
            self._made_dir = True
        self.world = World(physics_hz=self.spec.physics_hz, seed=self.seed, gui=self.gui)
        try:
            self.scene = _build_scene(self.world, self.spec.scene)
        except (ValueError, KeyError, TypeError) as e:
            raise ConfigError(f"cannot build the scene: {e}", source=self.spec.source, key="scene") from None
        if self.world.scene is None:
            self.world.scene = self.scene
            self.stage = Stage(self.world, self.scene) if self.scene is not None else None
        self.loop = IoLoop(f"touchstack-io-{self.spec.name}")
        for name, dev in self.spec.devices.items():
            faults = DeviceFaults(self.world.child_rng(f"{name}/faults"))
            ctx = EmulatorContext(world=self.world, name=name, options=dict(dev.options),
                                  rng=self.world.child_rng(name), faults=faults)
            try:
                emu = classes[name](ctx)
                ch = emu.channel()
            except (ValueError, TypeError, KeyError) as e:
                raise ConfigError(f"emulator {dev.emulator!r} rejected its options: {e}", source=self.spec.source,
                                  key=f"devices.{name}") from None
            slot = DeviceSlot(name, self, emu, ch, faults, self._endpoint(name, ch),
                              trace=[] if self._trace else None)
            if isinstance(ch, StreamChannel):
                slot.stream_wire = StreamWire(ch)
            elif isinstance(ch, CanChannel):
                slot.can_wire = CanWire(ch)
            ctx.link = _SlotLink(slot)
            self.slots[name] = slot
        for slot in self.slots.values():
            try:
                slot.endpoint.open()
            except OSError as e:
                raise ConfigError(f"cannot serve device: {e}", source=self.spec.source,
                                  key=f"devices.{slot.name}") from None
        for slot in self.slots.values():
            try:
                slot.emulator.start()
            except (ValueError, TypeError, KeyError, NotImplementedError) as e:
                raise ConfigError(f"device failed to start: {e}", source=self.spec.source,
                                  key=f"devices.{slot.name}") from None
        from .control import ControlServer

        self._control = ControlServer(self, self.device_dir / "control.sock")
        self._wall0, self._sim0 = time.perf_counter(), self.world.time_s
        if not self.manual:
            self._thread = threading.Thread(target=self._run, name=f"touchstack-physics-{self.spec.name}",
                                            daemon=True)
            self._thread.start()

    def _endpoint(self, name: str, ch: Any) -> Endpoint:
        assert self.loop is not None
        if isinstance(ch, StreamChannel):
            if ch.kind == "pty":
                return PtyEndpoint(self.loop, self.device_dir / name)
            if ch.kind == "tcp":
                return TcpEndpoint(self.loop, ch.url_scheme, ch.tcp_port)
            raise ConfigError(f"unknown stream kind {ch.kind!r}", key=f"devices.{name}", allowed="pty, tcp")
        if isinstance(ch, CanChannel):
            return CanEndpoint(self.loop, ch.interface, ch.channel, ch.bitrate)
        if isinstance(ch, TransactionChannel):
            return TxLinkEndpoint(self.loop, ch.protocol, ch.tcp_port)
        raise ConfigError(f"channel() returned {ch!r}", key=f"devices.{name}",
                          allowed="StreamChannel, CanChannel, TransactionChannel")

    def stop(self) -> None:
        """Stop the clock, close every channel (symlinks removed), stop the emulators, close the world. Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._control is not None:
            self._control.close()
            self._control = None
        for slot in self.slots.values():
            try:
                if not slot.faults.unplugged:
                    slot.endpoint.close()
            except Exception:
                log.exception("closing %s failed", slot.name)
            try:
                slot.emulator.stop()
            except Exception:
                log.exception("%s: stop() failed", slot.name)
        if self.loop is not None:
            self.loop.stop()
            self.loop = None
        if self.world is not None:
            self.world.close()
        if self._made_dir:
            try:
                self.device_dir.rmdir()
            except OSError:
                pass
            self._made_dir = False
        while self._cmds:
            self._cmds.popleft()[1].set_exception(RuntimeError("rig stopped"))

    # -- clock ----------------------------------------------------------------------------------------------
    def _run(self) -> None:
        # As fast as it can, the physics thread never blocks, so a thread of the same process (the driver of an
        # in-process rig, the I/O loop) would get the GIL back only after CPython's 5 ms switch interval, once per
        # blocking call: `touchstack run tactile-test` took 10-67 s (pyserial's import) and its STREAM replies
        # timed out. A short interval hands it over within 0.2 ms (a yield every step instead cost ~100 µs with
        # time.sleep(0); os.sched_yield gave the core away to other processes: fewer frames in the BioTac e2e test).
        fast = self.speed is None
        if fast:
            _FAST_SWITCH.enter()
        try:
            while not self._stop.is_set():
                with self._lock:
                    self._step_once()
                if self.max_lead_s is not None and self.world.time_s - self._last_host_s >= self.max_lead_s:
                    self._wait_for_host()
                if self.speed is not None:
                    sim = self.world.time_s - self._sim0
                    ahead = self._wall0 + sim / self.speed - time.perf_counter()
                    if ahead > 0.001:
                        self._stop.wait(ahead)
                    elif ahead < -0.25:  # fell behind (a slow step): carry on from here instead of bursting
                        self._wall0 = time.perf_counter() - sim / self.speed
                        self._lagged_s += -ahead
        except BaseException as e:
            log.exception("physics thread failed; the rig stops")
            self.error = e
            self._stop.set()
        finally:
            if fast:
                _FAST_SWITCH.exit()

    _lagged_s = 0.0

    def _wait_for_host(self) -> None:
        """Host-paced mode: the sim has run ``max_lead_s`` past the last host input; wait for the next one."""
        waited = False
        while not self._stop.is_set() and not self._cmds and not any(s.endpoint.inbound for s in self.slots.values()):
            self._stop.wait(0.0005)
            waited = True
        if waited and self.speed is not None:  # pace from here on, do not burst to make up the pause
            self._wall0 = time.perf_counter() - (self.world.time_s - self._sim0) / self.speed


    def _step_once(self) -> None:
        t = self.world.time_s
        if self.max_lead_s is not None and any(s.endpoint.inbound for s in self.slots.values()):
            self._last_host_s = t
        while self._cmds:
            cmd, fut = self._cmds.popleft()
            try:
                fut.set_result(cmd() if callable(cmd) else self._apply(cmd))
            except Exception as e:
                fut.set_exception(e)
        for slot in self.slots.values():
            try:
                slot.before_step(t)
            except Exception as e:
                raise RuntimeError(f"device {slot.name!r} ({type(slot.emulator).__name__}) failed at t = {t:.4f} s: "
                                   f"{type(e).__name__}: {e}") from e
        self.world.step()
        t = self.world.time_s
        for slot in self.slots.values():
            try:
                slot.after_step(t)
            except Exception as e:
                raise RuntimeError(f"device {slot.name!r} ({type(slot.emulator).__name__}) failed at t = {t:.4f} s: "
                                   f"{type(e).__name__}: {e}") from e

    def advance(self, sim_s: float) -> None:
        """Manual mode: run ``sim_s`` of simulation time in the calling thread (as fast as possible)."""
        if self._thread is not None:
            raise RuntimeError("advance() is for manual rigs (Rig(..., manual=True)); this one runs its own clock")
        end = self.world.steps + round(sim_s / self.world.dt_s)
        with self._lock:
            while self.world.steps < end:
                self._step_once()

    def wait_until(self, t_s: float, timeout_s: float = 10.0) -> None:
        """Block until simulation time reaches ``t_s`` (threaded rigs)."""
        if self.manual:
            raise RuntimeError("wait_until() needs the rig's clock; a manual rig advances with advance()")
        deadline = time.monotonic() + timeout_s
        while self.world.time_s < t_s:
            if self.error is not None:
                raise RuntimeError(f"rig failed: {self.error!r}") from self.error
            if time.monotonic() > deadline:
                raise TimeoutError(f"simulation time {self.world.time_s:.3f} s has not reached {t_s:.3f} s "
                                   f"within {timeout_s} s of wall time")
            time.sleep(0.0005)

    @property
    def time_s(self) -> float:
        return self.world.time_s

    @property
    def real_time_factor(self) -> float:
        wall = time.perf_counter() - self._wall0
        return (self.world.time_s - self._sim0) / wall if wall > 0 else 0.0

    # -- commands (faults) ----------------------------------------------------------------------------------
    def command(self, cmd: FaultCommand, timeout_s: float = 5.0) -> dict[str, Any]:
        """Apply a fault command at the next step boundary; returns its result (raises on a bad command)."""
        self._check_command(cmd)
        if self._thread is None:  # manual mode: apply between advances
            with self._lock:
                return self._apply(cmd)
        if self._stop.is_set():
            raise RuntimeError(f"rig {self.spec.name} is not running"
                               + (f" (physics thread failed: {self.error!r})" if self.error else ""))
        fut: Future[dict[str, Any]] = Future()
        self._cmds.append((cmd, fut))
        return fut.result(timeout=timeout_s)

    def call_in_physics(self, fn: Callable[[], T], timeout_s: float = 10.0) -> T:
        """Run ``fn()`` in the physics thread at the next step boundary and return its result (in manual mode:
        right away, between advances). Everything that touches the world from outside goes through here."""
        if self._thread is None:
            with self._lock:
                return fn()
        if self._stop.is_set():
            raise RuntimeError(f"rig {self.spec.name} is not running"
                               + (f" (physics thread failed: {self.error!r})" if self.error else ""))
        fut: Future[T] = Future()
        self._cmds.append((fn, fut))  # type: ignore[arg-type]
        return fut.result(timeout=timeout_s)

    def scene_command(self, action: str, timeout_s: float = 10.0, **params: Any) -> dict[str, Any]:
        """Act on the scene at the next step boundary (``emulators/stage.py``: place, remove, rotate, lift,
        wrist_trajectory, home, describe)."""
        stage = self.stage
        if stage is None:
            raise ConfigError("this rig has no scene to act on", key="scene")
        return self.call_in_physics(lambda: stage.apply(action, params), timeout_s)

    def _check_command(self, cmd: FaultCommand) -> None:
        if cmd.device not in self.slots:
            raise ConfigError("no such device", key=cmd.device, allowed=", ".join(self.slots))
        if cmd.kind not in KINDS:
            raise ConfigError("unknown fault", key=cmd.kind, allowed=", ".join(KINDS))
        p = cmd.params
        if "direction" in p and p["direction"] not in DIRECTIONS:
            raise ConfigError("unknown direction", key="direction", value=p["direction"],
                              allowed=", ".join(DIRECTIONS))
        prob = p.get("probability", 1.0)
        if not isinstance(prob, (int, float)) or not 0.0 <= prob <= 1.0:
            raise ConfigError("probability must be in [0, 1]", key="probability", value=prob)
        count = p.get("count")
        if count is not None and (not isinstance(count, int) or count < 0):
            raise ConfigError("count must be an integer ≥ 0 (or omitted: unlimited)", key="count", value=count)
        if cmd.kind == "delay" and not (isinstance(p.get("delay_s"), (int, float)) and p["delay_s"] >= 0):
            raise ConfigError("delay_s must be a number ≥ 0", key="delay_s", value=p.get("delay_s"))
        if cmd.kind == "clear" and p.get("what") not in (None, "drop", "corrupt", "delay", "stall", "drift"):
            raise ConfigError("unknown fault to clear", key="what", value=p.get("what"),
                              allowed="drop, corrupt, delay, stall, drift (or none: all)")

    def _apply(self, cmd: FaultCommand) -> dict[str, Any]:
        slot = self.slots[cmd.device]
        f = slot.faults
        p = cmd.params
        t = self.world.time_s
        k = cmd.kind
        if k in ("drop", "corrupt"):
            setattr(f, k, ByteFault(float(p.get("probability", 1.0)), p.get("count"), p.get("direction", "to_host")))
        elif k == "delay":
            dur = p.get("duration_s")
            f.delay = DelayFault(float(p["delay_s"]), None if dur is None else t + float(dur),
                                 p.get("direction", "to_host"))
        elif k == "stall":
            dur = p.get("duration_s")
            f.stalled, f.stall_until_s = True, (None if dur is None else t + float(dur))
        elif k == "unstall":
            f.stalled, f.stall_until_s = False, None
        elif k == "unplug":
            slot.unplug()
        elif k == "replug":
            slot.replug()
        elif k == "drift":
            f.drift = Drift(float(p.get("offset", 0.0)), float(p.get("rate_per_s", 0.0)), t)
        elif k == "clear":
            which = p.get("what")
            if which in (None, "drop"):
                f.drop = None
            if which in (None, "corrupt"):
                f.corrupt = None
            if which in (None, "delay"):
                f.delay = None
            if which in (None, "stall"):
                f.stalled, f.stall_until_s = False, None
            if which in (None, "drift"):
                f.drift = Drift()
        return {"device": cmd.device, "fault": k, "t_s": t, **f.describe()}

    # -- what hosts need ------------------------------------------------------------------------------------
    @property
    def control_path(self) -> Path | None:
        """The control socket (``touchstack emulate fault``), announced in the ports JSON under ``_control``."""
        return self._control.path if self._control is not None else None

    def port(self, name: str) -> str:
        return self.slots[name].endpoint.port

    def emulator(self, name: str) -> DeviceEmulator:
        return self.slots[name].emulator

    def trace(self, name: str) -> list[TraceEvent]:
        """Bytes released to the host / delivered to the emulator with their simulation times (``trace=True``)."""
        tr = self.slots[name].trace
        if tr is None:
            raise RuntimeError("start the rig with trace=True to record traces")
        return tr

    def ports_json(self) -> dict[str, Any]:
        """``{device: {"port", "type", **port_options}}`` plus ``rig`` and ``_control`` (touchstack serve reads it)."""
        out: dict[str, Any] = {"rig": self.spec.name}
        for name, slot in self.slots.items():
            out[name] = {"port": slot.endpoint.port, "type": slot.emulator.driver_type}
            out[name].update({k: v for k, v in slot.emulator.port_options().items() if k not in ("port", "type")})
        if self._control is not None:
            out["_control"] = {"socket": str(self._control.path), "pid": os.getpid()}
        return out

    def write_ports_json(self, path: str | Path) -> Path:
        p = Path(path)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(json.dumps(self.ports_json(), indent=2) + "\n")
        tmp.replace(p)
        return p

    def status(self) -> dict[str, Any]:
        return {"rig": self.spec.name, "seed": self.seed, "time_s": self.world.time_s,
                "real_time_factor": self.real_time_factor, "speed": self.speed,
                "devices": {n: s.status() for n, s in self.slots.items()}}
