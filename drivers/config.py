"""Device configs: a TOML file naming devices (or the JSON ``--ports-json`` file a running rig writes).

TOML::

    rig = "bench"                       # the <rig> part of bus keys
    [bus]                               # zenoh session settings, see touchstack.apps.bus
    mode = "peer"
    [devices.gripper]
    type = "teensy-gripper"
    port = "/dev/ttyACM0"               # or the emulator's pty symlink: only this line changes
    stream_rate_hz = 100                # options of the type (touchstack devices lists them)

JSON (written by ``touchstack emulate --ports-json``): ``{"gripper": {"type": "teensy-gripper", "port": "..."}}``,
optionally with ``"rig"`` and ``"bus"`` keys.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from .errors import ConfigError


@dataclass(frozen=True)
class DeviceConfig:
    name: str
    type: str
    port: str
    options: dict[str, Any] = field(default_factory=dict)

    def entry(self) -> dict[str, Any]:
        return {"type": self.type, "port": self.port, **self.options}


@dataclass(frozen=True)
class StackConfig:
    source: str
    rig: str
    bus: dict[str, Any]
    devices: dict[str, DeviceConfig]


_TOP_KEYS = ("rig", "bus", "devices")


def load_config(path: str | Path) -> StackConfig:
    p = Path(path)
    src = str(p)
    try:
        text = p.read_text()
    except OSError as e:
        raise ConfigError(f"cannot read config: {e.strerror}", source=src) from None
    try:
        raw: dict[str, Any] = json.loads(text) if p.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"not valid {'JSON' if p.suffix == '.json' else 'TOML'}: {e}", source=src) from None
    return parse_config(raw, source=src, default_rig=p.stem, flat=p.suffix == ".json")


def parse_config(raw: Mapping[str, Any], *, source: str = "<config>", default_rig: str = "rig",
                 flat: bool = True) -> StackConfig:
    """``flat``: device names may sit at the top level (the ports-JSON form); TOML files need ``[devices.NAME]``."""
    if "devices" in raw or not flat:
        if "devices" not in raw:
            raise ConfigError("no [devices] table", source=source, key="devices",
                              allowed="[devices.NAME] tables with type and port"
                                      + (f" (found top-level {', '.join(map(repr, raw))})" if raw else ""))
        devices_raw = raw["devices"]
        unknown = [k for k in raw if k not in _TOP_KEYS]
        if unknown:
            raise ConfigError("unknown top-level key", source=source, key=unknown[0], allowed=", ".join(_TOP_KEYS))
    else:  # the ports-json form: device names at the top
        # keys starting with "_" are rig metadata (the emulated rig's "_control" socket), not devices
        devices_raw = {k: v for k, v in raw.items() if k not in ("rig", "bus") and not k.startswith("_")}
    if not isinstance(devices_raw, Mapping) or not devices_raw:
        raise ConfigError("no devices configured", source=source, key="devices",
                          allowed="a table [devices.NAME] with type and port")
    devices: dict[str, DeviceConfig] = {}
    for name, entry in devices_raw.items():
        key = f"devices.{name}"
        if not isinstance(entry, Mapping):
            raise ConfigError("must be a table", source=source, key=key, value=entry)
        for req in ("type", "port"):
            if req not in entry:
                raise ConfigError("missing key", source=source, key=f"{key}.{req}")
        devices[name] = DeviceConfig(name, str(entry["type"]), str(entry["port"]),
                                     {k: v for k, v in entry.items() if k not in ("type", "port")})
    rig = str(raw.get("rig", default_rig))
    bus = raw.get("bus", {})
    if not isinstance(bus, Mapping):
        raise ConfigError("must be a table", source=source, key="bus", value=bus)
    return StackConfig(source, rig, dict(bus), devices)


def _coerce(value: Any, tp: Any, *, source: str, key: str) -> Any:
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, source=source, key=key)
            except ConfigError as e:
                errors.append(e)
        raise errors[0]
    if origin is typing.Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise ConfigError("value not allowed", source=source, key=key, value=value,
                              allowed=", ".join(repr(a) for a in allowed))
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError("expected a list", source=source, key=key, value=value)
        args = typing.get_args(tp)
        elem = args[0] if args else Any
        return tuple(_coerce(v, elem, source=source, key=key) for v in value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError("expected true or false", source=source, key=key, value=value)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError("expected a number", source=source, key=key, value=value)
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError("expected an integer", source=source, key=key, value=value)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError("expected a string", source=source, key=key, value=value)
        return value
    return value


def build_options(options_cls: type[Any], raw: Mapping[str, Any], *, source: str = "", prefix: str = "") -> Any:
    """Check ``raw`` against the options dataclass and build it; every error names the key and what is allowed."""
    if not dataclasses.is_dataclass(options_cls):
        return options_cls()
    hints = typing.get_type_hints(options_cls)
    fields = {f.name: f for f in dataclasses.fields(options_cls)}
    where = f"{prefix}." if prefix else ""
    kwargs: dict[str, Any] = {}
    for k, v in raw.items():
        if k not in fields:
            raise ConfigError("unknown option", source=source, key=f"{where}{k}",
                              allowed=", ".join(["type", "port", *fields]))
        kwargs[k] = _coerce(v, hints[k], source=source, key=f"{where}{k}")
    try:
        obj = options_cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e), source=source, key=prefix) from None
    check = getattr(obj, "validate", None)
    if callable(check):
        try:
            check()
        except ValueError as e:
            raise ConfigError(str(e), source=source, key=prefix) from None
    return obj
