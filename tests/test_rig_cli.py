"""``touchstack emulate`` as a process: ports JSON once serving, SIGTERM shuts down cleanly and removes symlinks."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import serial

from touchstack.apps.cli import main
from touchstack.drivers import load_config

TESTS = Path(__file__).parent

RIG = """
name = "cli-rig"
plugins = ["rig_emulators"]
[devices.counter]
emulator = "test-counter"
rate_hz = 20
[devices.adc]
emulator = "test-adc"
"""


def test_emulate_process_serves_and_shuts_down_cleanly(tmp_path):
    (tmp_path / "rig.toml").write_text(RIG)
    ports = tmp_path / "ports.json"
    dev = tmp_path / "dev"
    env = {**os.environ, "PYTHONPATH": f"{TESTS}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.Popen([sys.executable, "-m", "touchstack.apps.cli", "emulate", str(tmp_path / "rig.toml"),
                             "--speed", "2", "--seed", "4", "--set", "counter.rate_hz=200", "--device-dir", str(dev),
                             "--ports-json", str(ports), "--status-every", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 30
        while not ports.exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "rig did not write its ports JSON"
            time.sleep(0.05)
        cfg = load_config(ports)
        assert cfg.rig == "cli-rig" and set(cfg.devices) == {"counter", "adc"}
        assert cfg.devices["counter"].port == str(dev / "counter")
        assert cfg.devices["adc"].port.startswith("i2c+tcp://127.0.0.1:")
        assert "_control" in json.loads(ports.read_text())
        with serial.Serial(cfg.devices["counter"].port, 115200, timeout=2) as s:
            s.readline()
            assert b"," in s.readline()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "counter" in out and str(dev / "counter") in out and "achieved real-time factor" in out
    assert not dev.exists() and not ports.exists()


def test_emulate_list_and_help(capsys):
    assert main(["emulate", "--list"]) == 0
    out = capsys.readouterr().out
    assert out.strip()
    assert main(["emulate"]) == 0
    assert "fault" in capsys.readouterr().out


def test_objects_and_squeeze_dispatch_to_the_physics_tools(capsys):
    assert main(["emulate", "objects"]) == 0
    assert "water_bottle" in capsys.readouterr().out
    try:
        main(["emulate", "squeeze", "--help"])
    except SystemExit as e:
        assert e.code == 0
    assert "--object" in capsys.readouterr().out


def test_emulate_errors_exit_2_and_name_the_problem(tmp_path, capsys):
    import signal as sig
    import sys as _sys

    (tmp_path / "rig.toml").write_text(RIG)
    before = (_sys.getswitchinterval(), sig.getsignal(sig.SIGTERM))
    assert main(["emulate", "no-such-built-in-rig"]) == 2
    assert "unknown rig" in capsys.readouterr().err
    assert main(["emulate", str(tmp_path / "rig.toml"), "--set", "ghost.rate_hz=3"]) == 2
    assert "no such device" in capsys.readouterr().err
    assert (_sys.getswitchinterval(), sig.getsignal(sig.SIGTERM)) == before  # nothing left changed
