"""Config errors: one clear message naming the file, the key, the value and what is allowed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from touchstack.apps.bus import parse_bus_config
from touchstack.drivers import ConfigError, device_types, load_config, open_device


def write(tmp_path: Path, text: str, name: str = "rig.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def error_of(path: Path) -> ConfigError:
    with pytest.raises(ConfigError) as e:
        cfg = load_config(path)
        for name, dev in cfg.devices.items():
            open_device(dev.entry(), name=name, source=cfg.source)
        parse_bus_config(cfg.bus, source=cfg.source)
    return e.value


def test_unreadable_and_unparsable(tmp_path: Path) -> None:
    e = error_of(tmp_path / "missing.toml")
    assert "missing.toml" in str(e) and "cannot read config" in str(e)
    e = error_of(write(tmp_path, "[devices.g\ntype = 1"))
    assert "rig.toml" in str(e) and "not valid TOML" in str(e)
    e = error_of(write(tmp_path, "{", "ports.json"))
    assert "ports.json" in str(e) and "not valid JSON" in str(e)


@pytest.mark.parametrize("text, key, fragments", [
    ('rig = "a"\nrate = 1\n[devices.g]\ntype = "x"\nport = "y"', "rate",
     ["unknown top-level key", "allowed: rig, bus, devices"]),
    ('rig = "a"\n[devices]\n', "devices", ["no devices configured", "allowed: a table [devices.NAME]"]),
    ('[devices]\ng = 3\n', "devices.g", ["must be a table", "(got 3)"]),
    ('[devices.g]\nport = "/dev/ttyACM0"\n', "devices.g.type", ["missing key"]),
    ('[devices.g]\ntype = "teensy-gripper"\n', "devices.g.port", ["missing key"]),
    ('[devices.g]\ntype = "teensy-griper"\nport = "/dev/ttyACM0"\n', "devices.g.type",
     ["unknown device type", "(got 'teensy-griper')", "teensy-gripper"]),
    ('[devices.g]\ntype = "teensy-gripper"\nport = "/dev/ttyACM0"\nstream_rate = 50\n', "devices.g.stream_rate",
     ["unknown option", "allowed: type, port, stream_rate_hz"]),
    ('[devices.g]\ntype = "teensy-gripper"\nport = "/dev/ttyACM0"\nstream_rate_hz = "fast"\n',
     "devices.g.stream_rate_hz", ["expected a number", "(got 'fast')"]),
    ('[devices.g]\ntype = "teensy-gripper"\nport = "/dev/ttyACM0"\nstream_rate_hz = 5000\n', "devices.g",
     ["stream_rate_hz must be within 0..1000"]),
    ('[bus]\nmode = "broker"\n[devices.g]\ntype = "teensy-gripper"\nport = "/dev/ttyACM0"\n', "bus.mode",
     ["value not allowed", "(got 'broker')", "'peer', 'client', 'router'"]),
    ('[bus]\nconect = []\n[devices.g]\ntype = "teensy-gripper"\nport = "/dev/ttyACM0"\n', "bus.conect",
     ["unknown bus key", "allowed: mode, connect, listen"]),
])
def test_error_names_file_key_value_allowed(tmp_path: Path, text: str, key: str, fragments: list[str]) -> None:
    if "teensy-gripper" in text and "teensy-gripper" not in device_types():
        pytest.fail("the teensy-gripper driver must be registered (drivers/teensy/driver.py)")
    e = error_of(write(tmp_path, text))
    assert e.source.endswith("rig.toml") and e.key == key
    assert str(e).startswith(f"{e.source}: {key}: ")
    for f in fragments:
        assert f in str(e)


def test_ports_json_is_a_config(tmp_path: Path) -> None:
    p = write(tmp_path, '{"rig": "lab", "gripper": {"type": "teensy-gripper", "port": "/tmp/x/gripper"}}',
              "ports.json")
    cfg = load_config(p)
    assert cfg.rig == "lab" and cfg.devices["gripper"].port == "/tmp/x/gripper"
    assert load_config(write(tmp_path, '{"g": {"type": "t", "port": "p"}}', "bench.json")).rig == "bench"


def test_serve_reports_config_error_and_exits_2(tmp_path: Path) -> None:
    p = write(tmp_path, '[devices.g]\ntype = "nope"\nport = "/dev/null"\n')
    r = subprocess.run([sys.executable, "-m", "touchstack.apps.cli", "serve", str(p), "--no-multicast"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert f"touchstack serve: error: {p}: devices.g.type: unknown device type (got 'nope'); allowed: " in r.stderr


def test_serve_names_the_device_that_cannot_start(tmp_path: Path) -> None:
    missing = tmp_path / "no-such-tty"
    p = write(tmp_path, f'[devices.g]\ntype = "teensy-gripper"\nport = "{missing}"\n')
    r = subprocess.run([sys.executable, "-m", "touchstack.apps.cli", "serve", str(p), "--no-multicast"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert f"cannot start devices.g (teensy-gripper on {missing})" in r.stderr
    assert f"cannot open serial port {missing}" in r.stderr


def test_serve_rejects_names_that_cannot_be_keys(tmp_path: Path) -> None:
    p = write(tmp_path, 'rig = "my rig"\n[devices.g]\ntype = "teensy-gripper"\nport = "/dev/null"\n')
    r = subprocess.run([sys.executable, "-m", "touchstack.apps.cli", "serve", str(p), "--no-multicast"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert f"{p}: rig: rig 'my rig' cannot be part of a zenoh key" in r.stderr
