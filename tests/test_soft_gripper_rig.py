"""Seed 004's grasp on the built-in soft-gripper rig: the controller (control/soft_gripper.py) drives the emulated
MX-28 servos through the touchstack driver; contact shows as a load spike on the jaw servo for a rigid and a soft
item, the jaw halts there, the soft fingers close, and the release ends when the load reads zero."""

from __future__ import annotations

from typing import Any

import pytest

from touchstack.control.soft_gripper import GripperCommand, Phase, SoftGripperController, SoftGripperParams
from touchstack.drivers.dynamixel.driver import DynamixelBus, DynamixelOptions
from touchstack.emulators.rig import Rig

JAW, FINGERS = 1, (2, 3)


def _apply(bus: DynamixelBus, cmd: GripperCommand) -> None:
    if cmd.jaw is not None:
        bus.set_profile_velocity_rad_s(JAW, cmd.jaw.velocity_rad_s)
        bus.set_goal_position_rad(JAW, cmd.jaw.position_rad)
    if cmd.fingers is not None:
        for i in FINGERS:
            if cmd.fingers.torque_fraction is not None:
                bus.set_torque_limit_fraction(i, cmd.fingers.torque_fraction)
            bus.set_profile_velocity_rad_s(i, cmd.fingers.velocity_rad_s)
            bus.set_goal_position_rad(i, cmd.fingers.position_rad)


def _run(bus: DynamixelBus, ctrl: SoftGripperController, until: set[Phase], sim_limit_s: float) -> list[Any]:
    trace = []
    t_start = None
    while True:
        st = bus.read_state([JAW])
        t = st.device_time_s
        t_start = t if t_start is None else t_start
        pos, load = float(st.position_rad[0]), float(st.load_fraction[0])
        cmd = ctrl.step(t, pos, load)
        trace.append((t, pos, load, cmd.event))
        _apply(bus, cmd)
        if ctrl.phase in until or t - t_start > sim_limit_s:
            return trace


@pytest.mark.parametrize("item, soft", [("soup", False), ("kale", True)])
def test_grasp_stops_on_load_spike_and_release_ends_at_zero_load(item: str, soft: bool) -> None:
    sets = [f'scene.objects=[{{name="{item}"}}]']
    # below real time: the scene with a deformable item takes ~1 s of CPU per simulated second on a busy 2-core
    # machine, and a physics thread that never sleeps starves this (same-process) driver of the GIL
    with Rig("soft-gripper", seed=0, speed=0.6, sets=sets) as rig:
        with DynamixelBus(rig.port("dxl"), DynamixelOptions(protocol=2.0, baud=1_000_000, ids=(1, 2, 3),
                                                            stream_rate_hz=0, timeout_s=0.3)) as bus:
            bus.sync_write("torque_enable", {1: 1, 2: 1, 3: 1})
            ctrl = SoftGripperController(SoftGripperParams(jaw_open_rad=0.0, jaw_closed_rad=2.8,
                                                           close_velocity_rad_s=1.0, open_velocity_rad_s=0.5))
            t0 = bus.read_state([JAW]).device_time_s
            _apply(bus, ctrl.grasp(t0))
            trace = _run(bus, ctrl, {Phase.HOLDING}, sim_limit_s=6.0)
            assert ctrl.phase is Phase.HOLDING, trace[-5:]
            events = [e for *_, e in trace if e]
            assert events[0] == "contact", events  # a spike, not the end of travel: there is an item
            opening_m = rig.world.scene.gripper.opening_m
            assert ctrl.contact_position_rad is not None and ctrl.contact_position_rad < 2.6
            assert 0.02 < opening_m < 0.13  # the jaws stopped on the item, neither open nor shut
            # the jaw held there: it did not keep closing after the contact
            held = bus.read_state([JAW]).position_rad[0]
            assert held == pytest.approx(ctrl.contact_position_rad, abs=0.15)

            _apply(bus, ctrl.release(bus.read_state([JAW]).device_time_s))
            trace = _run(bus, ctrl, {Phase.RELEASED}, sim_limit_s=8.0)
            assert ctrl.phase is Phase.RELEASED and trace[-1][3] == "released"
            assert abs(trace[-1][2]) <= ctrl.params.zero_load
            # the controlled release opened only as far as needed, not all the way
            assert bus.read_state([JAW]).position_rad[0] > 0.2
