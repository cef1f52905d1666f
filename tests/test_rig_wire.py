"""The wire model in simulation time: N bytes at B baud (8N1) arrive no sooner than N·10/B s after they were sent,
half-duplex links turn around, USB adapters add latency. Rigs run in manual mode, so sim time is exact."""

from __future__ import annotations

import pytest
import serial
from rig_emulators import rig_dict, wait_inbound

from touchstack.emulators.device import StreamChannel
from touchstack.emulators.rig import Rig
from touchstack.emulators.wire import StreamWire


def test_stream_wire_releases_bytes_at_their_wire_time():
    w = StreamWire(StreamChannel(baud=9600))
    byte_s = 10 / 9600
    w.device_sent(b"abcdef", 0.0)
    assert w.due_to_host(byte_s * 0.99) == b""
    assert w.due_to_host(byte_s * 1.0) == b"a"
    assert w.due_to_host(byte_s * 3.5) == b"bc"
    w.device_sent(b"gh", 0.001)  # queues behind the busy line
    assert w.due_to_host(6 * byte_s) == b"def"
    assert w.due_to_host(7.9 * byte_s) == b"g"
    assert w.due_to_host(8 * byte_s) == b"h" and w.idle


def test_half_duplex_waits_for_the_line_and_turnaround():
    ch = StreamChannel(baud=1_000_000, half_duplex=True, turnaround_s=50e-6)
    w = StreamWire(ch)
    w.host_sent(b"x" * 100, 0.0)  # host owns the line for 1 ms
    w.device_sent(b"r", 0.0)  # a device answering early still waits for the line plus turnaround
    assert w.due_to_host(1e-3 + 50e-6 + 9e-6) == b""
    assert w.due_to_host(1e-3 + 50e-6 + 10e-6) == b"r"


def test_burst_to_host_takes_n_bytes_times_10_over_baud(tmp_path):
    n, baud, latency = 480, 9600, 0.004
    rig = rig_dict(dev={"emulator": "test-echo", "baud": baud, "usb_latency_s": latency, "burst_at_start": n})
    with Rig(rig, manual=True, trace=True, device_dir=tmp_path) as r:
        with serial.Serial(r.port("dev"), baud, timeout=3) as s:
            r.advance(n * 10 / baud + latency + 0.01)
            got = s.read(n)
        events = [e for e in r.trace("dev") if e.direction == "to_host"]
    assert got == bytes(i & 0xFF for i in range(n))
    byte_s = 10 / baud
    released = 0
    for e in events:  # never ahead of the wire: k bytes need k·10/B s (+ USB latency) since t = 0
        released += len(e.data)
        assert e.t_s + 1e-9 >= released * byte_s + latency
    assert released == n
    assert events[-1].t_s >= n * 10 / baud + latency
    assert events[-1].t_s < n * 10 / baud + latency + 0.002  # and not held back beyond it (1 ms steps)
    assert len(events) > 10  # released progressively, not in one lump


def test_host_bytes_reach_the_emulator_after_their_wire_time(tmp_path):
    n, baud = 200, 57600
    rig = rig_dict(dev={"emulator": "test-echo", "baud": baud})
    with Rig(rig, manual=True, device_dir=tmp_path) as r:
        with serial.Serial(r.port("dev"), baud, timeout=3) as s:
            r.advance(0.01)
            s.write(bytes(range(n)))
            wait_inbound(r, "dev")
            t0 = r.time_s
            r.advance(0.1)
            echo = s.read(n)
        received = r.emulator("dev").received
    assert b"".join(d for _, d in received) == bytes(range(n)) == echo
    got = 0
    for t, d in received:
        got += len(d)
        assert t - t0 + 1e-9 >= got * 10 / baud
    assert received[-1][0] - t0 >= n * 10 / baud


def test_half_duplex_echo_starts_after_host_finished(tmp_path):
    n, baud, turn = 100, 1_000_000, 0.0005
    rig = rig_dict(dev={"emulator": "test-echo", "baud": baud, "half_duplex": True, "turnaround_s": turn})
    with Rig(rig, manual=True, trace=True, device_dir=tmp_path) as r:
        with serial.Serial(r.port("dev"), baud, timeout=3) as s:
            s.write(b"\x55" * n)
            wait_inbound(r, "dev")
            t0 = r.time_s
            r.advance(0.02)
            assert s.read(n) == b"\x55" * n
        first_out = next(e for e in r.trace("dev") if e.direction == "to_host")
    assert first_out.t_s - t0 >= n * 10 / baud + turn + 10 / baud


def test_host_paced_fast_mode_never_runs_past_max_lead(tmp_path):
    import time

    rig = rig_dict(dev={"emulator": "test-echo", "baud": 1_000_000})
    with Rig(rig, speed=None, max_lead_s=0.05, device_dir=tmp_path) as r:
        time.sleep(0.3)  # no host yet: the sim waits at max_lead
        assert 0.05 <= r.time_s <= 0.05 + 2e-3
        with serial.Serial(r.port("dev"), 1_000_000, timeout=3) as s:
            for _ in range(5):  # each request buys max_lead of simulation, and its answer comes back
                before = r.time_s
                s.write(b"ping")
                assert s.read(4) == b"ping"
                time.sleep(0.05)
                assert before < r.time_s <= before + 0.05 + 2e-3


def test_a_short_exchange_takes_its_wire_time_not_whole_steps(tmp_path):
    # 10 bytes each way at 1 Mbaud is 0.2 ms: the echo must leave at the first step boundary after that, not
    # a step per hop (physics runs at 1 kHz)
    rig = rig_dict(dev={"emulator": "test-echo", "baud": 1_000_000})
    with Rig(rig, manual=True, trace=True, device_dir=tmp_path) as r:
        with serial.Serial(r.port("dev"), 1_000_000, timeout=3) as s:
            r.advance(0.01)
            s.write(b"0123456789")
            wait_inbound(r, "dev")
            t0 = r.time_s
            r.advance(0.005)
            assert s.read(10) == b"0123456789"
        (t_rx, data), = r.emulator("dev").received
        out = [e for e in r.trace("dev") if e.direction == "to_host"]
    assert data == b"0123456789"
    assert t_rx == pytest.approx(t0 + 10 * 10 / 1e6)  # on_bytes gets the time the last byte arrived
    assert t0 + 20 * 10 / 1e6 <= out[0].t_s <= t0 + 0.001 + 1e-9
