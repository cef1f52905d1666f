"""Grasp controllers of seed 000 (Chitta et al.), as pure functions of the gripper's state → a command.

The switching controller (eq. 15) approaches at a target velocity while no contact force is sensed, then holds a
probing force. The pure velocity and pure force controllers are beside it for the comparison of Fig. 6 vs Fig. 7.
All of them read only the state they are given (device time included), so they behave the same at any loop rate
or simulation speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

CommandMode = Literal["velocity", "effort", "position"]


@dataclass(frozen=True)
class GripperSample:
    """What the controllers see: device time, finger opening and its rate, the per-finger contact forces, and the
    grip force the motor itself reports applying (its current or load estimate; 0 when the gripper has none)."""

    t_s: float
    position_m: float
    velocity_m_s: float
    finger_forces_n: tuple[float, ...]
    effort_n: float = 0.0

    @property
    def contact_force_n(self) -> float:
        """The force both fingers agree on: the smaller of the per-finger forces (seed 000 requires both)."""
        return min(self.finger_forces_n) if self.finger_forces_n else 0.0


@dataclass(frozen=True)
class GripperCommand:
    mode: CommandMode
    value: float  # m/s (velocity, negative closes), N (effort), m (position)
    effort_limit_n: float  # the force the motor may use while executing it


@dataclass(frozen=True)
class VelocityGrasp:
    """Pure velocity control: close at ``velocity_m_s`` whatever happens (crushes soft objects on contact)."""

    velocity_m_s: float = 0.01
    effort_limit_n: float = 100.0

    def command(self, s: GripperSample) -> GripperCommand:
        return GripperCommand("velocity", -abs(self.velocity_m_s), self.effort_limit_n)


@dataclass(frozen=True)
class ForceGrasp:
    """Pure force control: command the probing force from the start (high impact force on rigid objects)."""

    force_n: float = 20.0

    def command(self, s: GripperSample) -> GripperCommand:
        return GripperCommand("effort", self.force_n, self.force_n)


@dataclass(frozen=True)
class SwitchingGrasp:
    """Velocity → force switching grasp (seed 000 eq. 15).

    Approaches at ``velocity_m_s`` with the motor's effort limited to the probing force, so that the impact never
    pushes harder than the probe; once both fingers sense more than ``contact_threshold_n`` it switches, and stays
    switched, to force control. The switch is seamless, as the seed's is: the commanded grip force starts at what the
    motor applied at the switch (``GripperSample.effort_n``) and rises to ``force_n`` over ``force_rise_s`` of device
    time. A step to the full probe instead would hit the compliant drive train like a small impact (the rotor
    accelerates into it and the train's spring and loss push the fingers past the probe). ``switched_at_s`` is the
    device time of the switch (None before it).
    """

    velocity_m_s: float = 0.01
    force_n: float = 20.0
    contact_threshold_n: float = 0.3
    #: "close gently" (§II-E): long against the drive train's period (tens of ms), short against a squeeze (~1 s)
    force_rise_s: float = 0.2
    switched_at_s: float | None = None
    effort_at_switch_n: float = 0.0

    def step(self, s: GripperSample) -> tuple[GripperCommand, "SwitchingGrasp"]:
        ctl = self
        if ctl.switched_at_s is None and s.contact_force_n > self.contact_threshold_n:
            ctl = replace(self, switched_at_s=s.t_s, effort_at_switch_n=min(max(s.effort_n, 0.0), self.force_n))
        if ctl.switched_at_s is None:
            return GripperCommand("velocity", -abs(self.velocity_m_s), self.force_n), ctl
        rise = 1.0 if self.force_rise_s <= 0.0 else min(1.0, (s.t_s - ctl.switched_at_s) / self.force_rise_s)
        e0 = ctl.effort_at_switch_n
        return GripperCommand("effort", e0 + (self.force_n - e0) * rise, self.force_n), ctl


@dataclass(frozen=True)
class WristRoll:
    """Side-to-side roll of the wrist at ``frequency_hz`` (seed 000 §III: about 0.6 Hz) around ``centre_rad``.

    ``profile`` "sine": a sinusoid. "back_and_forth": from one side to the other at a constant rate, reversing at
    ``max_acceleration_rad_s2`` (what a joint commanded side to side does; give it the arm's limit, e.g.
    ``scene.ArmModel.MAX_ACCELERATION_RAD_S2``; jerk limits are not modelled): seed 000 sees "a spike ... whenever
    the direction of rotation undergoes a change". Both pass the centre rising at t = start_s, at full rate, unless
    ``ramp_s`` > 0: then the swing grows from nothing over the first ``ramp_s`` (a raised-cosine envelope), so the
    wrist starts from rest, as an arm does, instead of jumping to the full rate (a jerk the grip feels as a
    transient, the weight's, not the contents')."""

    frequency_hz: float = 0.6
    amplitude_rad: float = 0.8
    centre_rad: float = 0.0
    profile: str = "sine"
    max_acceleration_rad_s2: float = 20.0
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        if self.profile not in ("sine", "back_and_forth"):
            raise ValueError(f"WristRoll profile must be 'sine' or 'back_and_forth', got {self.profile!r}")
        if self.profile == "back_and_forth" and self._cruise_rad_s() is None:
            need = 32.0 * self.amplitude_rad * self.frequency_hz ** 2
            raise ValueError(f"a ±{self.amplitude_rad} rad roll at {self.frequency_hz} Hz needs at least {need:.1f} "
                             f"rad/s² to reverse, got max_acceleration_rad_s2={self.max_acceleration_rad_s2}")

    def _cruise_rad_s(self) -> float | None:
        """Constant rate of the back-and-forth profile: each half period covers 2·amplitude, accelerating at the
        limit over v/a at either end, so v·(T/2 - v/a) = 2·amplitude."""
        a, half = self.max_acceleration_rad_s2, 0.5 / self.frequency_hz
        disc = (a * half) ** 2 - 8.0 * a * self.amplitude_rad
        return None if disc < 0.0 or a <= 0.0 else (a * half - math.sqrt(disc)) / 2.0

    def angle_rad(self, t_s: float, start_s: float = 0.0) -> float:
        return self.centre_rad + self._envelope(t_s - start_s) * self._swing_rad(t_s, start_s)

    def _envelope(self, t_s: float) -> float:
        if self.ramp_s <= 0.0 or t_s >= self.ramp_s:
            return 1.0
        return 0.5 * (1.0 - math.cos(math.pi * max(t_s, 0.0) / self.ramp_s))

    def _swing_rad(self, t_s: float, start_s: float) -> float:
        if self.profile == "sine":
            return self.amplitude_rad * math.sin(2.0 * math.pi * self.frequency_hz * (t_s - start_s))
        v, a, half = self._cruise_rad_s() or 0.0, self.max_acceleration_rad_s2, 0.5 / self.frequency_hz
        # phase within a full period, 0 at the start of a rising half (at -amplitude); the centre is a quarter on
        ph = (t_s - start_s + half / 2.0) % (2.0 * half)
        sign = 1.0 if ph < half else -1.0
        tau = ph if ph < half else ph - half
        t_acc = v / a
        if tau < t_acc:
            rel = 0.5 * a * tau * tau
        elif tau < half - t_acc:
            rel = 0.5 * a * t_acc * t_acc + v * (tau - t_acc)
        else:
            rel = 2.0 * self.amplitude_rad - 0.5 * a * (half - tau) ** 2
        return sign * (rel - self.amplitude_rad)
