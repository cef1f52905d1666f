"""Serving on pseudo-terminals: pyserial and the official Dynamixel SDK open the stable symlink; reopening works;
stopping removes the symlinks; the ports JSON is a valid device config."""

from __future__ import annotations

import json
import os

import serial
from rig_emulators import rig_dict

from touchstack.drivers import parse_config
from touchstack.emulators.rig import Rig


def test_pyserial_reads_stream_and_gets_answers(tmp_path):
    rig = rig_dict(counter={"emulator": "test-counter", "rate_hz": 200})
    with Rig(rig, seed=1, speed=1.0, device_dir=tmp_path):  # real time: a 200 Hz stream a host can keep up with
        link = tmp_path / "counter"
        assert link.is_symlink() and os.readlink(link).startswith("/dev/pts/")
        with serial.Serial(str(link), 115200, timeout=2) as s:
            s.readline()  # the first line may be cut: the stream was running before the port opened
            lines = [s.readline() for _ in range(5)]
            assert all(line.endswith(b"\n") for line in lines)
            seqs = [int(line.split(b",")[0]) for line in lines if b"," in line]
            assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
            s.write(b"?")  # answered with the current sequence number, between stream lines
            answers = [line for line in (s.readline() for _ in range(50)) if line and b"," not in line]
            assert answers and int(answers[0]) >= seqs[-1]
        for _ in range(3):  # a host can close and reopen the port any number of times
            with serial.Serial(str(link), 115200, timeout=2) as s:
                assert any(b"," in s.readline() for _ in range(3))


def test_dynamixel_sdk_opens_the_symlink(tmp_path):
    from dynamixel_sdk import PortHandler

    rig = rig_dict(servos={"emulator": "test-echo", "baud": 1_000_000, "half_duplex": True})
    with Rig(rig, speed=None, device_dir=tmp_path) as r:
        ph = PortHandler(r.port("servos"))
        assert ph.openPort() and ph.setBaudRate(1_000_000)
        ph.writePort([0xFF, 0xFF, 0x01, 0x02])
        got = b""
        ph.setPacketTimeoutMillis(2000)
        while len(got) < 4 and not ph.isPacketTimeout():
            got += bytes(ph.readPort(4 - len(got)))
        ph.closePort()
        assert got == b"\xff\xff\x01\x02"


def test_stop_removes_symlinks_and_ports_json_parses(tmp_path):
    rig = rig_dict(a={"emulator": "test-counter"}, b={"emulator": "test-echo"})
    r = Rig(rig, device_dir=tmp_path / "dev", speed=None).start()
    ports = r.write_ports_json(tmp_path / "ports.json")
    cfg = parse_config(json.loads(ports.read_text()), source=str(ports))
    assert set(cfg.devices) == {"a", "b"}
    assert cfg.rig == "t"
    assert cfg.devices["a"].type == "test-counter" and cfg.devices["a"].options == {"baudrate": 115200}
    assert cfg.devices["a"].port == str(tmp_path / "dev" / "a")
    links = [tmp_path / "dev" / "a", tmp_path / "dev" / "b"]
    assert all(p.is_symlink() for p in links)
    r.stop()
    assert not any(p.exists() or p.is_symlink() for p in links)
    assert not (tmp_path / "dev").exists()  # the rig made it, the rig removes it


def test_default_device_dir_names_rig_and_pid():
    with Rig(rig_dict("pidrig", a={"emulator": "test-echo"}), speed=None) as r:
        assert r.port("a") == f"/tmp/touchstack-pidrig-{os.getpid()}/a"
        assert os.path.islink(r.port("a"))
    assert not os.path.exists(f"/tmp/touchstack-pidrig-{os.getpid()}")
