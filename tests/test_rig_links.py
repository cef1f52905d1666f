"""TCP byte streams (pyserial socket://), the I2C/SPI transaction link (NACK, timeouts, disconnects), and CAN over
python-can's udp_multicast between two processes."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
import serial
from rig_emulators import rig_dict

from touchstack.drivers.errors import DeviceTimeout, DisconnectedError, ProtocolError
from touchstack.drivers.txlink import NackError, TxLink
from touchstack.emulators.rig import Rig


def test_tcp_stream_with_pyserial_socket_url(tmp_path):
    rig = rig_dict(dev={"emulator": "test-echo", "kind": "tcp"})
    with Rig(rig, speed=None, device_dir=tmp_path) as r:
        port = r.port("dev")
        assert port.startswith("socket://127.0.0.1:")
        for _ in range(2):  # reconnecting replaces the previous host
            s = serial.serial_for_url(port, timeout=2)
            s.write(b"ping over tcp")
            assert s.read(13) == b"ping over tcp"
            s.close()


def test_i2c_nack_while_converting_then_read(tmp_path):
    # host-paced (max_lead_s): each transaction buys at most 20 ms of simulation, so however loaded the machine,
    # the reads right after the write land mid-conversion
    rig = rig_dict(adc={"emulator": "test-adc", "conversion_s": 0.5})
    with Rig(rig, speed=None, max_lead_s=0.02, device_dir=tmp_path) as r:
        port = r.port("adc")
        assert port.startswith("i2c+tcp://127.0.0.1:")
        with TxLink(port, timeout_s=2.0) as bus:
            bus.i2c_write(0x45, b"\xb0\x80")
            t_write = r.time_s
            nacks = 0
            while True:  # as real hosts do: retry until the conversion is done
                try:
                    data = bus.i2c_read(0x45, 4)
                    break
                except NackError as e:
                    assert e.addr == 0x45
                    nacks += 1
            assert data == (1).to_bytes(4, "big")
            assert nacks >= 0.5 / 0.02 - 2 and r.time_s >= t_write + 0.5 - 0.02  # t_write is up to one lead late
            with pytest.raises(NackError):
                bus.i2c_read(0x46, 4)  # nobody at that address
            assert bus.i2c(0x45, b"", 6) == (1).to_bytes(4, "big") + b"\xff\xff"  # read past the data: bus high
        assert r.emulator("adc").last_write == b"\xb0\x80"


def test_spi_shift_and_wrong_protocol(tmp_path):
    rig = rig_dict(bt={"emulator": "test-spi"}, adc={"emulator": "test-adc"})
    with Rig(rig, speed=None, device_dir=tmp_path) as r:
        with TxLink(r.port("bt")) as spi:
            assert spi.spi(b"\x00\x0f\xf0") == b"\xff\xf0\x0f"
            assert spi.spi(b"\x01\x02", chip_select=2) == b"\xff\xff"  # not selected: MISO floats high
        with pytest.raises(ProtocolError, match="SPI link"):
            TxLink(r.port("bt")).i2c(0x10, b"", 1)
        with pytest.raises(ProtocolError, match="not a transaction-link port"):
            TxLink("socket://127.0.0.1:1")


def test_txlink_stall_times_out_and_unplug_disconnects(tmp_path):
    rig = rig_dict(adc={"emulator": "test-adc", "conversion_s": 0.0})
    with Rig(rig, speed=None, device_dir=tmp_path) as r:
        port = r.port("adc")
        bus = TxLink(port, timeout_s=0.3).open()
        assert bus.i2c_read(0x45, 4) == bytes(4)
        r.faults.stall("adc")
        with pytest.raises(DeviceTimeout):
            bus.i2c_read(0x45, 4)
        r.faults.unstall("adc")
        assert bus.i2c_read(0x45, 4) == bytes(4)  # the late reply to the timed-out request is skipped by seq
        r.faults.unplug("adc")
        with pytest.raises(DisconnectedError):
            bus.i2c_read(0x45, 4)
        with pytest.raises(DisconnectedError):
            TxLink(port, timeout_s=0.3).open()
        r.faults.replug("adc")
        with TxLink(port, timeout_s=1.0) as again:  # same port number after replug
            assert again.i2c_read(0x45, 4) == bytes(4)


HOST = textwrap.dedent("""
    import sys, can
    bus = can.Bus(interface="udp_multicast", channel=sys.argv[1])
    bus.send(can.Message(arbitration_id=0x120, data=bytes([1, 2, 3, 4]), is_extended_id=False))
    got = []
    while len(got) < 1:
        m = bus.recv(timeout=5)
        if m is None:
            break
        if m.arbitration_id == 0x121:
            got.append(m)
    bus.shutdown()
    print(got[0].data.hex() if got else "none")
""")


def test_can_udp_multicast_across_processes(tmp_path):
    group = "239.74.163.17"
    rig = rig_dict(can0={"emulator": "test-can", "channel": group})
    with Rig(rig, speed=1.0, device_dir=tmp_path) as r:
        assert r.port("can0") == f"can://udp_multicast/{group}"
        out = subprocess.run([sys.executable, "-c", HOST, group], capture_output=True, text=True, timeout=30)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == "04030201"
        received = r.emulator("can0").received
    assert [(aid, d) for _, aid, d in received] == [(0x120, b"\x01\x02\x03\x04")]  # its own answer is not echoed back


def test_tcp_unplug_disconnects_and_replug_keeps_the_port(tmp_path):
    rig = rig_dict(dev={"emulator": "test-echo", "kind": "tcp"})
    with Rig(rig, speed=None, device_dir=tmp_path) as r:
        port = r.port("dev")
        s = serial.serial_for_url(port, timeout=2)
        r.faults.unplug("dev")
        with pytest.raises(serial.SerialException):
            s.read(1)  # the socket closed under the host
        s.close()
        with pytest.raises(serial.SerialException):
            serial.serial_for_url(port, timeout=1)
        r.faults.replug("dev")
        assert r.port("dev") == port
        with serial.serial_for_url(port, timeout=2) as s2:
            s2.write(b"back")
            assert s2.read(4) == b"back"


def test_can_unplug_and_replug(tmp_path):
    import can

    group = "239.74.163.18"
    with Rig(rig_dict(can0={"emulator": "test-can", "channel": group}), speed=None, device_dir=tmp_path) as r:
        host = can.Bus(interface="udp_multicast", channel=group)
        try:
            def ask(aid: int) -> bytes | None:
                host.send(can.Message(arbitration_id=aid, data=b"\x0a\x0b", is_extended_id=False))
                while (m := host.recv(timeout=0.5)) is not None:
                    if m.arbitration_id == aid + 1:
                        return bytes(m.data)
                return None

            assert ask(0x200) == b"\x0b\x0a"
            r.faults.unplug("can0")
            assert ask(0x300) is None
            r.faults.replug("can0")
            assert ask(0x400) == b"\x0b\x0a"
        finally:
            host.shutdown()
        assert [aid for _, aid, _ in r.emulator("can0").received] == [0x200, 0x400]
