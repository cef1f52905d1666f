"""The EP controller (control/exploration.py) against a plain-array plant: a parallel gripper whose aperture follows
position and velocity commands, an object of known width, stiffness and placement error, PDC proportional to each
finger's indentation. Everything on the plant's own 100 Hz clock."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from touchstack.control import exploration as ex


@dataclass
class Plant:
    width_m: float = 0.05
    offset_m: float = 0.004  # object centre toward finger 0 (+) of the gripper centre
    counts_per_m: float = 1.0e5  # zeroed PDC per metre of indentation (1 count per 10 um)
    dt_s: float = 0.01
    aperture_m: float = 0.095
    v_m_s: float = 0.0
    centre_m: float = 0.0  # gripper centre along the closing axis (+ toward finger 0)
    z_m: float = 0.0
    mode: str = "velocity"
    target: float = 0.0
    max_v_m_s: float = 0.1
    stop_indent_m: float = 0.003  # the object stops the jaws beyond this indentation per side
    pdc_delay_ticks: int = 0  # the PDC the controller sees is this many ticks old (sensor and bus latency)
    _indents: list[tuple[float, float]] = field(default_factory=list)
    moves: list[tuple[float, float, float]] = field(default_factory=list)  # (t_end, d centre rate, d z rate)
    t_s: float = 0.0
    log: list[ex.ExploreCommand] = field(default_factory=list)

    def fingers(self) -> tuple[float, float]:
        # finger 0 at centre + a/2, finger 1 at centre - a/2; object faces at offset +- w/2
        i0 = (self.offset_m + self.width_m / 2) - (self.centre_m + self.aperture_m / 2)
        i1 = (self.centre_m - self.aperture_m / 2) - (self.offset_m - self.width_m / 2)
        return max(i0, 0.0), max(i1, 0.0)

    def apply(self, cmds: list[ex.ExploreCommand]) -> None:
        for c in cmds:
            self.log.append(c)
            if c.kind == "position":
                self.mode, self.target = "position", c.value
            elif c.kind == "velocity":
                self.mode, self.target = "velocity", c.value
            elif c.kind == "shift":
                self.moves.append((self.t_s + abs(c.value) / c.speed_m_s, np.sign(c.value) * c.speed_m_s, 0.0))
            elif c.kind in ("down", "up"):
                sgn = -1.0 if c.kind == "down" else 1.0
                self.moves.append((self.t_s + c.value / c.speed_m_s, 0.0, sgn * c.speed_m_s))

    def tick(self) -> ex.ExploreSample:
        if self.mode == "velocity":
            v = self.target
        else:
            v = float(np.clip((self.target - self.aperture_m) / 0.05, -self.max_v_m_s, self.max_v_m_s))
        # the object (stiff beyond stop_indent_m of indentation per side) stops the jaws
        i0, i1 = self.fingers()
        if v < 0 and min(i0, i1) > self.stop_indent_m:
            v = 0.0
        self.aperture_m += v * self.dt_s
        self.v_m_s = v
        for t_end, dc, dz in list(self.moves):
            if self.t_s < t_end:
                self.centre_m += dc * self.dt_s
                self.z_m += dz * self.dt_s
            else:
                self.moves.remove((t_end, dc, dz))
        self.t_s += self.dt_s
        self._indents.append(self.fingers())
        i0, i1 = self._indents[max(0, len(self._indents) - 1 - self.pdc_delay_ticks)]
        return ex.ExploreSample(self.t_s, self.aperture_m, v, (i0 * self.counts_per_m, i1 * self.counts_per_m))


def run(plant: Plant, cfg: ex.ExploreConfig, max_s: float = 120.0) -> tuple[ex.Explorer, list[str], list[float]]:
    ctl = ex.Explorer(cfg)
    states, z = [], []
    while not ctl.done and plant.t_s < max_s:
        s = plant.tick()
        plant.apply(ctl.step(s))
        states.append(ctl.state)
        z.append(plant.z_m)
    return ctl, states, z


@pytest.mark.parametrize("offset_m", [0.006, -0.004, 0.0])
def test_centring_brings_both_fingers_together(offset_m: float) -> None:
    plant = Plant(offset_m=offset_m)
    ctl, states, _ = run(plant, ex.ExploreConfig(hold_s=1.0))
    assert ctl.done and not ctl.failures, ctl.failures
    assert ctl.centred
    # centred within what "together" allows: the jaws close at v/2 each, so |offset| <= v/2 * together_s
    cfg = ctl.cfg
    assert abs(plant.centre_m - offset_m) <= cfg.center_velocity_m_s / 2 * cfg.together_s + 1e-4
    shifts = [c for c in plant.log if c.kind == "shift"]
    assert (len(shifts) > 0) == (abs(offset_m) > cfg.center_velocity_m_s / 2 * cfg.together_s)
    if shifts:
        assert np.sign(shifts[0].value) == np.sign(offset_m)  # toward the finger that touched first


def test_ep_sequence_and_segments() -> None:
    plant = Plant(offset_m=0.0)
    cfg = ex.ExploreConfig(hold_s=10.0)
    ctl, states, z = run(plant, cfg)
    assert ctl.done and not ctl.failures, ctl.failures
    order = [s for i, s in enumerate(states) if i == 0 or states[i - 1] != s]
    eps = [s for s in order if s in ex.EP_STATES]
    assert eps == list(ex.EP_STATES)  # each EP once, in the seed's order
    assert order.index(ex.TAP_CLOSE) < order.index(ex.SQUEEZE)
    st = np.array(states)
    hold_frames = int(np.sum(st == ex.HOLD))
    assert hold_frames * plant.dt_s == pytest.approx(cfg.hold_s, abs=0.02)
    # the slides: 1 cm/s and 2.5 cm/s down over slide_m
    downs = [c for c in plant.log if c.kind == "down"]
    assert [d.speed_m_s for d in downs] == [0.01, 0.025] and all(d.value == cfg.slide_m for d in downs)
    zs = np.array(z)
    slow = zs[st == ex.SLOW_SLIDE]
    assert slow.max() - slow.min() == pytest.approx(cfg.slide_m, abs=0.002)
    assert abs(zs[-1]) < 0.002  # back at the start height


def test_squeeze_stops_at_the_pdc_setpoint_and_grips_scale_with_its_depth() -> None:
    plant = Plant(offset_m=0.0, counts_per_m=2.0e5)
    cfg = ex.ExploreConfig(hold_s=0.5, pdc_setpoint_counts=80.0)
    ctl, states, _ = run(plant, cfg)
    assert ctl.done and not ctl.failures, ctl.failures
    # at the set point the indentation per side is setpoint / gain; both fingers share the depth
    assert ctl.squeeze_depth_m == pytest.approx(2 * 80.0 / 2.0e5, abs=2.5e-4)
    grips = [c.value for c in plant.log if c.kind == "position"]
    slow_target = ctl.contact_aperture_m - cfg.slow_fraction * ctl.squeeze_depth_m
    fast_target = ctl.contact_aperture_m - cfg.fast_fraction * ctl.squeeze_depth_m
    hold_target = ctl.contact_aperture_m - cfg.hold_fraction * ctl.squeeze_depth_m
    for t in (hold_target, slow_target, fast_target):
        assert any(abs(g - t) < 1e-9 for g in grips)
    assert cfg.fast_fraction == pytest.approx(cfg.slow_fraction / 2)  # seed: half the contact strength


def test_a_missing_object_times_out_instead_of_running_forever() -> None:
    plant = Plant(width_m=0.0, offset_m=0.0)  # nothing between the fingers
    ctl, _, _ = run(plant, ex.ExploreConfig(stage_timeout_s=3.0), max_s=30.0)
    assert ctl.done and ctl.failures and "CENTER_CLOSE" in ctl.failures[0]


def test_contact_threshold_and_setpoint_fit_real_biotac_recordings() -> None:
    """On the real biotac_penn recordings (zeroed by the first 0.5 s, as the app does): rest noise stays far below
    the contact threshold, every finger crosses it, and every squeeze goes past the default PDC set point, so the
    Squeeze state ends on a real sensor too."""
    from pathlib import Path

    cfg = ex.ExploreConfig()
    files = sorted(Path("/work/shared/data/biotac_penn").glob("*.npz"))
    assert len(files) == 5
    n = 0
    for f in files:
        with np.load(f) as z:
            for t in sorted({k.split("__")[0] for k in z.files}):
                for i in (0, 1):
                    pdc = z[f"{t}__finger_{i}__pdc"].astype(float)
                    zp = pdc - pdc[:50].mean()
                    assert np.abs(zp[50:500]).max() < cfg.contact_counts / 3, t  # 4.5 s at rest before contact
                    touch = np.flatnonzero(zp > cfg.contact_counts)
                    assert len(touch) and touch[0] > 500, t
                    assert zp[touch[0]:].max() >= cfg.pdc_setpoint_counts, t
                n += 1
    assert n >= 70


def test_the_tap_opens_until_contact_is_lost_on_a_soft_object() -> None:
    """A fast Tap sinks deeper into a soft object (denim on the rig: 12 mm) than the small opening that follows it;
    the controller opens on until both fingers are free instead of waiting at a target inside the object."""
    plant = Plant(offset_m=0.0, stop_indent_m=0.008, pdc_delay_ticks=15)
    cfg = ex.ExploreConfig(hold_s=0.5, stage_timeout_s=5.0)
    ctl, states, _ = run(plant, cfg)
    assert ctl.done and not ctl.failures, ctl.failures
    order = [s for i, s in enumerate(states) if i == 0 or states[i - 1] != s]
    assert [s for s in order if s in ex.EP_STATES] == list(ex.EP_STATES)
    opens = [c.value for c in plant.log if c.kind == "position"]
    assert any(b - a == pytest.approx(cfg.tap_open_m) for a, b in zip(opens, opens[1:]))  # opened on, in steps
