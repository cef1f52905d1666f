"""Fault injection: dropped and corrupted bytes arrive at the host as configured; delay, stall, drift, unplug/replug;
the control socket and ``touchstack emulate fault``."""

from __future__ import annotations

import json

import pytest
import serial
from rig_emulators import rig_dict, wait_inbound

from touchstack.apps.cli import main
from touchstack.drivers.errors import ConfigError
from touchstack.emulators.control import send_control
from touchstack.emulators.rig import Rig

PATTERN = bytes(range(200))


def _echo_through(r: Rig, s: serial.Serial, data: bytes, sim_s: float = 0.1) -> bytes:
    s.write(data)
    wait_inbound(r, "dev")
    r.advance(sim_s)
    out = b""
    while True:
        chunk = s.read(max(1, s.in_waiting))
        if not chunk:
            return out
        out += chunk


@pytest.fixture
def echo(tmp_path):
    with Rig(rig_dict(dev={"emulator": "test-echo", "baud": 1_000_000}), seed=5, manual=True, trace=True,
             device_dir=tmp_path) as r:
        with serial.Serial(r.port("dev"), 1_000_000, timeout=0.3) as s:
            yield r, s


def test_dropped_bytes_arrive_as_configured(echo):
    r, s = echo
    r.faults.drop("dev", probability=1.0, count=5)
    assert _echo_through(r, s, PATTERN) == PATTERN[5:]  # exactly the first five host-bound bytes are gone
    assert _echo_through(r, s, PATTERN) == PATTERN  # count exhausted
    assert r.slots["dev"].faults.counts.dropped == 5


def test_corrupted_bytes_arrive_as_configured(echo):
    r, s = echo
    r.faults.corrupt("dev", probability=1.0, count=3)
    got = _echo_through(r, s, PATTERN)
    assert len(got) == len(PATTERN)
    flipped = [bin(a ^ b).count("1") for a, b in zip(got, PATTERN)]
    assert flipped[:3] == [1, 1, 1] and not any(flipped[3:])  # one bit flipped in each of the first three


def test_probabilistic_drop_is_seeded_and_counted(tmp_path):
    results = []
    for run in range(2):
        with Rig(rig_dict(dev={"emulator": "test-echo", "baud": 1_000_000}), seed=11, manual=True,
                 device_dir=tmp_path / str(run)) as r:
            with serial.Serial(r.port("dev"), 1_000_000, timeout=0.3) as s:
                r.faults.drop("dev", probability=0.3)
                got = _echo_through(r, s, PATTERN)
            dropped = r.slots["dev"].faults.counts.dropped
        it = iter(PATTERN)
        assert all(b in it for b in got)  # what arrives is the sent stream minus some bytes, in order
        assert len(got) == len(PATTERN) - dropped and 30 < dropped < 90
        results.append(got)
    assert results[0] == results[1]  # same seed, same bytes lost


def test_drop_towards_the_device(echo):
    r, s = echo
    r.faults.drop("dev", probability=1.0, count=10, direction="to_device")
    assert _echo_through(r, s, PATTERN) == PATTERN[10:]
    assert b"".join(d for _, d in r.emulator("dev").received) == PATTERN[10:]


def test_delay_adds_sim_time(echo):
    r, s = echo
    r.faults.delay("dev", delay_s=0.05, duration_s=1.0)
    s.write(b"abc")
    wait_inbound(r, "dev")
    t0 = r.time_s
    r.advance(0.2)
    assert s.read(3) == b"abc"
    out = [e for e in r.trace("dev") if e.direction == "to_host"]
    assert out[0].t_s - t0 >= 0.05


def test_unplug_disconnects_and_replug_restores_the_symlink(tmp_path):
    rig = rig_dict(c={"emulator": "test-counter", "rate_hz": 100})
    with Rig(rig, speed=None, device_dir=tmp_path) as r:
        link = tmp_path / "c"
        s = serial.Serial(str(link), 115200, timeout=2)
        assert s.readline()
        r.faults.unplug("c")
        assert not link.exists() and not link.is_symlink()
        with pytest.raises(serial.SerialException):
            for _ in range(1000):  # drain what was in flight, then the hangup shows
                s.read(4096)
        s.close()
        with pytest.raises(serial.SerialException):
            serial.Serial(str(link), 115200)
        r.faults.replug("c")
        assert link.is_symlink()
        with serial.Serial(str(link), 115200, timeout=2) as s2:
            assert b"," in s2.readline() + s2.readline()
        assert r.emulator("c").starts == 2  # powered up again


def test_stall_silences_the_device_for_its_duration(tmp_path):
    rig = rig_dict(c={"emulator": "test-counter", "rate_hz": 1000, "baud": 2_000_000})
    with Rig(rig, manual=True, trace=True, device_dir=tmp_path) as r:
        r.advance(0.1)
        r.faults.stall("c", duration_s=0.2)
        t_stall = r.time_s
        r.advance(0.5)
        out = [e.t_s for e in r.trace("c") if e.direction == "to_host"]
    gap = [t for t in out if t_stall + 0.002 < t < t_stall + 0.2]
    assert not gap and any(t > t_stall + 0.2 for t in out)
    assert r.slots["c"].faults.counts.stalled_discarded == 0  # step() is not called while stalled: nothing to discard


def test_drift_is_read_by_the_emulator(tmp_path):
    rig = rig_dict(c={"emulator": "test-counter", "rate_hz": 10})
    with Rig(rig, manual=True, trace=True, device_dir=tmp_path) as r:
        r.advance(0.5)
        r.faults.drift("c", rate_per_s=2.0, offset=1.0)
        r.advance(1.0)
        lines = b"".join(e.data for e in r.trace("c") if e.direction == "to_host").split(b"\n")
    drifts = [float(line.split(b",")[2]) for line in lines if line.count(b",") == 2]
    assert drifts[0] == 0.0 and drifts[-1] == pytest.approx(1.0 + 2.0 * 0.9, abs=0.11)


def test_bad_fault_commands_are_named(echo):
    r, _ = echo
    with pytest.raises(ConfigError, match="no such device"):
        r.faults.drop("nope")
    with pytest.raises(ConfigError, match="probability"):
        r.faults.drop("dev", probability=2.0)
    with pytest.raises(ConfigError, match="direction"):
        r.faults.corrupt("dev", direction="sideways")


def test_control_socket_and_cli(tmp_path, capsys):
    rig = rig_dict(dev={"emulator": "test-echo", "baud": 1_000_000})
    with Rig(rig, seed=2, speed=None, device_dir=tmp_path / "dev") as r:
        ports = r.write_ports_json(tmp_path / "ports.json")
        assert main(["emulate", "fault", "--ports-json", str(ports), "dev", "drop", "--count", "7"]) == 0
        reply = json.loads(capsys.readouterr().out)
        assert reply["drop"] == {"probability": 1.0, "count": 7, "direction": "to_host"}
        with serial.Serial(r.port("dev"), 1_000_000, timeout=2) as s:
            s.write(PATTERN)
            assert s.read(len(PATTERN) - 7) == PATTERN[7:]
        assert main(["emulate", "fault", "--ports-json", str(ports), "dev", "clear", "--what", "drop"]) == 0
        capsys.readouterr()
        status = send_control(json.loads(ports.read_text())["_control"]["socket"], {"op": "status"})
        assert status["devices"]["dev"]["counts"]["dropped"] == 7 and "drop" not in status["devices"]["dev"]
        assert main(["emulate", "status", "--ports-json", str(ports)]) == 0
        shown = json.loads(capsys.readouterr().out)
        assert shown["rig"] == "t" and shown["devices"]["dev"]["counts"]["dropped"] == 7
        assert main(["emulate", "fault", "--ports-json", str(ports), "ghost", "stall"]) == 1
        assert "no such device" in capsys.readouterr().err


def test_clear_removes_one_fault_or_all(echo):
    r, s = echo
    r.faults.drop("dev", probability=1.0)
    r.faults.stall("dev")
    assert _echo_through(r, s, b"xyz") == b""
    r.faults.clear("dev", "stall")
    assert _echo_through(r, s, b"xyz") == b""  # still dropping
    r.faults.clear("dev")
    assert _echo_through(r, s, b"xyz") == b"xyz"
    with pytest.raises(ConfigError, match="unknown fault to clear"):
        r.faults.clear("dev", "gremlins")
