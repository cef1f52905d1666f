"""Seed 001's exploratory procedures (EPs) for a parallel gripper with two BioTacs, as a state machine on device time.

Sequence (seed §3.1): the centring step (close until one finger touches, open a little, shift the gripper a small
amount toward the finger that touched first, repeat until both touch together), a fast Tap that confirms the centring
(its data are not used), Squeeze (close at a constant slow velocity until the PDC reaches a set point, then open at the
same velocity until contact is lost), Hold (close to a proportion of the depth the squeeze reached and hold 10 s),
Slow Slide (grip with a stronger contact and move down at 1 cm/s) and Fast Slide (half that contact, 2.5 cm/s).

:class:`Explorer.step` takes one :class:`ExploreSample` (newest BioTac frame with the gripper's newest state, PDC
already zeroed by the pre-contact mean) and returns the commands to issue now. Every decision reads ``sample.t_s``
(device time), never a clock. The state names of the four EPs whose data the seed uses are PHAC-2's controller state
names (``perception.haptic_static.PHAC2_PHASES``), so the recordings segment with ``segment_by_state``.

Pure: no I/O. Gripper commands are apertures (m) and aperture velocities (m/s, positive opens); arm commands are
relative hand motions: ``shift`` along the closing axis (positive = toward finger 0) and ``down`` (a vertical move at a
set speed, positive = down).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

CommandKind = Literal["position", "velocity", "stop", "shift", "down", "up"]

#: controller states, in order; the four the seed's features use carry PHAC-2's names
CENTER_CLOSE, CENTER_OPEN, CENTER_SHIFT = "CENTER_CLOSE", "CENTER_OPEN", "CENTER_SHIFT"
TAP_CLOSE, TAP_OPEN = "TAP_CLOSE", "TAP_OPEN"
SQUEEZE = "SQUEEZE_SET_PRESSURE_SLOW"
HOLD_CLOSE, HOLD = "HOLD_CLOSE", "HOLD_FOR_10_SECONDS"
SLOW_GRIP, SLOW_SLIDE, SLOW_RELEASE = "SLOW_SLIDE_GRIP", "SLIDE_5CM", "SLOW_SLIDE_RELEASE"
FAST_GRIP, FAST_SLIDE, FAST_RELEASE = "FAST_SLIDE_GRIP", "MOVE_DOWN_5CM", "FAST_SLIDE_RELEASE"
DONE = "DONE"
EP_STATES: tuple[str, ...] = (SQUEEZE, HOLD, SLOW_SLIDE, FAST_SLIDE)


@dataclass(frozen=True)
class ExploreCommand:
    kind: CommandKind
    value: float = 0.0  # m (position, shift, down/up distance) or m/s (velocity)
    speed_m_s: float = 0.0  # for down/up: the vertical speed


@dataclass(frozen=True)
class ExploreSample:
    t_s: float  # device time of the BioTac frame
    aperture_m: float
    aperture_velocity_m_s: float
    pdc_counts: tuple[float, float]  # zeroed PDC of finger 0 and finger 1


@dataclass(frozen=True)
class ExploreConfig:
    open_m: float = 0.08  # aperture the trial starts from (objects are at most 6 cm thick)
    contact_counts: float = 12.0  # zeroed PDC above this = the finger touches
    #: centring: close fast, judge "together" by the delay between the two fingers' first contacts
    center_velocity_m_s: float = 0.03
    together_s: float = 0.06  # both fingers within this = centred (at 3 cm/s: 0.9 mm of off-centre)
    center_backoff_m: float = 0.012  # open this far past the first-contact aperture before the next try
    center_step_m: float = 0.003  # first shift; halved each time the first finger to touch changes side
    center_min_step_m: float = 0.0005
    max_center_tries: int = 10
    shift_speed_m_s: float = 0.02
    tap_velocity_m_s: float = 0.05
    tap_open_m: float = 0.006  # the gripper opens by a small amount when the Tap completes
    #: squeeze: constant slow velocity to a PDC set point (the larger of the two fingers), back at the same speed
    squeeze_velocity_m_s: float = 0.01
    pdc_setpoint_counts: float = 150.0
    #: hold: close to this proportion of the squeeze depth, hold this long (seed: 10 s)
    hold_fraction: float = 0.5
    min_depth_m: float = 0.0005
    hold_s: float = 10.0
    #: slides: a stronger contact (slow) and half of it (fast), over ``slide_m``
    slow_fraction: float = 0.7
    fast_fraction: float = 0.35
    slow_speed_m_s: float = 0.01
    fast_speed_m_s: float = 0.025
    slide_m: float = 0.04
    release_gap_m: float = 0.008  # open this far beyond the contact aperture between EPs
    settle_s: float = 0.3  # wait after a position command reaches its target before the next move
    position_tol_m: float = 0.0006
    #: give up on a stage after this much device time (a missed contact must not run a trial forever)
    stage_timeout_s: float = 20.0


@dataclass
class Explorer:
    """The EP state machine. ``state`` is the controller state of the latest sample (label the frame with it)."""

    cfg: ExploreConfig = field(default_factory=ExploreConfig)
    state: str = CENTER_CLOSE
    entered_s: float | None = None
    #: first finger to touch in the current centring try (0/1) and when
    first_finger: int | None = None
    first_touch_s: float = 0.0
    last_first_finger: int | None = None
    center_step_m: float = 0.0
    center_tries: int = 0
    centred: bool = False
    contact_aperture_m: float = float("nan")  # where the squeeze first touched
    setpoint_aperture_m: float = float("nan")  # where the squeeze reached the PDC set point
    target_m: float = float("nan")
    reached_s: float | None = None
    move_end_s: float = float("nan")
    failures: list[str] = field(default_factory=list)
    _issued: bool = False
    _tap_pending: bool = False

    def __post_init__(self) -> None:
        self.center_step_m = self.cfg.center_step_m

    @property
    def squeeze_depth_m(self) -> float:
        """How far the squeeze closed past first contact; at least ``min_depth_m`` so that a position-servoed grip on
        a rigid object still presses (the servo's force comes from its position error)."""
        return max(self.contact_aperture_m - self.setpoint_aperture_m, self.cfg.min_depth_m)

    @property
    def done(self) -> bool:
        return self.state == DONE

    def _go(self, state: str, t: float) -> None:
        self.state, self.entered_s, self._issued, self.reached_s = state, t, False, None
        self.move_end_s = float("nan")

    def _once(self) -> bool:
        """True the first time a state's step runs (issue its commands once)."""
        if self._issued:
            return False
        self._issued = True
        return True

    def _at_target(self, s: ExploreSample) -> bool:
        """The aperture reached its position target, or stalled short of it (a compliant object pushing back), and
        stayed so for ``settle_s``."""
        c = self.cfg
        moving = abs(s.aperture_velocity_m_s) > 5e-4 or s.t_s - (self.entered_s or s.t_s) < 0.1
        if abs(s.aperture_m - self.target_m) > c.position_tol_m and moving:
            self.reached_s = None
            return False
        self.reached_s = s.t_s if self.reached_s is None else self.reached_s
        return s.t_s - self.reached_s >= c.settle_s

    def _position(self, aperture_m: float) -> ExploreCommand:
        self.target_m = float(np.clip(aperture_m, 0.0, self.cfg.open_m))
        return ExploreCommand("position", self.target_m)

    def step(self, s: ExploreSample) -> list[ExploreCommand]:
        c = self.cfg
        if self.entered_s is None:
            self.entered_s = s.t_s
        limit = c.stage_timeout_s + (c.hold_s if self.state == HOLD else 0.0)
        if self.state != DONE and s.t_s - self.entered_s > limit:
            self.failures.append(f"{self.state}: no progress within {c.stage_timeout_s} s of device time")
            self._go(DONE, s.t_s)
            return [ExploreCommand("position", c.open_m)]
        touch = [p > c.contact_counts for p in s.pdc_counts]
        st = self.state
        if st == CENTER_CLOSE:
            if self._once():
                return [ExploreCommand("velocity", -c.center_velocity_m_s)]
            if self.first_finger is None and any(touch):
                if all(touch):  # both in the same frame
                    return self._centred(s)
                self.first_finger, self.first_touch_s = touch.index(True), s.t_s
                return []
            if self.first_finger is not None:
                if touch[1 - self.first_finger]:
                    if s.t_s - self.first_touch_s <= c.together_s:
                        return self._centred(s)
                    return self._recentre(s)
                if s.t_s - self.first_touch_s > c.together_s:
                    return self._recentre(s)
            return []
        if st == CENTER_OPEN:
            if self._at_target(s):
                self._go(CENTER_SHIFT, s.t_s)
                # shift toward the finger that touched first: the object sits nearer that finger
                d = self.center_step_m if self.last_first_finger == 0 else -self.center_step_m
                self._issued = True
                self.move_end_s = s.t_s + abs(d) / c.shift_speed_m_s + c.settle_s
                return [ExploreCommand("shift", d, c.shift_speed_m_s)]
            return []
        if st == CENTER_SHIFT:
            if s.t_s >= self.move_end_s:
                self.first_finger = None
                self._go(CENTER_CLOSE, s.t_s)
                return self.step(s)
            return []
        if st == TAP_CLOSE:
            if self._once():
                return [ExploreCommand("velocity", -c.tap_velocity_m_s)]
            if all(touch):
                self._go(TAP_OPEN, s.t_s)
                self._issued = True
                return [self._position(s.aperture_m + c.tap_open_m)]
            return []
        if st == TAP_OPEN:
            if not self._at_target(s):
                return []
            if any(touch):
                # still in contact at the target: a fast close sinks deep into a soft object before the contact
                # shows (frame latency), so "a small amount" past that aperture can still be inside it; open on
                if self.target_m >= c.open_m:
                    return []  # fully open and touching: the stage timeout reports it
                self.reached_s = None
                return [self._position(self.target_m + c.tap_open_m)]
            if self._tap_pending:  # opened after centring: now the Tap
                self._tap_pending = False
                self._go(TAP_CLOSE, s.t_s)
                return self.step(s)
            self._go(SQUEEZE, s.t_s)
            self._issued = True
            return [ExploreCommand("velocity", -c.squeeze_velocity_m_s)]
        if st == SQUEEZE:
            if np.isnan(self.contact_aperture_m) and any(touch):
                self.contact_aperture_m = s.aperture_m
            if np.isnan(self.setpoint_aperture_m):
                if max(s.pdc_counts) >= c.pdc_setpoint_counts:
                    self.setpoint_aperture_m = s.aperture_m
                    return [ExploreCommand("velocity", c.squeeze_velocity_m_s)]
                return []
            if not any(touch):  # opened until contact is lost
                self._go(HOLD_CLOSE, s.t_s)
                self._issued = True
                return [self._position(self.contact_aperture_m - c.hold_fraction * self.squeeze_depth_m)]
            return []
        if st == HOLD_CLOSE:
            if self._at_target(s):
                self._go(HOLD, s.t_s)
            return []
        if st == HOLD:
            if s.t_s - (self.entered_s or s.t_s) >= c.hold_s:
                self._go(SLOW_GRIP, s.t_s)
                return [self._position(self.contact_aperture_m - c.slow_fraction * self.squeeze_depth_m)]
            return []
        if st in (SLOW_GRIP, FAST_GRIP):
            if self._at_target(s):
                slide, speed = (SLOW_SLIDE, c.slow_speed_m_s) if st == SLOW_GRIP else (FAST_SLIDE, c.fast_speed_m_s)
                self._go(slide, s.t_s)
                self.move_end_s = s.t_s + c.slide_m / speed + c.settle_s
                return [ExploreCommand("down", c.slide_m, speed)]
            return []
        if st in (SLOW_SLIDE, FAST_SLIDE):
            if s.t_s >= self.move_end_s:
                self._go(SLOW_RELEASE if st == SLOW_SLIDE else FAST_RELEASE, s.t_s)
                return [self._position(self.contact_aperture_m + c.release_gap_m)]
            return []
        if st in (SLOW_RELEASE, FAST_RELEASE):
            if np.isnan(self.move_end_s):
                if self._at_target(s):  # released: back up to where the slide started
                    self.move_end_s = s.t_s + c.slide_m / c.fast_speed_m_s + c.settle_s
                    return [ExploreCommand("up", c.slide_m, c.fast_speed_m_s)]
            elif s.t_s >= self.move_end_s:
                if st == FAST_RELEASE:
                    self._go(DONE, s.t_s)
                    return [self._position(c.open_m)]
                self._go(FAST_GRIP, s.t_s)
                return [self._position(self.contact_aperture_m - c.fast_fraction * self.squeeze_depth_m)]
            return []
        return []

    def _centred(self, s: ExploreSample) -> list[ExploreCommand]:
        self.centred = True
        self._go(TAP_OPEN, s.t_s)  # open a little, then the Tap
        self._issued = True
        self._tap_pending = True
        return [self._position(s.aperture_m + self.cfg.center_backoff_m)]

    def _recentre(self, s: ExploreSample) -> list[ExploreCommand]:
        c = self.cfg
        self.center_tries += 1
        if self.last_first_finger is not None and self.first_finger != self.last_first_finger:
            self.center_step_m = max(c.center_min_step_m, self.center_step_m / 2)  # overshot: bisect
        self.last_first_finger = self.first_finger
        if self.center_tries > c.max_center_tries:
            self.failures.append(f"centring: fingers not together after {c.max_center_tries} tries")
            return self._centred(s)
        self._go(CENTER_OPEN, s.t_s)
        self._issued = True
        return [self._position(s.aperture_m + c.center_backoff_m)]
