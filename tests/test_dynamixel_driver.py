"""The touchstack Dynamixel driver against the emulated bus (in-process rig, so faults and emulator state are at hand)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest

from touchstack.drivers.dynamixel import codec as c
from touchstack.drivers.dynamixel.driver import (DynamixelBus, DynamixelGripper, DynamixelGripperOptions,
                                                 DynamixelOptions, usb_latency_timer_ms)
from touchstack.drivers.errors import DeviceReportedError, DeviceTimeout, SafetyLimitError
from touchstack.drivers.registry import device_types
from touchstack.emulators.rig import Rig


def _spec(protocol: float, baud: int, ids: list[int], name: str) -> dict[str, Any]:
    return {"name": name, "physics_hz": 1000,
            "devices": {"dxl": {"emulator": "dynamixel-bus", "protocol": protocol, "baud": baud, "ids": ids}}}


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    with Rig(_spec(2.0, 1_000_000, [1, 2, 3], "dxl-drv"), seed=2, speed=1.0) as r:
        yield r


@pytest.fixture()
def bus(rig: Rig) -> Iterator[DynamixelBus]:
    with DynamixelBus(rig.port("dxl"), DynamixelOptions(protocol=2.0, baud=1_000_000, ids=(1, 2, 3))) as b:
        yield b


def _wait(rig: Rig, sim_s: float) -> None:
    rig.wait_until(rig.time_s + sim_s, timeout_s=30)


def test_registered_types() -> None:
    types = device_types()
    assert types["dynamixel-bus"] is DynamixelBus and types["dynamixel-gripper"] is DynamixelGripper


def test_configure_finds_servos_and_models(bus: DynamixelBus) -> None:
    assert sorted(bus.servos) == [1, 2, 3]
    assert {s.table.key for s in bus.servos.values()} == {"mx28-p2"}
    info = bus.info()
    assert info.model == "MX-28" and info.extra["protocol"] == 2 and info.extra["latency_timer_ms"] is None
    assert bus.ping(2) == 30
    assert bus.scan(range(0, 6), retries=2) == {1: 30, 2: 30, 3: 30}


def test_state_frame_in_si_with_device_time(rig: Rig, bus: DynamixelBus) -> None:
    a = bus.read_state()
    _wait(rig, 0.05)
    b = bus.read_state()
    assert a.ids == (1, 2, 3)
    assert b.device_time_s > a.device_time_s
    assert all(abs(x) < 0.05 for x in a.position_rad)  # servos power up near the encoder centre
    assert a.raw["present_position"].shape == (3,)


def test_sync_write_moves_servos_and_sync_read_sees_it(rig: Rig, bus: DynamixelBus) -> None:
    bus.sync_write("torque_enable", {1: 1, 2: 1, 3: 1})
    goals = {1: 2048 + 400, 2: 2048 - 300, 3: 2048 + 900}
    bus.sync_write("goal_position", goals)
    _wait(rig, 1.0)
    got = bus.sync_read("present_position", [1, 2, 3])
    for i, g in goals.items():
        assert abs(got[i] - g) <= 3
    st = bus.read_state()
    assert st.position_rad[2] == pytest.approx(900 * 2 * math.pi / 4096, abs=0.01)


def test_bulk_read_and_write(rig: Rig, bus: DynamixelBus) -> None:
    bus.bulk_write({1: ("profile_velocity", 30), 2: ("led", 1)})
    vals = bus.bulk_read({1: "profile_velocity", 2: "led", 3: "present_input_voltage"})
    assert vals[1] == 30 and vals[2] == 1
    assert 110 <= vals[3] <= 125  # 12 V supply minus droop, in 0.1 V


def test_out_of_range_goal_refused_before_sending(rig: Rig, bus: DynamixelBus) -> None:
    emu: Any = rig.emulator("dxl")
    before = emu.counts["packets"]
    with pytest.raises(SafetyLimitError, match="outside"):
        bus.write(1, "goal_position", 5000)
    with pytest.raises(SafetyLimitError, match="read-only"):
        bus.write(1, "present_position", 10)
    with pytest.raises(SafetyLimitError, match="outside"):
        bus.sync_write("goal_position", {1: 2048, 2: -10})
    assert emu.counts["packets"] == before


def test_eeprom_rule_in_driver_and_servo(bus: DynamixelBus) -> None:
    bus.torque(3, True)
    with pytest.raises(SafetyLimitError, match="torque off"):
        bus.write(3, "return_delay_time", 10)
    # bypass the driver's check: the servo itself refuses with an access error
    it = bus.table(3).item("return_delay_time")
    with pytest.raises(DeviceReportedError) as e:
        bus.transact(3, c.Inst.WRITE, c.write_params(2, it.address, b"\x0a"))
    assert e.value.code & 0x7F == c.Error2.ACCESS


def test_reboot_and_factory_reset(rig: Rig, bus: DynamixelBus) -> None:
    bus.torque(2, True)
    bus.reboot(2)
    _wait(rig, 0.01)
    assert bus.read(2, "torque_enable") == 0
    bus.write(2, "return_delay_time", 20)
    assert bus.read(2, "return_delay_time") == 20
    bus.factory_reset(2)  # keeps id and baud
    assert bus.read(2, "return_delay_time") == 250
    assert bus.ping(2) == 30


def test_corrupted_replies_are_counted_and_retried(rig: Rig, bus: DynamixelBus) -> None:
    before = bus.health.snapshot()
    rig.faults.corrupt("dxl", probability=1.0, count=2)
    assert bus.read(1, "model_number") == 30
    after = bus.health.snapshot()
    assert after["retries"] > before["retries"]
    assert after["protocol_errors"] > before["protocol_errors"]


def test_foreign_bytes_before_a_reply_are_skipped(rig: Rig, bus: DynamixelBus) -> None:
    # a stray servo babbling on the line: the decoder resyncs on the next header
    emu: Any = rig.emulator("dxl")
    emu.ctx.link.write(b"\x00\x55\xff\x13\xff\xff\xfd")
    assert bus.read(3, "id") == 3


def test_missing_servo_times_out_after_retries(bus: DynamixelBus) -> None:
    before = bus.health.snapshot()
    with pytest.raises(DeviceTimeout, match="servo"):
        bus.ping(9)
    after = bus.health.snapshot()
    assert after["timeouts"] - before["timeouts"] == bus.options.retries + 1
    assert after["retries"] - before["retries"] == bus.options.retries


def test_latency_timer_of_a_pty_is_none(rig: Rig) -> None:
    assert usb_latency_timer_ms(rig.port("dxl")) is None


def test_protocol1_bus_state_via_bulk_read() -> None:
    with Rig(_spec(1.0, 57600, [1, 2], "dxl-drv1"), seed=3, speed=1.0) as r:
        with DynamixelBus(r.port("dxl"), DynamixelOptions(protocol=1.0, baud=57600, ids=(1, 2))) as b:
            assert b.ping(1) == 29
            assert b.table(1).key == "mx28-p1"
            b.write(1, "torque_enable", 1)
            b.write(1, "moving_speed", 100)
            b.write(1, "goal_position", 2600)
            r.wait_until(r.time_s + 1.5, timeout_s=30)
            st = b.read_state()
            assert st.ids == (1, 2)
            assert st.position_rad[0] == pytest.approx((2600 - 2048) * 2 * math.pi / 4096, abs=0.01)
            assert b.sync_read("present_position", [1, 2])[1] == pytest.approx(2600, abs=3)
            with pytest.raises(SafetyLimitError):
                b.write(1, "goal_position", 4096)


def test_gripper_on_one_jaw_servo() -> None:
    with Rig(_spec(2.0, 1_000_000, [1], "dxl-grip"), seed=5, speed=1.0) as r:
        opts = DynamixelGripperOptions(protocol=2.0, baud=1_000_000, jaw_id=1, open_position_rad=0.0,
                                       closed_position_rad=1.0, max_opening_m=0.08)
        with DynamixelGripper(r.port("dxl"), opts) as g:
            assert g.read_frame().position_m == pytest.approx(0.08, abs=0.002)  # powered up open (angle 0)
            g.command_position(0.04)
            r.wait_until(r.time_s + 1.0, timeout_s=30)
            assert g.read_frame().position_m == pytest.approx(0.04, abs=0.002)
            with pytest.raises(SafetyLimitError):
                g.command_position(0.2)


def test_x_series_load_is_estimated_from_current() -> None:
    spec = _spec(2.0, 1_000_000, [1], "dxl-xm")
    spec["devices"]["dxl"]["model"] = "XM430-W350"
    with Rig(spec, seed=6, speed=1.0) as r:
        with DynamixelBus(r.port("dxl"), DynamixelOptions(protocol=2.0, baud=1_000_000, ids=(1,))) as b:
            assert b.ping(1) == 1020 and b.table(1).key == "xm430-w350"
            emu: Any = r.emulator("dxl")
            servo = emu.servos[0]
            j = servo.joint
            import pybullet as pb

            pb.createConstraint(j.body, j.joints[0], -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, 0],
                                physicsClientId=j.client)  # horn against a hard stop
            b.write(1, "goal_current", 600)  # current-based position mode would use it; PWM mode caps here
            b.write(1, "torque_enable", 1)
            b.write(1, "goal_position", 3000)
            r.wait_until(r.time_s + 0.3, timeout_s=30)
            st = b.read_state()
            current_a = st.raw["present_load"][0] * 0.00269  # Present Current (126) in 2.69 mA
            assert current_a > 1.5  # stalled near the 2.3 A stall current
            assert st.effort_nm[0] == pytest.approx(current_a * 4.1 / 2.3, rel=0.01)
            assert 0.6 < st.load_fraction[0] <= 1.01


def test_protocol1_soft_gripper_rig_option() -> None:
    with Rig("soft-gripper", seed=0, speed=1.0, sets=["dxl.protocol=1.0", 'scene.objects=[{name="soup"}]']) as r:
        with DynamixelBus(r.port("dxl"), DynamixelOptions(protocol=1.0, baud=1_000_000, ids=(1, 2, 3))) as b:
            assert b.scan(range(1, 4), retries=2) == {1: 29, 2: 29, 3: 29}
            st = b.read_state()
            assert st.ids == (1, 2, 3) and abs(st.position_rad).max() < 0.05


def test_late_replies_of_a_timed_out_read_are_not_taken_for_the_next(rig: Rig, bus: DynamixelBus) -> None:
    """A late 4-byte answer (to an earlier read that timed out) reaches the host just before the real 1-byte answer:
    the driver must skip it. The stale packet is put on the emulated wire from the physics thread as each request
    arrives, ahead of the servo's reply (which waits out its return delay)."""
    emu: Any = rig.emulator("dxl")
    stale = c.encode_status(2, 1, 0, c.int_to_bytes(2500, 4))
    seen = {"packets": emu.counts["packets"], "injected": 0}

    def inject(t: float) -> None:
        if emu.counts["packets"] != seen["packets"]:
            seen["packets"] = emu.counts["packets"]
            emu.ctx.link.write(stale)
            seen["injected"] += 1

    rig.world.on_post_step(inject)
    try:
        before = bus.health.snapshot()["protocol_errors"]
        for _ in range(5):
            assert bus.read(1, "id") == 1
        assert seen["injected"] >= 5
        assert bus.health.snapshot()["protocol_errors"] - before >= 5
    finally:
        rig.world.remove_hook(inject)


def test_gripper_velocity_and_effort_commands() -> None:
    with Rig(_spec(2.0, 1_000_000, [1], "dxl-grip2"), seed=7, speed=1.0) as r:
        opts = DynamixelGripperOptions(protocol=2.0, baud=1_000_000, jaw_id=1, open_position_rad=0.0,
                                       closed_position_rad=1.0, max_opening_m=0.08, max_velocity_m_s=0.05,
                                       effort_lever_m=0.05, max_effort_n=40.0)
        with DynamixelGripper(r.port("dxl"), opts) as g:
            g.command_velocity(-0.02)  # close at 2 cm/s = 0.25 rad/s of servo
            r.wait_until(r.time_s + 0.5, timeout_s=30)
            st = g.read_frame()
            assert st.velocity_m_s == pytest.approx(-0.02, abs=0.004)
            g.stop_motion()
            r.wait_until(r.time_s + 0.2, timeout_s=30)
            assert abs(g.read_frame().velocity_m_s) < 0.002
            g.command_effort(20.0)  # 20 N × 5 cm = 1 Nm = 40 % of the MX-28's 2.5 Nm: Goal PWM 354
            assert g.bus.read(1, "goal_pwm") == round(0.4 * 885)
            g.set_effort_limit(10.0)
            assert g.bus.read(1, "goal_pwm") == round(0.2 * 885)
            with pytest.raises(SafetyLimitError):
                g.command_velocity(0.2)
            with pytest.raises(SafetyLimitError):
                g.command_effort(50.0)


def test_unplug_raises_disconnected_and_replug_reconnects() -> None:
    from touchstack.drivers.errors import DisconnectedError

    with Rig(_spec(2.0, 1_000_000, [1], "dxl-unplug"), seed=8, speed=1.0) as r:
        with DynamixelBus(r.port("dxl"), DynamixelOptions(protocol=2.0, baud=1_000_000, ids=(1,))) as b:
            assert b.ping(1) == 30
            r.faults.unplug("dxl")
            with pytest.raises(DisconnectedError, match="gone"):
                b.ping(1)
            r.faults.replug("dxl")
            assert b.ping(1) == 30
            assert b.health.snapshot()["reconnects"] == 1
