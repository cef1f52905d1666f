"""Rig files: which world, scene and device emulators one rig process runs (TOML).

::

    name = "teensy-gripper"          # used in the default device dir and on the bus
    description = "…"                # optional, shown by `touchstack emulate --list`
    physics_hz = 1000                # ≥ 1 kHz for contact-rich grasping
    seed = 0                         # optional; --seed overrides
    plugins = ["mypkg.emulators"]    # optional: modules to import first (emulators registered outside touchstack)
    [scene]                          # handed to touchstack.emulators.scene.build_scene(world, scene)
    gripper = "teensy"
    objects = [{ name = "ball", state = "soft" }]
    [devices.gripper]
    emulator = "teensy-gripper"      # a type registered with @register_emulator
    stream_rate_hz = 100             # every other key is an option of that emulator

``--set KEY=VALUE`` overrides: ``NAME.KEY`` sets an option of device NAME, ``scene.KEY`` a scene key, a bare
``KEY`` a top-level key. Values are TOML scalars (``1.0``, ``true``, ``"text"``, ``[1, 2]``); anything that does not
parse as TOML is taken as a string.
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from touchstack.drivers.errors import ConfigError

RIGS_DIR = Path(__file__).parent / "rigs"
TOP_KEYS = ("name", "description", "physics_hz", "seed", "plugins", "scene", "devices")


@dataclass(frozen=True)
class DeviceSpec:
    name: str
    emulator: str
    options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RigSpec:
    name: str
    physics_hz: float
    seed: int
    scene: dict[str, Any]
    devices: dict[str, DeviceSpec]
    description: str = ""
    plugins: tuple[str, ...] = ()
    source: str = "<rig>"


def builtin_rigs() -> dict[str, Path]:
    """Built-in rig files by name (``emulators/rigs/*.toml``; device issues add theirs)."""
    return {p.stem: p for p in sorted(RIGS_DIR.glob("*.toml"))}


def resolve_rig(rig: str | Path) -> Path:
    p = Path(rig)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ConfigError("rig file not found", source=str(p), allowed="a .toml path or a built-in rig name "
                              "(touchstack emulate --list)")
        return p
    rigs = builtin_rigs()
    if str(rig) not in rigs:
        raise ConfigError("unknown rig", value=str(rig),
                          allowed=f"a .toml path or one of: {', '.join(rigs) or '(no built-in rigs yet)'}")
    return rigs[str(rig)]


def parse_value(text: str) -> Any:
    """A ``--set`` value as a TOML scalar or array; a bare word stays a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(raw: dict[str, Any], sets: list[str], *, source: str = "--set") -> dict[str, Any]:
    out = copy.deepcopy(raw)
    devices = out.get("devices", {})
    for item in sets:
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ConfigError("expected KEY=VALUE", source=source, value=item,
                              allowed="NAME.KEY=V (a device option), scene.KEY=V, or a top-level KEY=V")
        value = parse_value(text.strip())
        head, dot, rest = key.partition(".")
        if not dot:
            if key not in TOP_KEYS or key in ("scene", "devices"):
                raise ConfigError("unknown top-level key", source=source, key=key,
                                  allowed=", ".join(k for k in TOP_KEYS if k not in ("scene", "devices")))
            out[key] = value
        elif head == "scene":
            out.setdefault("scene", {})[rest] = value
        elif head in devices:
            devices[head][rest] = value
        else:
            raise ConfigError("no such device", source=source, key=key,
                              allowed=f"scene.KEY or one of the devices: {', '.join(devices) or '(none)'}")
    return out


def parse_rig(raw: dict[str, Any], *, source: str = "<rig>", default_name: str = "rig") -> RigSpec:
    unknown = [k for k in raw if k not in TOP_KEYS]
    if unknown:
        raise ConfigError("unknown top-level key", source=source, key=unknown[0], allowed=", ".join(TOP_KEYS))
    name = raw.get("name", default_name)
    if not isinstance(name, str) or not name or "/" in name:
        raise ConfigError("name must be a non-empty string without '/'", source=source, key="name", value=name)
    hz = raw.get("physics_hz", 1000)
    if isinstance(hz, bool) or not isinstance(hz, (int, float)) or hz < 1:
        raise ConfigError("physics_hz must be a number ≥ 1", source=source, key="physics_hz", value=hz)
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("seed must be an integer ≥ 0", source=source, key="seed", value=seed)
    scene = raw.get("scene", {})
    if not isinstance(scene, dict):
        raise ConfigError("must be a table", source=source, key="scene", value=scene)
    plugins = raw.get("plugins", [])
    if not isinstance(plugins, list) or not all(isinstance(m, str) for m in plugins):
        raise ConfigError("must be a list of module names", source=source, key="plugins", value=plugins)
    devices_raw = raw.get("devices", {})
    if not isinstance(devices_raw, dict):
        raise ConfigError("must be a table of [devices.NAME] tables", source=source, key="devices")
    devices: dict[str, DeviceSpec] = {}
    for dname, entry in devices_raw.items():
        key = f"devices.{dname}"
        if not isinstance(entry, dict):
            raise ConfigError("must be a table", source=source, key=key, value=entry)
        if not dname or "/" in dname or dname.startswith("_") or dname in ("rig", "bus"):
            raise ConfigError("device names must be non-empty, without '/', not start with '_' and not be "
                              "'rig' or 'bus'", source=source, key=key)
        emu = entry.get("emulator")
        if not isinstance(emu, str) or not emu:
            raise ConfigError("missing emulator type", source=source, key=f"{key}.emulator",
                              allowed="a registered emulator (touchstack emulate --list shows them)")
        devices[dname] = DeviceSpec(dname, emu, {k: v for k, v in entry.items() if k != "emulator"})
    return RigSpec(name=name, physics_hz=float(hz), seed=seed, scene=dict(scene), devices=devices,
                   description=str(raw.get("description", "")), plugins=tuple(plugins), source=source)


def load_rig(rig: str | Path | dict[str, Any], sets: list[str] | None = None) -> RigSpec:
    """A rig from a TOML path, a built-in name or an already-parsed dict, with ``--set`` overrides applied."""
    if isinstance(rig, dict):
        raw, source, stem = rig, "<rig dict>", str(rig.get("name", "rig"))
    else:
        path = resolve_rig(rig)
        source, stem = str(path), path.stem
        try:
            raw = tomllib.loads(path.read_text())
        except OSError as e:
            raise ConfigError(f"cannot read rig file: {e.strerror}", source=source) from None
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"not valid TOML: {e}", source=source) from None
    if sets:
        raw = apply_overrides(raw, sets)
    return parse_rig(raw, source=source, default_name=stem)
