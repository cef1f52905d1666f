"""The emulated servo's physics and timing, in sim time (a manual rig, stepped by the test)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pybullet as p
import pytest
import serial

from touchstack.drivers.dynamixel import codec as c
from touchstack.emulators.rig import Rig


def _spec(protocol: float = 2.0, baud: int = 57600, **extra: Any) -> dict[str, Any]:
    return {"name": "dxl-emu", "physics_hz": 1000,
            "devices": {"dxl": {"emulator": "dynamixel-bus", "protocol": protocol, "baud": baud, "ids": [1, 2],
                                **extra}}}


@pytest.fixture()
def rig() -> Iterator[Rig]:
    with Rig(_spec(), seed=1, manual=True, trace=True) as r:
        yield r


def _emu(rig: Rig) -> Any:
    return rig.emulator("dxl")


def _write(rig: Rig, servo: Any, name: str, value: int) -> None:
    it = servo.table.item(name)
    assert servo.write(it.address, c.int_to_bytes(it.encode(value), it.size)) == 0


def _block(rig: Rig, servo: Any) -> None:
    """Weld the horn to the world: the motor pushes against a hard stop."""
    j = servo.joint
    p.createConstraint(j.body, j.joints[0], -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, 0],
                       physicsClientId=j.client)


def test_stalled_servo_loads_heats_and_shuts_down_on_overload(rig: Rig) -> None:
    s = _emu(rig).servos[0]
    _block(rig, s)
    _write(rig, s, "torque_enable", 1)
    _write(rig, s, "goal_position", 3000)
    rig.advance(0.5)
    assert s.get("present_load") > 800  # the motor at its output limit against the stop
    t0 = s.get("present_temperature")
    rig.advance(2.0)  # overload_after_s = 2 s at ≥ 90 % of stall torque
    assert s.hw_error & 0x20  # overload bit of Hardware Error Status
    assert s.get("hardware_error_status") & 0x20
    assert s.get("torque_enable") == 0  # Shutdown (52) includes overload
    assert s.get("present_temperature") > t0  # copper losses heated it
    err, _ = s.read(132, 4)
    assert err & c.ALERT_BIT  # every status now carries the alert bit
    # torque cannot come back until a reboot
    it = s.table.item("torque_enable")
    assert s.write(it.address, b"\x01") & 0x7F == c.Error2.RESULT_FAIL
    s.reboot()
    assert s.hw_error == 0 and s.write(it.address, b"\x01") == 0


def test_temperature_rises_with_sustained_load_not_when_idle(rig: Rig) -> None:
    busy, idle = _emu(rig).servos
    _block(rig, busy)
    for s in (busy, idle):
        _write(rig, s, "torque_enable", 1)
    _write(rig, busy, "goal_pwm", 700)  # below the overload threshold: ~79 % of stall
    _write(rig, busy, "goal_position", 3000)
    rig.advance(20.0)
    assert busy.temp_c - busy.ambient_c > 10.0
    assert idle.temp_c - idle.ambient_c < 1.0
    assert not busy.hw_error & 0x20


def test_voltage_droops_under_load(rig: Rig) -> None:
    s = _emu(rig).servos[0]
    rig.advance(0.05)
    v_idle = s.get("present_input_voltage")
    _block(rig, s)
    _write(rig, s, "torque_enable", 1)
    _write(rig, s, "goal_position", 3000)
    rig.advance(0.3)
    assert s.get("present_input_voltage") < v_idle


def test_reply_after_return_delay_at_the_baud_rate(rig: Rig) -> None:
    ser = serial.Serial(rig.port("dxl"), 57600, timeout=0)
    s = _emu(rig).servos[0]
    _write(rig, s, "return_delay_time", 250)  # 500 µs
    req = c.encode_instruction(2, 1, c.Inst.READ, c.read_params(2, 132, 4))
    ser.write(req)
    import time

    time.sleep(0.05)  # let the I/O thread pick it up
    rig.advance(0.05)
    tr = rig.trace("dxl")
    arrived = max(e.t_s for e in tr if e.direction == "to_device")
    first_out = min(e.t_s for e in tr if e.direction == "to_host")
    last_out = max(e.t_s for e in tr if e.direction == "to_host")
    reply_len = 11 + 4
    byte_s = 10 / 57600
    # the servo waits its return delay, then 15 bytes take 2.6 ms on the wire (sim time, 1 ms steps)
    assert last_out - arrived >= 0.0005 + reply_len * byte_s - 0.001
    assert last_out - arrived <= 0.0005 + reply_len * byte_s + 0.003
    assert first_out > arrived
    got = c.StreamDecoder(2, status=True).feed(b"".join(e.data for e in tr if e.direction == "to_host"))
    assert isinstance(got[0], c.Packet) and got[0].id == 1 and len(got[0].params) == 4
    ser.close()


def test_status_return_level_and_broadcast_silence(rig: Rig) -> None:
    emu = _emu(rig)
    s = emu.servos[1]
    _write(rig, s, "status_return_level", 1)  # answer reads and pings only
    before = len(emu._pending)
    emu._handle(c.Packet(2, 2, c.Inst.WRITE, c.write_params(2, 65, b"\x01")), rig.time_s)
    assert len(emu._pending) == before and s.get("led") == 1
    emu._handle(c.Packet(2, 2, c.Inst.READ, c.read_params(2, 65, 1)), rig.time_s)
    assert len(emu._pending) == before + 1
    emu._handle(c.Packet(2, c.BROADCAST_ID, c.Inst.WRITE, c.write_params(2, 65, b"\x00")), rig.time_s)
    assert len(emu._pending) == before + 1 and s.get("led") == 0


def test_reg_write_action_and_id_change(rig: Rig) -> None:
    emu = _emu(rig)
    s = emu.servos[0]
    emu._handle(c.Packet(2, 1, c.Inst.REG_WRITE, c.write_params(2, 65, b"\x01")), rig.time_s)
    assert s.get("led") == 0 and s.get("registered_instruction") == 0 or s.registered is not None
    emu._handle(c.Packet(2, c.BROADCAST_ID, c.Inst.ACTION, b""), rig.time_s)
    assert s.get("led") == 1 and s.registered is None
    emu._handle(c.Packet(2, 1, c.Inst.WRITE, c.write_params(2, 7, b"\x07")), rig.time_s)
    assert s.id == 7
    # the reply to the id change still comes from the old id
    assert c.StreamDecoder(2, status=True).feed(emu._pending[-1][1])[0].id == 1  # type: ignore[union-attr]


def test_protocol1_rules() -> None:
    with Rig(_spec(1.0, 1_000_000), seed=2, manual=True) as r:
        s = r.emulator("dxl").servos[0]
        it = s.table.item("goal_position")
        _write(r, s, "cw_angle_limit", 1000)
        _write(r, s, "ccw_angle_limit", 3000)
        assert s.write(it.address, c.int_to_bytes(3500, 2)) & c.Error1.ANGLE_LIMIT
        assert s.write(s.table.item("present_position").address, b"\x00\x00") & c.Error1.RANGE
        _write(r, s, "torque_enable", 1)  # 1.0 firmware lets EEPROM be written with torque on...
        _write(r, s, "return_delay_time", 10)
        _write(r, s, "lock", 1)  # ... until Lock is set
        assert s.write(s.table.item("return_delay_time").address, b"\x05") & c.Error1.RANGE
        _write(r, s, "moving_speed", 200)
        _write(r, s, "goal_position", 2900)
        r.advance(2.0)
        assert abs(s.get("present_position") - 2900) <= 3
