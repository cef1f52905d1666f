"""One grasp trial over the bus (seed 000 §II-E): open, close with a controller from ``control.grasp`` until the
fingers come to rest, hold briefly, open. The loop runs on the device's own time: every decision reads the newest
state's device timestamp, never the wall clock, so a trial is the same at 1x and at --fast.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from touchstack.control.grasp import ForceGrasp, GripperCommand, SwitchingGrasp, VelocityGrasp
from touchstack.perception.container import GraspFeatures, NoContactError, grasp_features

from .gripper_client import GripperClient

ControllerName = Literal["hybrid", "force", "velocity"]


@dataclass(frozen=True)
class TrialConfig:
    controller: ControllerName = "hybrid"
    force_n: float = 20.0
    #: seed 000 closes "slowly" until contact: the impact then adds little to the probing force
    approach_velocity_m_s: float = 0.01
    contact_threshold_n: float = 0.3
    rest_velocity_m_s: float = 0.001
    #: the fingers count as at rest after |ṗ| < rest_velocity for this long (device time)
    rest_window_s: float = 0.3
    #: the seed waits "a small interval" at rest before opening
    hold_s: float = 0.3
    #: give up on a trial after this much device time
    max_trial_s: float = 12.0


@dataclass
class TrialOutcome:
    features: GraspFeatures | None
    peak_force_n: float
    #: the sensed force once at rest: what the fingertip sensors read of the probe (their calibration included)
    steady_force_n: float
    signals: dict[str, np.ndarray]
    sim_s: float
    #: device time from the state that triggered the switch to the first state after the switch took effect
    switch_latency_s: float | None
    #: wall time the app took from a state's arrival to the command being acknowledged
    command_latency_s: list[float] = field(default_factory=list)
    error: str = ""


def _controller(cfg: TrialConfig) -> SwitchingGrasp | ForceGrasp | VelocityGrasp:
    if cfg.controller == "hybrid":
        return SwitchingGrasp(cfg.approach_velocity_m_s, cfg.force_n, cfg.contact_threshold_n)
    if cfg.controller == "force":
        return ForceGrasp(cfg.force_n)
    return VelocityGrasp(cfg.approach_velocity_m_s, cfg.force_n)


def open_fully(client: GripperClient, open_m: float, timeout_s: float = 30.0) -> None:
    client.call("position", open_m)
    client.wait_until(lambda s: s.position_m >= open_m - 0.0015 and abs(s.velocity_m_s) < 0.002, timeout_s)


def run_trial(client: GripperClient, cfg: TrialConfig, open_m: float, *, keep_grip: bool = False) -> TrialOutcome:
    """One grasp; ``keep_grip`` leaves the fingers squeezing at the end (to carry the object on)."""
    open_fully(client, open_m)
    rec = client.start_recording()
    ctl = _controller(cfg)
    last: GripperCommand | None = None
    t0: float | None = None
    rest_since: float | None = None
    switched_state_t: float | None = None
    switch_latency: float | None = None
    cmd_lat: list[float] = []
    error = ""
    try:
        while True:
            s = client.wait_update()
            arrived = time.perf_counter()
            t0 = s.t_s if t0 is None else t0
            if switched_state_t is not None and switch_latency is None and s.t_s > switched_state_t:
                switch_latency = s.t_s - switched_state_t
            if isinstance(ctl, SwitchingGrasp):
                cmd, ctl = ctl.step(s)
            else:
                cmd = ctl.command(s)
            settled = cmd == last  # the controller's set point holds (a force still rising is not rest)
            if not settled:
                if last is not None and cmd.mode != last.mode:
                    switched_state_t = s.t_s
                client.send(cmd)
                cmd_lat.append(time.perf_counter() - arrived)
                last = cmd
            in_contact = s.contact_force_n > cfg.contact_threshold_n
            if settled and in_contact and abs(s.velocity_m_s) < cfg.rest_velocity_m_s:
                rest_since = s.t_s if rest_since is None else rest_since
                if s.t_s - rest_since >= cfg.rest_window_s + cfg.hold_s:
                    break
            else:
                rest_since = None
            if s.t_s - t0 > cfg.max_trial_s:
                error = f"no rest within {cfg.max_trial_s} s of device time"
                break
    finally:
        client.stop_recording()
        if not keep_grip or error:
            client.call("stop")
    sig = rec.arrays()
    f = sig["force_n"]
    peak = float(np.max(f.mean(axis=1))) if f.size else 0.0  # net grip force the fingers feel
    features = None
    if not error:
        try:
            features = grasp_features(sig["t_s"], sig["position_m"], f, contact_threshold_n=cfg.contact_threshold_n,
                                      velocity_threshold_m_s=cfg.rest_velocity_m_s)
        except NoContactError as e:
            error = str(e)
    sim = float(sig["t_s"][-1] - sig["t_s"][0]) if len(sig["t_s"]) > 1 else 0.0
    # the sensed probe: the median over the rest window the trial ended with (one sample would carry the taxels'
    # noise and the object's settling into the ratio)
    t = sig["t_s"]
    window = t >= (t[-1] - cfg.rest_window_s - cfg.hold_s) if len(t) else np.zeros(0, bool)
    steady = float(np.median(f[window].mean(axis=1))) if f.size and window.any() else 0.0
    return TrialOutcome(features, peak, steady, sig, sim, switch_latency, cmd_lat, error)
