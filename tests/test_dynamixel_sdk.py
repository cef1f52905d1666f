"""The official ROBOTIS SDK (dynamixel-sdk from PyPI) against the emulator's pty: it must not tell it from servos."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from dynamixel_sdk import (COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncRead, GroupSyncWrite,
                           PacketHandler,
                           PortHandler)

from touchstack.drivers.dynamixel import codec as c

from dxl_rigproc import RigProcess, write_rig

# The rig runs in its own process at real time, as `touchstack emulate` does: the SDK busy-polls its port
# (pyserial timeout=0), and in one process that loop would starve the rig's threads of the GIL.


def _rig(tmp: Path, protocol: float, baud: int = 1_000_000) -> Path:
    return write_rig(tmp / f"dxl{int(protocol)}.toml", f"dxl-sdk-{int(protocol)}",
                     {"dxl": {"emulator": "dynamixel-bus", "protocol": protocol, "baud": baud, "ids": [1, 2, 3]}})


@pytest.fixture(scope="module")
def rig2(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RigProcess]:
    with RigProcess(_rig(tmp_path_factory.mktemp("dxl"), 2.0), seed=4) as rig:
        yield rig


@pytest.fixture(scope="module")
def sdk2(rig2: RigProcess) -> Iterator[tuple[PortHandler, Any]]:
    ph = PortHandler(rig2.port("dxl"))
    assert ph.openPort() and ph.setBaudRate(1_000_000)
    yield ph, _Retrying(PacketHandler(2.0))
    ph.closePort()


def _ok(res: tuple[Any, ...]) -> Any:
    *vals, result, error = res if len(res) == 3 else (None, *res)
    assert result == COMM_SUCCESS, f"comm result {result}"
    assert error == 0, f"servo error {error}"
    return vals[0]


def _read_retrying(fn: Any, *args: Any) -> tuple[Any, ...]:
    """As SDK users write it: a transaction that timed out is asked again (on a loaded test machine the rig process
    is sometimes descheduled for longer than the SDK's ~34 ms reply timeout; the SDK itself never retries). The SDK
    has no way to tell a late answer from a new one, so before asking again the late answer is let in and dropped."""
    res: tuple[Any, ...] = ()
    retried = False
    for _ in range(10):
        res = fn(*args)
        if not isinstance(res, tuple):
            return res  # type: ignore[unreachable]
        comm = res[0] if len(res) == 2 else res[1]
        if comm not in (COMM_RX_TIMEOUT, COMM_RX_CORRUPT):  # corrupt: timed out half-way through a reply
            break
        retried = True
        time.sleep(0.2)
        args[0].clearPort()
    if retried:  # the retried request may have been answered twice
        time.sleep(0.2)
        args[0].clearPort()
    return res


class _Retrying:
    """The SDK's PacketHandler with :func:`_read_retrying` around every call."""

    def __init__(self, pk: Any) -> None:
        self._pk = pk

    def __getattr__(self, name: str) -> Any:
        fn = getattr(self._pk, name)
        return lambda *a: _read_retrying(fn, *a)


def test_ping_protocol2_model_30(sdk2: tuple[PortHandler, Any]) -> None:
    ph, pk = sdk2
    for i in (1, 2, 3):
        assert _ok(pk.ping(ph, i)) == 30
    _, result, _ = PacketHandler(2.0).ping(ph, 7)
    assert result == COMM_RX_TIMEOUT
    found, result = PacketHandler(2.0).broadcastPing(ph)
    assert result == COMM_SUCCESS and sorted(found) == [1, 2, 3] and found[1][0] == 30


def test_ping_protocol1_model_29(tmp_path: Path) -> None:
    with RigProcess(_rig(tmp_path, 1.0, 57600), seed=1) as rig:
        ph = PortHandler(rig.port("dxl"))
        assert ph.openPort() and ph.setBaudRate(57600)
        pk = _Retrying(PacketHandler(1.0))
        for i in (1, 2, 3):
            assert _ok(pk.ping(ph, i)) == 29
        # a 1.0 position move and read back through the 1.0 table
        _ok(pk.write1ByteTxRx(ph, 2, 24, 1))
        _ok(pk.write2ByteTxRx(ph, 2, 30, 2500))
        deadline = time.monotonic() + 10.0  # wall time: a loaded machine may run the rig behind real time
        while abs(_ok(pk.read2ByteTxRx(ph, 2, 36)) - 2500) > 3 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert abs(_ok(pk.read2ByteTxRx(ph, 2, 36)) - 2500) <= 3
        ph.closePort()


def test_torque_on_and_goal_follow_the_profile(sdk2: tuple[PortHandler, Any]) -> None:
    ph, pk = sdk2
    sid, v_units, a_units = 1, 40, 20  # 40 × 0.229 rpm = 0.959 rad/s; 20 × 214.577 rev/min² = 7.49 rad/s²
    _ok(pk.write4ByteTxRx(ph, sid, 112, v_units))
    _ok(pk.write4ByteTxRx(ph, sid, 108, a_units))
    _ok(pk.write1ByteTxRx(ph, sid, 64, 1))
    samples = []  # (device time s unwrapped, position)
    last_tick, base = None, 0
    block0 = _ok(pk.readTxRx(ph, sid, 120, 16))
    start = int.from_bytes(bytes(block0[12:16]), "little", signed=True)
    goal = start + 1000
    _ok(pk.write4ByteTxRx(ph, sid, 116, goal))
    last_tick = block0[0] | (block0[1] << 8)
    samples.append((last_tick / 1000.0, start))  # just before the goal: the move starts after this
    while True:
        block = _ok(pk.readTxRx(ph, sid, 120, 16))  # Realtime Tick (120) .. Present Position (132): one snapshot
        tick = block[0] | (block[1] << 8)
        pos = int.from_bytes(bytes(block[12:16]), "little", signed=True)
        if last_tick is not None and tick < last_tick - 16384:  # the tick wraps at 32767 ms
            base += 32768
        last_tick = tick
        samples.append(((base + tick) / 1000.0, pos))
        if abs(pos - goal) <= 2 or len(samples) > 2000:
            break
    assert abs(samples[-1][1] - goal) <= 2
    v_pulse_s = v_units * 0.229 / 60 * 4096
    a_pulse_s2 = a_units * 214.577 / 3600 * 4096
    t_expected = 1000 / v_pulse_s + v_pulse_s / a_pulse_s2  # trapezoid: cruise plus one ramp's worth
    # the goal was reached between the last two samples (which may be sparse when a read had to be retried)
    t_before, t_at = samples[-2][0] - samples[0][0], samples[-1][0] - samples[0][0]
    assert t_at > t_expected * 0.85 and t_before < t_expected * 1.2, (t_before, t_at, t_expected)
    # mid-move the position advances at the profile velocity
    mid = [(t, x) for t, x in samples if start + 300 < x < start + 700]
    assert len(mid) >= 2
    slope = (mid[-1][1] - mid[0][1]) / (mid[-1][0] - mid[0][0])
    assert slope == pytest.approx(v_pulse_s, rel=0.15)
    # moving flag clears once there
    time.sleep(0.2)
    assert _ok(pk.read1ByteTxRx(ph, sid, 122)) == 0


def test_sync_write_and_sync_read_three_servos(sdk2: tuple[PortHandler, Any]) -> None:
    ph, pk = sdk2
    for i in (1, 2, 3):
        _ok(pk.write4ByteTxRx(ph, i, 112, 0))
        _ok(pk.write1ByteTxRx(ph, i, 64, 1))
    goals = {1: 1000, 2: 2048 + 700, 3: 3500}
    gw = GroupSyncWrite(ph, pk, 116, 4)
    for i, g in goals.items():
        assert gw.addParam(i, list(g.to_bytes(4, "little")))
    assert gw.txPacket() == COMM_SUCCESS
    time.sleep(1.5)
    gr = GroupSyncRead(ph, pk, 132, 4)
    for i in goals:
        assert gr.addParam(i)
    assert any(gr.txRxPacket() == COMM_SUCCESS for _ in range(10))  # retried as users do (see _read_retrying)
    for i, g in goals.items():
        assert gr.isAvailable(i, 132, 4)
        assert abs(gr.getData(i, 132, 4) - g) <= 3, i


def test_write_needing_byte_stuffing_arrives_intact(sdk2: tuple[PortHandler, Any]) -> None:
    ph, pk = sdk2
    sid = 3
    _ok(pk.write1ByteTxRx(ph, sid, 64, 0))  # Homing Offset is EEPROM: torque off first
    value = -131073  # little-endian FF FF FD FF: the header pattern inside the parameters
    assert c.int_to_bytes(value, 4) == bytes.fromhex("FF FF FD FF")
    _ok(pk.write4ByteTxRx(ph, sid, 20, value & 0xFFFFFFFF))
    back = _ok(pk.read4ByteTxRx(ph, sid, 20))  # the reply is stuffed by the servo, unstuffed by the SDK
    assert back == value & 0xFFFFFFFF
    _ok(pk.write4ByteTxRx(ph, sid, 20, 0))


def test_eeprom_locked_while_torque_on(sdk2: tuple[PortHandler, Any]) -> None:
    ph, pk = sdk2
    _ok(pk.write1ByteTxRx(ph, 2, 64, 1))
    result, error = pk.write4ByteTxRx(ph, 2, 20, 100)
    assert result == COMM_SUCCESS and error & 0x7F == c.Error2.ACCESS
    result, error = pk.write4ByteTxRx(ph, 2, 132, 5)  # read-only
    assert error & 0x7F == c.Error2.ACCESS
    result, error = pk.write4ByteTxRx(ph, 2, 116, 5000)  # beyond Max Position Limit
    assert error & 0x7F == c.Error2.DATA_LIMIT


def test_bad_crc_is_answered_with_crc_error(sdk2: tuple[PortHandler, Any]) -> None:
    ph, _ = sdk2
    bad = bytearray(c.encode_instruction(2, 2, c.Inst.READ, c.read_params(2, 132, 4)))
    bad[-1] ^= 0x5A
    time.sleep(0.05)
    ph.clearPort()
    ph.writePort(bytes(bad))
    dec = c.StreamDecoder(2, status=True)
    got: list[Any] = []
    deadline = time.monotonic() + 1.0
    while not got and time.monotonic() < deadline:
        got = [p for p in dec.feed(ph.readPort(64)) if isinstance(p, c.Packet)]
        time.sleep(0.001)
    assert got and got[0].id == 2 and (got[0].error or 0) & 0x7F == c.Error2.CRC and got[0].params == b""


def test_fast_sync_read_on_x_series(tmp_path: Path) -> None:
    """FAST_SYNC_READ (0x8A): X-series firmware answers all servos in one packet; the SDK parses it."""
    rig_file = write_rig(tmp_path / "xm.toml", "dxl-sdk-xm",
                         {"dxl": {"emulator": "dynamixel-bus", "protocol": 2.0, "baud": 1_000_000, "ids": [1, 2, 3],
                                  "model": "XM430-W350"}})
    with RigProcess(rig_file, seed=2) as rig:
        ph = PortHandler(rig.port("dxl"))
        assert ph.openPort() and ph.setBaudRate(1_000_000)
        pk = _Retrying(PacketHandler(2.0))
        assert _ok(pk.ping(ph, 2)) == 1020
        gr = GroupSyncRead(ph, PacketHandler(2.0), 0, 2)  # Model Number of each
        for i in (1, 2, 3):
            assert gr.addParam(i)
        assert any(gr.fastSyncRead() == COMM_SUCCESS for _ in range(10))
        assert [gr.getData(i, 0, 2) for i in (1, 2, 3)] == [1020, 1020, 1020]
        ph.closePort()
