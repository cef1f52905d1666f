"""One seed-001 exploration trial over the bus: the BioTac node's frames drive :class:`control.exploration.Explorer`,
whose commands go to the jaw's gripper node (``.../cmd/position|velocity``) and to the arm (the rig's stage:
``translate`` for the centring shift and the slides). The loop steps on every BioTac frame, timed by the jaw servo's
device time.

Recorded per BioTac frame: both sensors' raw counts (PDC, 22 PAC samples, TDC, TAC, 19 electrodes), the controller
state, the jaw aperture and the hand height, on the jaw servo's device time (see :func:`run_exploration` for why not
the BioTac driver's), resampled to 100 Hz. The hand height (the rig's clock, read through the stage) is put on the
servo clock by the median offset of the two times seen together (both advance at simulation rate).
"""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import zenoh

from touchstack.control.exploration import ExploreCommand, ExploreConfig, Explorer, ExploreSample

from . import bus, messages
from .gripper_client import GripperClient
from .mapping import BIOTAC_HAND

N_PAC = 22
N_EL = 19
PRECONTACT_S = 0.5  # frames at rest, fingers open, before the controller starts: the zeroing means
STALE_FRAMES = 300


class BioTacStream:
    """Subscribes to ``<rig>/<device>/biotac`` and hands out complete two-sensor frames in device-time order."""

    def __init__(self, session: zenoh.Session, rig: str, device: str, sensors: int = 2) -> None:
        self.sensors = sensors
        self.frames: "queue.Queue[tuple[float, np.ndarray]]" = queue.Queue()
        self._pending: dict[float, dict[int, np.ndarray]] = {}
        self._lock = threading.Lock()
        self.latest_t_s = float("nan")
        self.gaps = bus.GapCounter()
        self._sub = session.declare_subscriber(bus.stream_key(rig, device, "biotac"), self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        att = sample.attachment
        if att is not None:
            seq, _ = bus.unpack_attachment(att.to_bytes())
            self.gaps.feed(str(sample.key_expr), seq)
        hand = messages.decode(sample.payload.to_bytes(), BIOTAC_HAND)
        t = round(messages.time_s(hand.header.stamp), 6)
        with self._lock:
            slot = self._pending.setdefault(t, {})
            for d in hand.bt_data:
                # one row per sensor: pdc, 22 pac, tdc, tac, 19 electrodes (raw counts; -1 = missing sample)
                pac = np.asarray(d.pac_data, float)[:N_PAC]
                pac = np.pad(pac, (0, N_PAC - len(pac)), constant_values=np.nan)
                el = np.asarray(d.electrode_data, float)[:N_EL]
                el = np.pad(el, (0, N_EL - len(el)), constant_values=np.nan)
                slot[int(d.bt_position)] = np.r_[d.pdc_data, pac, d.tdc_data, d.tac_data, el]
            if len(slot) >= self.sensors:
                del self._pending[t]
                for old in [k for k in self._pending if k < t]:  # a sensor's half that never came: drop the frame
                    del self._pending[old]
                self.latest_t_s = t
                self.frames.put((t, np.stack([slot[i] for i in sorted(slot)[: self.sensors]])))

    def get(self, timeout_s: float = 5.0) -> tuple[float, np.ndarray]:
        try:
            return self.frames.get(timeout=timeout_s)
        except queue.Empty:
            raise TimeoutError(f"no BioTac frame within {timeout_s} s (is the biotac node running?)") from None

    def drain(self) -> None:
        while not self.frames.empty():
            self.frames.get_nowait()

    def close(self) -> None:
        self._sub.undeclare()


@dataclass
class ExploreRecording:
    """One trial on the BioTac clock: ``frames`` (n, 2, 43) raw counts per sensor (pdc, pac×22, tdc, tac, el×19)."""

    t_s: np.ndarray
    frames: np.ndarray
    state: np.ndarray
    aperture_m: np.ndarray
    height_m: np.ndarray
    n_precontact: int
    centre_tries: int
    centred: bool
    squeeze_depth_m: float
    failures: list[str] = field(default_factory=list)
    sim_s: float = 0.0
    #: BioTac driver time elapsed per second of servo (physics) time over the trial (1.0 = the host kept up)
    bt_clock_ratio: float = float("nan")


def _to_bt_clock(t_bt: np.ndarray, pairs: list[tuple[float, float]], t_other: np.ndarray,
                 values: np.ndarray) -> np.ndarray:
    """Values sampled on another clock, interpolated onto ``t_bt`` (the trial clock) via the median offset of
    (trial time, other time) pairs seen together."""
    if len(t_other) == 0:
        return np.full(len(t_bt), np.nan)
    offset = float(np.median([a - b for a, b in pairs])) if pairs else 0.0
    order = np.argsort(t_other)
    return np.interp(t_bt - offset, t_other[order], values[order])


class HandPoller(threading.Thread):
    """Reads the hand position through the stage (``describe``) while a trial runs: (rig time, z) samples and the
    servo time seen at each reply, for the clock offset."""

    def __init__(self, lab: Any, stream: BioTacStream, client: GripperClient, period_s: float = 0.05) -> None:
        super().__init__(daemon=True)
        self.lab, self.stream, self.client, self.period_s = lab, stream, client, period_s
        self.samples: list[tuple[float, float]] = []
        self.pairs: list[tuple[float, float]] = []
        self._halt = threading.Event()

    def run(self) -> None:
        while not self._halt.is_set():
            r = self.lab.scene("describe")
            t_sim, z = float(r["t_s"]), float(r["hand_position_m"][2])
            self.samples.append((t_sim, z))
            g = self.client.sample()
            if g is not None:
                self.pairs.append((g.t_s, t_sim))
            self._halt.wait(self.period_s)

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=5)


def execute(cmd: ExploreCommand, client: GripperClient, lab: Any, finger0_world_x: float) -> None:
    """Send one controller command: jaw commands to the gripper node, arm motions to the stage."""
    if cmd.kind == "position":
        client.call("position", cmd.value)
    elif cmd.kind == "velocity":
        client.call("velocity", cmd.value)
    elif cmd.kind == "stop":
        client.call("stop")
    elif cmd.kind == "shift":
        lab.scene("translate", offset_m=[finger0_world_x * cmd.value, 0.0, 0.0],
                  duration_s=abs(cmd.value) / cmd.speed_m_s)
    elif cmd.kind in ("down", "up"):
        dz = -cmd.value if cmd.kind == "down" else cmd.value
        lab.scene("translate", offset_m=[0.0, 0.0, dz], duration_s=cmd.value / cmd.speed_m_s)
    else:
        raise ValueError(f"unknown exploration command {cmd.kind!r}")


def spread_ties(t_s: np.ndarray) -> np.ndarray:
    """Frames that arrived while the servo time stood still (the host fell behind and read several BioTac frames
    under one joint state) spread evenly up to the next servo time, so resampling keeps every frame instead of
    letting ties hide all but one (a squeeze's peak among them). Non-decreasing input; the last run keeps its time."""
    out = np.asarray(t_s, float).copy()
    i, n = 0, len(out)
    while i < n:
        j = i
        while j + 1 < n and out[j + 1] == out[i]:
            j += 1
        if j > i and j + 1 < n:
            out[i:j + 1] = out[i] + (out[j + 1] - out[i]) * np.arange(j + 1 - i) / (j + 1 - i)
        i = j + 1
    return out


def _resample(t_s: np.ndarray, x: np.ndarray, grid: np.ndarray, nearest: bool = False) -> np.ndarray:
    """Columns of ``x`` (rows at ``t_s``) on ``grid``: linear, or the nearest earlier row (PAC blocks, labels)."""
    if nearest:
        idx = np.clip(np.searchsorted(t_s, grid, side="right") - 1, 0, len(t_s) - 1)
        return x[idx]
    flat = x.reshape(len(x), -1)
    out = np.stack([np.interp(grid, t_s, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return out.reshape((len(grid),) + x.shape[1:])


def run_exploration(client: GripperClient, stream: BioTacStream, lab: Any, cfg: ExploreConfig,
                    finger0_world_x: float = -1.0, max_trial_s: float = 150.0,
                    frame_rate_hz: float = 100.0, effort_limit_n: float = 12.0) -> ExploreRecording:
    """Open, rest ``PRECONTACT_S`` (the zeroing means), then run the EP controller to the end. ``finger0_world_x``:
    the world x direction in which BioTac 0's finger lies from the gripper centre (the shift's sign).

    Clock: the jaw servo's device time (its Realtime Tick advances with the physics). The BioTac driver stamps frames
    by its own sampling schedule, which assumes back-to-back SPI batches; when the host falls behind a rig that does
    not wait for it, that schedule runs slower than the physics (``bt_clock_ratio`` records by how much). So each
    frame is stamped with the servo time current when it arrives, and the trial is resampled onto a uniform
    ``frame_rate_hz`` grid of servo time (PAC blocks and states: the nearest earlier frame). The jaw's torque is
    capped at ``effort_limit_n`` of grip force (a late command must not crush the object or the skin)."""
    client.call("effort_limit", effort_limit_n)
    client.call("position", cfg.open_m)
    client.wait_until(lambda s: s.position_m >= cfg.open_m - 0.002 and abs(s.velocity_m_s) < 0.002, 30.0)
    stream.drain()
    rec = client.start_recording()
    poller = HandPoller(lab, stream, client)
    poller.start()
    ctl = Explorer(cfg)
    ts: list[float] = []
    bt_ts: list[float] = []
    rows: list[np.ndarray] = []
    states: list[str] = []
    pre: list[np.ndarray] = []
    t0: float | None = None
    stale = 0
    try:
        while not ctl.done:
            t_bt, fr = stream.get()
            g = client.sample()
            if g is None:
                continue
            # the trial clock is the servo's: if its state stops advancing, device time stands still and no
            # controller timeout could fire, so give up after STALE_FRAMES BioTac frames without a new state
            stale = stale + 1 if ts and g.t_s <= ts[-1] else 0
            if stale > STALE_FRAMES:
                raise TimeoutError(f"{client.device}: no new joint state during {STALE_FRAMES} BioTac frames "
                                   "(is the gripper node running?)")
            t = max(g.t_s, ts[-1]) if ts else g.t_s
            t0 = t if t0 is None else t0
            ts.append(t)
            bt_ts.append(t_bt)
            rows.append(fr)
            if t - t0 < PRECONTACT_S:
                pre.append(fr[:, 0])
                states.append("PRECONTACT")
                continue
            zero = np.mean(pre, axis=0) if pre else fr[:, 0]
            pdc = fr[:, 0] - zero
            s = ExploreSample(t, g.position_m, g.velocity_m_s, (float(pdc[0]), float(pdc[1])))
            for cmd in ctl.step(s):
                execute(cmd, client, lab, finger0_world_x)
            states.append(ctl.state)
            if t - t0 > max_trial_s:
                ctl.failures.append(f"trial longer than {max_trial_s} s of device time")
                break
    finally:
        poller.stop()
        client.stop_recording()
    t_arr = spread_ties(np.asarray(ts))
    grid = np.arange(t_arr[0], t_arr[-1], 1.0 / frame_rate_hz)
    frames = np.asarray(rows)
    n_pre = int(np.searchsorted(grid, t_arr[0] + PRECONTACT_S))
    out_frames = _resample(t_arr, frames, grid)
    out_frames[:, :, 1:1 + N_PAC] = _resample(t_arr, frames[:, :, 1:1 + N_PAC], grid, nearest=True)
    state = _resample(t_arr, np.asarray(states), grid, nearest=True)
    r_t, r_pos = np.asarray(rec.t_s), np.asarray(rec.position_m)
    aperture = np.interp(grid, r_t, r_pos) if len(r_t) else np.full(len(grid), np.nan)
    hz = np.asarray(poller.samples) if poller.samples else np.zeros((0, 2))
    height = _to_bt_clock(grid, poller.pairs, hz[:, 0], hz[:, 1])
    span = t_arr[-1] - t_arr[0]
    ratio = float((bt_ts[-1] - bt_ts[0]) / span) if span > 0 else float("nan")
    return ExploreRecording(grid, out_frames, state, aperture, height, max(1, n_pre), ctl.center_tries, ctl.centred,
                            ctl.squeeze_depth_m, list(ctl.failures), float(span), ratio)


def to_trial_recording(r: ExploreRecording, meta: dict[str, str] | None = None) -> Any:
    """The perception layer's TrialRecording (zeroed by the pre-contact means, as §4.1)."""
    from touchstack.perception import haptic_static as hs

    fingers = []
    for k in range(r.frames.shape[1]):
        f = r.frames[:, k]
        fingers.append(hs.FingerSignals(pdc=f[:, 0], pac=f[:, 1:1 + N_PAC], tdc=f[:, 1 + N_PAC],
                                        tac=f[:, 2 + N_PAC], electrodes=f[:, 3 + N_PAC:3 + N_PAC + N_EL]))
    tr = hs.TrialRecording(tuple(fingers), aperture_m=r.aperture_m, height_m=r.height_m, state=r.state,
                           meta=dict(meta or {}))
    return hs.zero_by_precontact(tr, max(1, r.n_precontact))
