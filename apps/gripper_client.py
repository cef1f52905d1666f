"""The app's side of a gripper on the bus: the newest state and a recording of the streams, and commands.

An app never talks to a driver: it subscribes to the gripper node's ``joint_states`` and to the stream that carries
the fingertip forces (the gripper's own ``tactile`` pads, another device's pressure channels, or, failing both, the
grip effort), and sends commands on ``.../cmd/<name>`` as reliable queries. Everything it records is stamped with the
devices' own time, so a trial's signals are the same at any simulation speed.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import zenoh

from touchstack.control.grasp import GripperCommand, GripperSample

from . import bus, messages
from .mapping import EMPTY, FLOAT64, FLUID_PRESSURE, JOINT_STATE, TACTILE_STATE


@dataclass(frozen=True)
class ForceSource:
    """Where per-finger contact force comes from.

    ``tactile``: the device's TactileState, one pad per finger, force = sum of the pad's taxels (N, or Pa × cell area
    when the pad reports pressure); ``pressure``: FluidPressure channels ``pressure_<i>`` of a device, ``fingers`` lists
    the channel indices of each finger and ``pa_to_n`` turns the mean gauge pressure into force; ``effort``: the
    JointState effort (the motor's grip force estimate), the same for both fingers.
    """

    kind: Literal["tactile", "pressure", "effort"] = "tactile"
    device: str = ""
    fingers: tuple[tuple[int, ...], ...] = ()
    pa_to_n: float = 1.0
    cell_area_m2: float = 1.0


@dataclass
class Recording:
    """Device-timed series of one trial."""

    t_s: list[float] = field(default_factory=list)
    position_m: list[float] = field(default_factory=list)
    velocity_m_s: list[float] = field(default_factory=list)
    effort_n: list[float] = field(default_factory=list)
    force_t_s: list[float] = field(default_factory=list)
    finger_forces_n: list[tuple[float, ...]] = field(default_factory=list)
    taxels: list[np.ndarray] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """State and force series on the force stream's clock (position interpolated onto it)."""
        t = np.asarray(self.t_s)
        ft = np.asarray(self.force_t_s)
        if len(ft) == 0 or len(t) < 2:
            return {"t_s": t, "position_m": np.asarray(self.position_m), "force_n": np.zeros((len(t), 2))}
        return {"t_s": ft, "position_m": np.interp(ft, t, self.position_m),
                "velocity_m_s": np.interp(ft, t, self.velocity_m_s), "force_n": np.asarray(self.finger_forces_n),
                "taxels": np.asarray(self.taxels) if self.taxels else np.zeros((len(ft), 0))}


class GripperClient:
    def __init__(self, session: zenoh.Session, rig: str, device: str, force: ForceSource,
                 command_timeout_s: float = 5.0, silence_s: float = 5.0,
                 cancel: threading.Event | None = None) -> None:
        """``silence_s``: how long the node may stay silent before a wait gives up on it (it streams at tens of
        Hz, so seconds of silence mean it is gone); ``cancel``: once set, a wait in progress ends within 0.25 s
        with KeyboardInterrupt (an app cancelling a background experiment)."""
        self.session = session
        self.rig = rig
        self.device = device
        self.force = force
        self.command_timeout_s = command_timeout_s
        self.silence_s = silence_s
        self.cancel = cancel
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self.state: tuple[float, float, float, float] | None = None  # t, position, velocity, effort
        self.forces: tuple[float, ...] = (0.0, 0.0)
        self.recording: Recording | None = None
        self.gaps = bus.GapCounter()
        self.command_rtt_s: list[float] = []
        self.effort_limit_n: float | None = None  # the last effort limit the device acknowledged
        self._pressures: dict[int, float] = {}
        self._subs = [session.declare_subscriber(bus.stream_key(rig, device, "joint_states"), self._on_state)]
        fdev = force.device or device
        if force.kind == "tactile":
            self._subs.append(session.declare_subscriber(bus.stream_key(rig, fdev, "tactile"), self._on_tactile))
        elif force.kind == "pressure":
            self._subs.append(session.declare_subscriber(bus.stream_key(rig, fdev, "pressure_*"),
                                                         self._on_pressure))

    # -- streams ---------------------------------------------------------------------------------------------------
    def _seq(self, sample: zenoh.Sample) -> None:
        att = sample.attachment
        if att is not None:
            seq, _ = bus.unpack_attachment(att.to_bytes())
            self.gaps.feed(str(sample.key_expr), seq)

    def _on_state(self, sample: zenoh.Sample) -> None:
        self._seq(sample)
        js = messages.decode(sample.payload.to_bytes(), JOINT_STATE)
        t = messages.time_s(js.header.stamp)
        s = (t, float(js.position[0]), float(js.velocity[0]), float(js.effort[0]) if len(js.effort) else 0.0)
        with self._cond:
            self.state = s
            if self.force.kind == "effort":
                self.forces = (max(s[3], 0.0), max(s[3], 0.0))
                self._record_force(t, self.forces, np.array([s[3]]))
            if self.recording is not None:
                r = self.recording
                r.t_s.append(s[0]); r.position_m.append(s[1]); r.velocity_m_s.append(s[2]); r.effort_n.append(s[3])
            self._cond.notify_all()

    def _record_force(self, t: float, forces: tuple[float, ...], taxels: np.ndarray) -> None:
        if self.recording is not None:
            self.recording.force_t_s.append(t)
            self.recording.finger_forces_n.append(forces)
            self.recording.taxels.append(taxels)

    def _on_tactile(self, sample: zenoh.Sample) -> None:
        self._seq(sample)
        ts = messages.decode(sample.payload.to_bytes(), TACTILE_STATE)
        t = messages.time_s(ts.header.stamp)
        pads = [np.asarray(s.values, dtype=float) for s in ts.sensors]
        forces = tuple(float(p.sum()) * self.force.cell_area_m2 for p in pads)
        with self._cond:
            self.forces = forces
            self._record_force(t, forces, np.concatenate(pads) if pads else np.zeros(0))
            self._cond.notify_all()

    def _on_pressure(self, sample: zenoh.Sample) -> None:
        self._seq(sample)
        key = str(sample.key_expr)
        ch = int(key.rsplit("_", 1)[1])
        fp = messages.decode(sample.payload.to_bytes(), FLUID_PRESSURE)
        t = messages.time_s(fp.header.stamp)
        with self._cond:
            self._pressures[ch] = float(fp.fluid_pressure)
            # one scan is complete when the last channel of the last finger arrives
            if ch == self.force.fingers[-1][-1]:
                forces = tuple(float(np.mean([self._pressures.get(i, 0.0) for i in idx])) * self.force.pa_to_n
                               for idx in self.force.fingers)
                self.forces = forces
                chans = sorted(self._pressures)
                self._record_force(t, forces, np.array([self._pressures[i] for i in chans]))
            self._cond.notify_all()

    # -- queries ---------------------------------------------------------------------------------------------------
    def sample(self) -> GripperSample | None:
        with self._lock:
            if self.state is None:
                return None
            t, pos, vel, effort = self.state
            return GripperSample(t, pos, vel, self.forces, effort)

    def wait_update(self, timeout_s: float | None = None) -> GripperSample:
        """Block until the next state or force message; TimeoutError after ``timeout_s`` (default ``silence_s``)
        of wall time without one: the node may be gone."""
        limit = self.silence_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + limit
        with self._cond:
            while True:
                if self.cancel is not None and self.cancel.is_set():
                    raise KeyboardInterrupt(f"{self.device}: cancelled while waiting for the node")
                left = deadline - time.monotonic()
                if left <= 0.0:
                    raise TimeoutError(f"no message from {self.rig}/{self.device} within {limit:g} s "
                                       "(is the device node running?)")
                if self._cond.wait(min(left, 0.25)):
                    break
        s = self.sample()
        if s is None:
            return self.wait_update(timeout_s)
        return s

    def wait_until(self, predicate: Any, timeout_s: float = 30.0) -> GripperSample:
        """Wait for a sample meeting ``predicate`` within ``timeout_s``; a node silent for ``silence_s`` ends the
        wait sooner (TimeoutError), so a lab that died is not waited on for the whole ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while True:
            s = self.wait_update(min(self.silence_s, max(0.1, deadline - time.monotonic())))
            if predicate(s):
                return s
            if time.monotonic() > deadline:
                raise TimeoutError(f"{self.device}: condition not reached within {timeout_s} s; last {s}")

    def start_recording(self) -> Recording:
        with self._lock:
            self.recording = Recording()
            return self.recording

    def stop_recording(self) -> Recording:
        with self._lock:
            r, self.recording = self.recording, None
        assert r is not None
        return r

    # -- commands --------------------------------------------------------------------------------------------------
    def call(self, name: str, value: float | None = None) -> str:
        key = bus.cmd_key(self.rig, self.device, name)
        if value is None:
            payload, tp = messages.encode(messages.make(EMPTY), EMPTY), EMPTY
        else:
            payload, tp = messages.encode(messages.make(FLOAT64, data=float(value)), FLOAT64), FLOAT64
        t0 = time.perf_counter()
        reply = bus.call_command(self.session, key, payload, tp, timeout_s=self.command_timeout_s)
        self.command_rtt_s.append(time.perf_counter() - t0)
        if name == "effort_limit":
            self.effort_limit_n = value
        return reply

    def send(self, cmd: GripperCommand) -> None:
        """Execute a controller's command: the effort limit first, then the motion."""
        if cmd.effort_limit_n != self.effort_limit_n:  # a force ramp changes only the motion's value
            self.call("effort_limit", cmd.effort_limit_n)
        if cmd.mode == "velocity":
            self.call("velocity", cmd.value)
        elif cmd.mode == "effort":
            self.call("effort", cmd.value)
        else:
            self.call("position", cmd.value)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


