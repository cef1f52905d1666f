"""Lifecycle order, health counters and safety limits of the driver base classes."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from touchstack.drivers import (
    GripperLimits,
    GripperState,
    LifecycleError,
    SafetyLimitError,
    State,
)
from touchstack.drivers.interfaces import Gripper


@dataclass(frozen=True)
class _Opts:
    pass


class _Recorder(Gripper[_Opts]):
    """Records the hook calls; no I/O — this tests only the base-class rules, not a device."""

    type_name = "test-recorder"
    Options = _Opts

    def __init__(self) -> None:
        super().__init__("loop://")
        self.calls: list[str] = []
        self.sent: list[tuple[str, float]] = []

    def _do_open(self) -> None: self.calls.append("open")
    def _do_configure(self) -> None: self.calls.append("configure")
    def _do_start(self) -> None: self.calls.append("start")
    def _do_stop(self) -> None: self.calls.append("stop")
    def _do_close(self) -> None: self.calls.append("close")

    @property
    def limits(self) -> GripperLimits:
        return GripperLimits(0.0, 0.08, 0.1, 100.0)

    def read_frame(self, timeout_s: float = 1.0) -> GripperState:
        self.require_running("read")
        return GripperState(0.0, 0, 0.0, 0.0, 0.0)

    def command_position(self, position_m: float) -> None:
        self.check_position(position_m); self.sent.append(("pos", position_m))

    def command_velocity(self, velocity_m_s: float) -> None:
        self.check_velocity(velocity_m_s); self.sent.append(("vel", velocity_m_s))

    def command_effort(self, effort_n: float) -> None:
        self.check_effort(effort_n); self.sent.append(("eff", effort_n))

    def stop_motion(self) -> None: self.sent.append(("stop", 0.0))


def test_context_manager_runs_the_lifecycle_in_order() -> None:
    d = _Recorder()
    with d:
        assert d.state is State.RUNNING
        d.read_frame()
    assert d.calls == ["open", "configure", "start", "stop", "close"]
    assert d.state is State.CLOSED
    d.close()  # closing twice is harmless
    assert d.calls.count("close") == 1


def test_out_of_order_calls_raise() -> None:
    d = _Recorder()
    with pytest.raises(LifecycleError):
        d.start()
    with pytest.raises(LifecycleError, match="start"):
        d.read_frame()
    d.open()
    with pytest.raises(LifecycleError):
        d.open()


def test_safety_limits_refuse_before_sending() -> None:
    d = _Recorder()
    with pytest.raises(SafetyLimitError, match="0.0900 m"):
        d.command_position(0.09)
    with pytest.raises(SafetyLimitError):
        d.command_effort(101.0)
    with pytest.raises(SafetyLimitError):
        d.command_velocity(-0.2)
    d.close_jaws()
    assert d.sent == [("eff", 100.0)]


def test_health_snapshot_counts() -> None:
    d = _Recorder()
    d.health.count("frames", 3)
    d.health.count("drops")
    snap = d.health.snapshot()
    assert snap["frames"] == 3 and snap["drops"] == 1 and "_lock" not in snap
