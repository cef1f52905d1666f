"""Seed 004's grasp and release for the multiplexed soft gripper (§IV-B), as a pure state machine.

Grasp: the jaw servo closes at constant velocity; it halts when it reaches its maximum travel or when its estimated
load shows a sharp spike (contact). Then the soft-finger servos close inwards for an enclosing grasp.
Release: the jaw opens at constant velocity until its estimated load reads zero (no more contact), so it does not
open wider than needed inside a packing bin.

Inputs are samples of the jaw servo (device time, position in rad, load as a signed fraction of the maximum torque,
positive = the closing direction); outputs are goals for the servos (position + profile velocity), which a device node
writes through a ServoBus. No I/O here.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass, field


class Phase(enum.Enum):
    IDLE = "idle"
    CLOSING_JAW = "closing_jaw"
    CLOSING_FINGERS = "closing_fingers"
    HOLDING = "holding"
    RELEASING = "releasing"
    RELEASED = "released"


@dataclass(frozen=True)
class SoftGripperParams:
    jaw_open_rad: float = 0.0  # jaw servo angle, fully open
    jaw_closed_rad: float = 2.8  # maximum travel (closing is towards larger angles)
    close_velocity_rad_s: float = 1.0
    open_velocity_rad_s: float = 1.0
    finger_open_rad: float = 0.0
    finger_closed_rad: float = 1.1
    finger_velocity_rad_s: float = 1.5
    finger_torque_fraction: float = 0.4  # the fingers wrap around the item instead of crushing it (or pushing the jaws)
    spike_delta: float = 0.08  # load rise (fraction of max torque) ...
    spike_window_s: float = 0.06  # ... within this long counts as a sharp spike
    ignore_after_start_s: float = 0.15  # the acceleration transient of starting a move is not a contact
    zero_load: float = 0.02  # |load| at or below this reads as zero
    zero_hold_s: float = 0.03  # ... for this long (a single quiet sample is noise, not release)
    travel_tolerance_rad: float = 0.02
    finger_settle_s: float = 0.5  # after commanding the fingers, hold once they had this long

    def __post_init__(self) -> None:
        if self.jaw_closed_rad == self.jaw_open_rad:
            raise ValueError("jaw_closed_rad must differ from jaw_open_rad")
        if min(self.close_velocity_rad_s, self.open_velocity_rad_s, self.finger_velocity_rad_s) <= 0:
            raise ValueError("velocities must be > 0")
        if not 0 < self.finger_torque_fraction <= 1:
            raise ValueError("finger_torque_fraction must be in (0, 1]")
        if self.spike_delta <= 0 or self.spike_window_s <= 0:
            raise ValueError("spike_delta and spike_window_s must be > 0")


@dataclass(frozen=True)
class ServoGoal:
    position_rad: float
    velocity_rad_s: float  # profile velocity to move at (> 0)
    torque_fraction: float | None = None  # bound the servo's torque to this fraction of its maximum (None: keep)


@dataclass(frozen=True)
class GripperCommand:
    """What to send this cycle; ``None`` = leave that servo's goal as it is."""

    jaw: ServoGoal | None = None
    fingers: ServoGoal | None = None
    event: str = ""  # "contact", "max_travel", "released", "release_limit" when something happened this cycle


@dataclass
class SoftGripperController:
    params: SoftGripperParams = field(default_factory=SoftGripperParams)
    phase: Phase = Phase.IDLE
    contact_time_s: float | None = None
    contact_position_rad: float | None = None
    contact_load: float | None = None
    release_time_s: float | None = None
    _window: deque[tuple[float, float]] = field(default_factory=deque, repr=False)
    _phase_start_s: float = 0.0
    _quiet_since_s: float | None = None

    @property
    def _closing_sign(self) -> float:
        return 1.0 if self.params.jaw_closed_rad > self.params.jaw_open_rad else -1.0

    def grasp(self, t_s: float) -> GripperCommand:
        """Start a grasp: close the jaws at constant velocity towards maximum travel."""
        self._enter(Phase.CLOSING_JAW, t_s)
        self.contact_time_s = self.contact_position_rad = self.contact_load = None
        return GripperCommand(jaw=ServoGoal(self.params.jaw_closed_rad, self.params.close_velocity_rad_s))

    def release(self, t_s: float) -> GripperCommand:
        """Start a release: open the jaws at constant velocity (fingers open too) until the load reads zero."""
        self._enter(Phase.RELEASING, t_s)
        self.release_time_s = None
        p = self.params
        return GripperCommand(jaw=ServoGoal(p.jaw_open_rad, p.open_velocity_rad_s),
                              fingers=ServoGoal(p.finger_open_rad, p.finger_velocity_rad_s))

    def _enter(self, phase: Phase, t_s: float) -> None:
        self.phase = phase
        self._phase_start_s = t_s
        self._window.clear()
        self._quiet_since_s = None

    def is_spike(self, t_s: float, load: float) -> bool:
        """Closing-direction load rose by ``spike_delta`` within ``spike_window_s`` (after the start transient)."""
        p = self.params
        f = self._closing_sign * load
        self._window.append((t_s, f))
        # keep one sample from before the window, so a rise between two sparse samples still counts
        while len(self._window) > 2 and self._window[1][0] <= t_s - p.spike_window_s:
            self._window.popleft()
        if t_s - self._phase_start_s < p.ignore_after_start_s:
            return False
        low = min(v for _, v in self._window)
        return f - low >= p.spike_delta

    def step(self, t_s: float, jaw_position_rad: float, jaw_load: float) -> GripperCommand:
        """One sample of the jaw servo (device time) → the command for this cycle."""
        p = self.params
        if self.phase is Phase.CLOSING_JAW:
            if self.is_spike(t_s, jaw_load):
                return self._contact(t_s, jaw_position_rad, jaw_load, "contact")
            if self._closing_sign * (jaw_position_rad - p.jaw_closed_rad) >= -p.travel_tolerance_rad:
                return self._contact(t_s, jaw_position_rad, jaw_load, "max_travel")
            return GripperCommand()
        if self.phase is Phase.CLOSING_FINGERS:
            if t_s - self._phase_start_s >= p.finger_settle_s:
                self._enter(Phase.HOLDING, t_s)
            return GripperCommand()
        if self.phase is Phase.RELEASING:
            if abs(jaw_load) <= p.zero_load:
                if self._quiet_since_s is None:
                    self._quiet_since_s = t_s
                if t_s - self._quiet_since_s >= p.zero_hold_s:
                    return self._released(t_s, jaw_position_rad, "released")
            else:
                self._quiet_since_s = None
            if self._closing_sign * (jaw_position_rad - p.jaw_open_rad) <= p.travel_tolerance_rad:
                return self._released(t_s, jaw_position_rad, "release_limit")
            return GripperCommand()
        return GripperCommand()

    def _contact(self, t_s: float, pos: float, load: float, event: str) -> GripperCommand:
        p = self.params
        self.contact_time_s, self.contact_position_rad, self.contact_load = t_s, pos, load
        self._enter(Phase.CLOSING_FINGERS, t_s)
        # halt the jaw where it is, then wrap the soft fingers around the object
        return GripperCommand(jaw=ServoGoal(pos, p.close_velocity_rad_s),
                              fingers=ServoGoal(p.finger_closed_rad, p.finger_velocity_rad_s,
                                                p.finger_torque_fraction), event=event)

    def _released(self, t_s: float, pos: float, event: str) -> GripperCommand:
        self.release_time_s = t_s
        self._enter(Phase.RELEASED, t_s)
        return GripperCommand(jaw=ServoGoal(pos, self.params.open_velocity_rad_s), event=event)
