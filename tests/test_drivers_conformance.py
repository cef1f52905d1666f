"""Every registered driver type against its emulator on a built-in rig, through the config path a user takes
(``open_device`` on an entry of the rig's ports JSON): the lifecycle, frames of the family's type in device-time
order, health counters, clear errors. A new driver type joins by being registered and served by some built-in rig;
a type that no rig serves fails here."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import pytest

from touchstack.drivers import (
    FAMILIES,
    ConfigError,
    DeviceInfo,
    DisconnectedError,
    LifecycleError,
    State,
    TouchstackError,
    device_types,
    open_device,
)
from touchstack.drivers.frames import (
    FingertipFrame,
    GripperState,
    PressureFrame,
    RgbdFrame,
    ServoState,
    TactileFrame,
)
from touchstack.emulators.registry import emulator_types
from touchstack.emulators.rig import Rig
from touchstack.emulators.rigfile import builtin_rigs

FRAME_TYPES = {"gripper": GripperState, "tactile_array": TactileFrame, "servo_bus": ServoState,
               "fingertip": FingertipFrame, "rgbd_camera": RgbdFrame, "pressure": PressureFrame}

#: driver types that ride on another type's emulator: (the emulator's driver type, options for the entry)
VIA: dict[str, tuple[str, dict[str, Any]]] = {
    "dynamixel-gripper": ("dynamixel-bus", {"jaw_id": 1}),
}
#: where nothing answers, for types that do not take a serial path (port 1 on loopback is never served)
ABSENT = {"realsense-d435": "realsense+tcp://127.0.0.1:1", "biotac": "spi+tcp://127.0.0.1:1",
          "ltc2499-hsc": "i2c+tcp://127.0.0.1:1"}
#: small images keep the camera quick; everything else runs at its defaults
OPTIONS: dict[str, dict[str, Any]] = {}
#: rigs a type is preferably tested on (smallest scene)
PREFERRED = {"teensy-gripper": "teensy-gripper", "dsacon32": "three-finger-hand", "realsense-d435": "camera-test"}


def _served_by() -> dict[str, tuple[str, str]]:
    """driver type → (built-in rig, device name) of some rig whose emulator serves that type."""
    emus = emulator_types()
    found: dict[str, tuple[str, str]] = {}
    for rig, path in sorted(builtin_rigs().items()):
        raw = tomllib.loads(Path(path).read_text())
        for dev, entry in (raw.get("devices") or {}).items():
            emu = emus.get(entry.get("emulator", ""))
            if emu is None:
                continue
            t = emu.driver_type
            if t not in found or PREFERRED.get(t) == rig:
                found[t] = (rig, dev)
    return found


TYPES = sorted(device_types())
SERVED = _served_by()


def test_every_family_has_a_frame_type() -> None:
    assert set(FRAME_TYPES) == set(FAMILIES)


@pytest.mark.parametrize("type_name", TYPES)
def test_declares_itself(type_name: str) -> None:
    cls = device_types()[type_name]
    assert cls.type_name == type_name
    assert getattr(cls, "family", "") in FAMILIES, f"{type_name} implements no family interface"
    assert cls.port_help, f"{type_name}: port_help tells users which ports it takes"
    assert (cls.__doc__ or "").strip(), f"{type_name}: a one-line docstring is what `touchstack devices` prints"
    assert dataclasses.is_dataclass(cls.Options)
    cls.Options()  # every option has a default
    with pytest.raises(ConfigError, match="unknown option"):
        open_device({"type": type_name, "port": "/dev/null", "no_such_option": 1})


@pytest.mark.parametrize("type_name", TYPES)
def test_missing_port_is_a_clear_error(type_name: str, tmp_path: Path) -> None:
    port = ABSENT.get(type_name, str(tmp_path / "ttyUSB_absent"))
    dev = open_device({"type": type_name, "port": port, **OPTIONS.get(type_name, {})}, name="absent")
    with pytest.raises(TouchstackError) as e:
        dev.open()
    assert isinstance(e.value, (DisconnectedError, TouchstackError))
    assert dev.state is State.CLOSED


@pytest.mark.parametrize("type_name", TYPES)
def test_lifecycle_and_frames_against_the_emulator(type_name: str, tmp_path: Path) -> None:
    via, via_opts = VIA.get(type_name, (type_name, {}))
    assert via in SERVED, f"no built-in rig serves {via!r}: add its emulator to a rig in emulators/rigs/"
    rig_name, dev_name = SERVED[via]
    # a bounded speed: as fast as possible, the rig's physics thread in this process can starve the driver's reader
    # thread past its wall-clock reply deadline (CI: the Teensy's FLIM went unanswered 3 x 1 s)
    with Rig(rig_name, seed=0, speed=2.0, device_dir=tmp_path / "dev") as rig:
        entry = dict(rig.ports_json()[dev_name], type=type_name, **via_opts, **OPTIONS.get(type_name, {}))
        if type_name != via:
            entry = {k: v for k, v in entry.items() if k in ("type", "port") or k in via_opts
                     or k in {f.name for f in dataclasses.fields(device_types()[type_name].Options)}}
        dev = open_device(entry, name=dev_name)
        family = getattr(dev, "family")
        with pytest.raises(LifecycleError):
            dev.read_frame(timeout_s=0.1)  # not started
        with dev:
            assert dev.state is State.RUNNING
            info = dev.info()
            assert isinstance(info, DeviceInfo) and info.type == type_name
            frames = [dev.read_frame(timeout_s=10.0) for _ in range(5)]
            assert all(isinstance(f, FRAME_TYPES[family]) for f in frames)
            times = [f.device_time_s for f in frames]
            assert times == sorted(times), f"device time runs backwards: {times}"
            seqs = [f.seq for f in frames]
            assert seqs == sorted(seqs)
            h = dev.health.snapshot()
            assert h["frames"] >= 5
            assert h["protocol_errors"] == 0
        assert dev.state is State.CLOSED
        dev.close()  # idempotent
        with pytest.raises(LifecycleError):
            dev.read_frame(timeout_s=0.1)
