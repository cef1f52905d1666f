"""Rig files: parsing, --set overrides and the errors a user sees."""

from __future__ import annotations

import pytest

from touchstack.drivers.errors import ConfigError
from touchstack.emulators.rigfile import apply_overrides, builtin_rigs, load_rig, parse_value

RIG_TOML = """
name = "teensy-gripper"
physics_hz = 1000
[scene]
gripper = "teensy"
objects = [{ name = "ball", state = "soft" }]
[devices.gripper]
emulator = "teensy-gripper"
stream_rate_hz = 100
[devices.dxl]
emulator = "dynamixel"
protocol = 2.0
"""


def test_load_and_overrides(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text(RIG_TOML)
    spec = load_rig(p, ["dxl.protocol=1.0", "gripper.stream_rate_hz=250", "scene.gripper=\"pr2\"", "physics_hz=2000",
                        "gripper.label=left"])
    assert spec.name == "teensy-gripper" and spec.physics_hz == 2000.0
    assert spec.devices["dxl"].options == {"protocol": 1.0}
    assert spec.devices["gripper"].emulator == "teensy-gripper"
    assert spec.devices["gripper"].options == {"stream_rate_hz": 250, "label": "left"}
    assert spec.scene["gripper"] == "pr2" and spec.scene["objects"] == [{"name": "ball", "state": "soft"}]


def test_values_parse_as_toml_scalars():
    assert parse_value("1.0") == 1.0 and parse_value("3") == 3 and parse_value("true") is True
    assert parse_value("[1, 2]") == [1, 2] and parse_value("word") == "word" and parse_value('"q"') == "q"


@pytest.mark.parametrize("raw, sets, needle", [
    ({"devices": {"a": {"emulator": "x"}}}, ["b.k=1"], "no such device"),
    ({"devices": {"a": {"emulator": "x"}}}, ["nonsense"], "KEY=VALUE"),
    ({"devices": {"a": {"emulator": "x"}}}, ["bogus=1"], "unknown top-level key"),
])
def test_override_errors(raw, sets, needle):
    with pytest.raises(ConfigError, match=needle):
        apply_overrides(raw, sets)


@pytest.mark.parametrize("raw, needle", [
    ({"devices": {"a": {"stream_rate_hz": 1}}}, "devices.a.emulator: missing emulator type"),
    ({"physics_hz": 0, "devices": {}}, "physics_hz"),
    ({"colour": "red"}, "unknown top-level key"),
    ({"devices": {"_x": {"emulator": "e"}}}, "device names"),
    ({"scene": 3}, "scene: must be a table"),
])
def test_validation_errors_name_the_key(raw, needle):
    with pytest.raises(ConfigError, match=needle):
        load_rig(raw)


def test_unknown_rig_name_lists_builtins():
    with pytest.raises(ConfigError, match="unknown rig"):
        load_rig("no-such-rig-anywhere")
    with pytest.raises(ConfigError, match="rig file not found"):
        load_rig("/nonexistent/rig.toml")


def test_builtin_rigs_parse():
    for name, path in builtin_rigs().items():
        spec = load_rig(name)
        assert spec.devices, f"built-in rig {path} has no devices"


def test_unknown_emulator_is_a_clear_error(tmp_path):
    from touchstack.emulators.rig import Rig

    with pytest.raises(ConfigError, match="unknown emulator 'nope'"):
        Rig({"name": "x", "devices": {"a": {"emulator": "nope"}}}, device_dir=tmp_path).start()


def test_bad_channel_fails_cleanly_and_leaves_nothing(tmp_path):
    from rig_emulators import rig_dict

    from touchstack.emulators.rig import Rig

    rig = rig_dict(good={"emulator": "test-echo"}, bad={"emulator": "test-counter", "kind": "serial-over-pigeon"})
    with pytest.raises(ConfigError, match="devices.bad: unknown stream kind"):
        Rig(rig, device_dir=tmp_path / "dev").start()
    assert not (tmp_path / "dev").exists()
