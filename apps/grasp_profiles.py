"""Gripper profiles for the grasp apps (``apps/grippers.toml``): which rig, which device, where force comes from."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from touchstack.drivers.errors import ConfigError

from .gripper_client import ForceSource

PROFILES_FILE = Path(__file__).with_name("grippers.toml")


@dataclass(frozen=True)
class GripperProfile:
    name: str
    rig: str
    liquid_rig: str
    gripper: str
    open_m: float
    force: ForceSource
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    description: str = ""
    #: devices the apps need served (default: every device of the rig)
    serve_only: tuple[str, ...] | None = None


def _profile(name: str, raw: dict[str, Any], source: str) -> GripperProfile:
    for key in ("rig", "gripper", "open_m"):
        if key not in raw:
            raise ConfigError("missing key", source=source, key=f"{name}.{key}")
    f = dict(raw.get("force", {"kind": "tactile"}))
    if "fingers" in f:
        f["fingers"] = tuple(tuple(int(i) for i in idx) for idx in f["fingers"])
    try:
        force = ForceSource(**f)
    except TypeError as e:
        raise ConfigError(str(e), source=source, key=f"{name}.force") from None
    if force.kind not in ("tactile", "pressure", "effort"):
        raise ConfigError("unknown force source", source=source, key=f"{name}.force.kind", value=force.kind,
                          allowed="tactile, pressure, effort")
    return GripperProfile(name, str(raw["rig"]), str(raw.get("liquid_rig", raw["rig"])), str(raw["gripper"]),
                          float(raw["open_m"]), force, {k: dict(v) for k, v in raw.get("options", {}).items()},
                          str(raw.get("description", "")),
                          tuple(raw["serve_only"]) if "serve_only" in raw else None)


def profiles(path: Path = PROFILES_FILE) -> dict[str, GripperProfile]:
    raw = tomllib.loads(path.read_text())
    return {n: _profile(n, v, str(path)) for n, v in raw.items()}


def load_profile(spec: str) -> GripperProfile:
    """A built-in profile name, or a TOML file holding one profile table (the first)."""
    builtin = profiles()
    if spec in builtin:
        return builtin[spec]
    p = Path(spec)
    if p.suffix == ".toml" and p.exists():
        raw = tomllib.loads(p.read_text())
        if not raw:
            raise ConfigError("no gripper profile in file", source=spec)
        name, table = next(iter(raw.items()))
        return _profile(name, table, spec)
    raise ConfigError("unknown gripper", key="--gripper", value=spec,
                      allowed=", ".join(builtin) + ", or a TOML file with a profile table")
