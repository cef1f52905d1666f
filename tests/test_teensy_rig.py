"""The Teensy gripper on the built-in rig with the pybullet scene: typed by a person (pyserial at the pty, no
checksums), driven by the driver from another process over serial and over CAN on seed 002's objects, and corrupted
lines injected by the rig rejected and counted."""

from __future__ import annotations

import os
import pty
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import serial

from touchstack.apps.tactile_test import rig_sets
from touchstack.drivers import load_config, open_device
from touchstack.drivers.teensy import codec as c
from touchstack.drivers.teensy.driver import TactileTestResult, TeensyGripper
from touchstack.emulators.rig import Rig
from touchstack.perception.tactile_test import clean_tactile_test

STATES = {"plastic_bottle": ("full", "empty"), "ball": ("hard", "soft"), "tomato": ("ripe", "unripe")}


def _typed(port: serial.Serial, text: str, until: str, timeout_s: float = 30.0) -> list[str]:
    """Type a line as a person does in miniterm (no checksum, CR LF), read lines until one starts with ``until``."""
    port.write(text.encode() + b"\r\n")
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        raw = port.readline()
        if not raw:
            continue
        lines.append(raw.decode("ascii").rstrip())
        if lines[-1].startswith(until):
            return lines
    raise AssertionError(f"no line starting with {until!r} after {text!r}; got {lines[-5:]}")


def test_a_person_at_a_terminal_can_query_open_close_and_test(tmp_path: Path) -> None:
    # a person types at real time; a faster clock would overrun a terminal that reads line by line
    with Rig("teensy-gripper", seed=0, speed=1.0, sets=rig_sets("ball", "hard", "serial"),
             device_dir=tmp_path) as rig:
        with serial.Serial(rig.port("gripper"), 115200, timeout=0.2) as port:
            ver = _typed(port, "ver", "OK VER")[-1]
            assert "protocol=TSG/1.0" in ver and "taxels=7" in ver
            assert c.unseal(ver.encode()).has_crc  # the device always seals its lines
            help_lines = _typed(port, "help", "OK HELP")
            assert sum(1 for x in help_lines if x.startswith("I ")) == len(c.COMMANDS)
            assert _typed(port, "frob", "ERR")[-1].startswith("ERR 1 FROB unknown command FROB; send HELP")
            _typed(port, "close 3", "OK CLOSE")
            assert _typed(port, "open", "OK OPEN")
            lines = _typed(port, "test force=3 dmax=4 rate=50", "EV TEST DONE", timeout_s=60.0)
            done = c.parse_device_line(lines[-1].encode())
            assert isinstance(done, c.Event) and done.get("result") == "ACQUIRED"
            frames = [c.parse_device_line(x.encode()) for x in lines if x.startswith("F ")]
            assert len(frames) >= 5  # the stream ran during the test (a hard ball is acquired in ~0.3 s)
            assert max(sum(f.taxels_mn) for f in frames if isinstance(f, c.Sample)) > 200  # the ball was felt


def test_miniterm_itself_at_the_pty(tmp_path: Path) -> None:
    """pyserial's miniterm on a terminal of its own (a pty), keys typed one at a time, Enter sends CR LF."""
    with Rig("teensy-gripper", seed=0, speed=None, sets=rig_sets("ball", "hard", "serial"),
             device_dir=tmp_path) as rig:
        pid, fd = pty.fork()
        if pid == 0:  # the child is the person's terminal session
            os.execv(sys.executable, [sys.executable, "-m", "serial.tools.miniterm", "--eol", "CRLF", "--raw",
                                      rig.port("gripper"), "115200"])
        screen = b""

        def watch(until: bytes, timeout_s: float) -> None:
            nonlocal screen
            deadline = time.monotonic() + timeout_s
            while until not in screen and time.monotonic() < deadline:
                if select.select([fd], [], [], 0.05)[0]:
                    screen += os.read(fd, 4096)
            assert until in screen, screen.decode(errors="replace")[-600:]

        try:
            watch(b"Quit: Ctrl+]", 20.0)
            for line, until in (("VER", b"OK VER protocol=TSG/1.0"), ("OPEN", b"OK OPEN"), ("CLOSE 3", b"OK CLOSE"),
                                ("TEST force=3 rate=5", b"EV TEST DONE")):
                for ch in line:
                    os.write(fd, ch.encode())
                    time.sleep(0.005)
                os.write(fd, b"\r")
                watch(until, 60.0)
            os.write(fd, b"\x1d")  # Ctrl-] quits miniterm
            watch(b"--- exit ---", 10.0)
        finally:
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            os.waitpid(pid, 0)
            os.close(fd)
        text = screen.decode(errors="replace")
        assert "result=ACQUIRED" in text and "\nF " in text.replace("\r", "")


def _emulate(tmp_path: Path, name: str, sets: list[str], speed: list[str]) -> tuple[subprocess.Popen[str], Path]:
    ports = tmp_path / f"{name}.json"
    cmd = [sys.executable, "-m", "touchstack.apps.cli", "emulate", "teensy-gripper", *speed, "--seed", "0",
           "--ports-json", str(ports), "--device-dir", str(tmp_path / name), "--status-every", "0"]
    for s in sets:
        cmd += ["--set", s]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 60.0
    while not ports.exists():
        if proc.poll() is not None:
            raise AssertionError(f"touchstack emulate exited {proc.returncode}: {proc.stdout.read()}")  # type: ignore[union-attr]
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("rig did not write its ports JSON within 60 s")
        time.sleep(0.05)
    return proc, ports


def _run_test(ports: Path) -> tuple[TactileTestResult, dict[str, int]]:
    cfg = load_config(ports)
    drv = open_device(cfg.devices["gripper"].entry() | {"stream_rate_hz": 0.0}, name="gripper")
    assert isinstance(drv, TeensyGripper)
    with drv as g:
        res = g.run_tactile_test(force_n=4.0, max_force_n=10.0, max_deformation_m=0.006, rate_hz=100.0)
        return res, g.health.snapshot()


@pytest.mark.parametrize("link", ["serial", "can"])
def test_driver_runs_the_tactile_test_from_another_process(tmp_path: Path, link: str) -> None:
    """Seed 002's objects, each state in its own rig process; the cleaned 14-vectors differ between states."""
    cleaned: dict[tuple[str, str], np.ndarray] = {}
    results: dict[tuple[str, str], Any] = {}
    errors: list[BaseException] = []
    jobs = [(o, s) for o, ss in STATES.items() for s in ss]
    # CAN (python-can udp_multicast on loopback) at real time: a rig running many times faster than real time
    # outruns the receiving socket, and lost frames would only be counted, not delivered
    speed = ["--speed", "1"] if link == "can" else ["--fast"]

    def one(i: int, obj: str, state: str) -> None:
        try:
            sets = rig_sets(obj, state, link)
            if link == "can":  # two grippers on one bus at a time: distinct node ids, as on a real bus
                sets += [f'gripper.can_channel="239.74.164.10"', f"gripper.can_node={1 + i}"]
            proc, ports = _emulate(tmp_path, f"{obj}-{state}", sets, speed)
            try:
                res, health = _run_test(ports)
            finally:
                proc.terminate()
                proc.wait(timeout=20)
            results[(obj, state)] = (res.result, res.force_n, res.deformation_m, health)
            cleaned[(obj, state)] = clean_tactile_test(res.taxels_n)
        except BaseException as e:  # reported below, per object
            errors.append(e)

    for pair in range(0, len(jobs), 2):  # two rigs at a time: the machine has two cores
        threads = [threading.Thread(target=one, args=(i, *jobs[i])) for i in range(pair, min(pair + 2, len(jobs)))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=240)
    if errors:
        raise errors[0]
    for (obj, state), (result, force_n, deform_m, health) in results.items():
        assert result in ("ACQUIRED", "DEFORM_LIMIT"), (obj, state, result)
        assert health["protocol_errors"] == 0 and health["frames"] > 100, (obj, state, health)
        assert cleaned[(obj, state)].sum() > 0.5, (obj, state, cleaned[(obj, state)])
    for obj, (a, b) in STATES.items():
        va, vb = cleaned[(obj, a)], cleaned[(obj, b)]
        # differ by more than the sensor noise (σ ≈ 7.5 mN per taxel): an L2 distance well above 14 taxels' noise
        assert np.linalg.norm(va - vb) > 0.1, (obj, va, vb)
        # and the softer state deforms more before the force is acquired
        soft, hard = (b, a) if (obj, b) != ("tomato", "unripe") else (a, b)
        assert results[(obj, soft)][2] > results[(obj, hard)][2], (obj, results[(obj, soft)], results[(obj, hard)])


def test_corrupted_lines_from_the_rig_are_rejected_and_counted(tmp_path: Path) -> None:
    # 5x, not as fast as possible: the in-process physics thread can starve the driver's reader past 0.5 s
    with Rig("teensy-gripper", seed=3, speed=5.0, sets=rig_sets("tomato", "ripe", "serial"),
             device_dir=tmp_path) as rig:
        drv = open_device(rig.ports_json()["gripper"] | {"stream_rate_hz": 0.0, "timeout_s": 0.5, "retries": 5},
                          name="gripper")
        assert isinstance(drv, TeensyGripper)
        with drv as g:
            clean_run = g.run_tactile_test(rate_hz=200.0)
            before = rig.slots["gripper"].faults.counts.corrupted
            rig.faults.corrupt("gripper", probability=0.002, count=30, direction="to_host")
            noisy = g.run_tactile_test(rate_hz=200.0)
            hits = rig.slots["gripper"].faults.counts.corrupted - before
            h = g.health.snapshot()
    assert 10 <= hits <= 30
    assert 0 < h["protocol_errors"] == g.rejected_lines <= 2 * hits  # a flip to '\n' splits a line in two
    assert h["drops"] >= 1
    assert noisy.result == clean_run.result == "ACQUIRED"
    # every frame that got through is a valid one: no value outside what the device can send
    assert np.all(np.abs(noisy.taxels_n) < 20.0) and np.all((noisy.opening_m >= 0) & (noisy.opening_m <= 0.111))
    assert len(noisy.times_s) < len(clean_run.times_s) + 20
