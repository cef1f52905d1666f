"""Device types by name. ``open_device`` turns one config entry into its typed driver.

Types register themselves with :func:`register_device`. So that lookups never depend on what happened to be imported
first, the registry imports every built-in driver module (cheap: hardware libraries load lazily inside them) and every
third-party module advertised under the ``touchstack.devices`` entry-point group before answering.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import threading
from collections.abc import Mapping
from typing import Any, TypeVar

from .base import Device
from .errors import ConfigError

#: Built-in driver modules; each registers its types on import.
BUILTIN_MODULES: tuple[str, ...] = (
    "touchstack.drivers.teensy.driver",
    "touchstack.drivers.dynamixel.driver",
    "touchstack.drivers.ltc2499.driver",
    "touchstack.drivers.biotac.driver",
    "touchstack.drivers.dsacon32.driver",
    "touchstack.drivers.realsense.driver",
)

_types: dict[str, type[Device[Any]]] = {}
_loaded = False
_lock = threading.Lock()

T = TypeVar("T", bound=type[Device[Any]])


def register_device(cls: T) -> T:
    """Class decorator: make ``cls`` available under ``cls.type_name``."""
    if not cls.type_name:
        raise TypeError(f"{cls.__name__} has no type_name")
    other = _types.get(cls.type_name)
    if other is not None and other is not cls and other.__qualname__ != cls.__qualname__:
        raise TypeError(f"device type {cls.type_name!r} registered twice: {other.__module__} and {cls.__module__}")
    _types[cls.type_name] = cls
    return cls


def _load_all() -> None:
    global _loaded
    with _lock:
        if _loaded:
            return
        for mod in BUILTIN_MODULES:
            try:
                importlib.import_module(mod)
            except ModuleNotFoundError as e:
                # a built-in family not written yet is absent, not an error; a broken import inside one is
                if e.name is None or not mod.startswith(e.name):
                    raise
        for ep in importlib.metadata.entry_points(group="touchstack.devices"):
            ep.load()
        _loaded = True


def device_types() -> dict[str, type[Device[Any]]]:
    _load_all()
    return dict(sorted(_types.items()))


def device_class(type_name: str, *, source: str = "", key: str = "type") -> type[Device[Any]]:
    types = device_types()
    try:
        return types[type_name]
    except KeyError:
        raise ConfigError("unknown device type", source=source, key=key, value=type_name,
                          allowed=", ".join(types) or "(no drivers installed)") from None


def open_device(entry: Mapping[str, Any], *, name: str = "", source: str = "") -> Device[Any]:
    """Build (not yet open) the driver for one config entry ``{type, port, **options}``."""
    from .config import build_options

    prefix = f"devices.{name}" if name else ""
    where = f"{prefix}." if prefix else ""
    if "type" not in entry:
        raise ConfigError("missing key", source=source, key=f"{where}type",
                          allowed=", ".join(device_types()))
    cls = device_class(str(entry["type"]), source=source, key=f"{where}type")
    if "port" not in entry:
        raise ConfigError("missing key", source=source, key=f"{where}port", allowed=cls.port_help or "a port string")
    options = build_options(cls.Options, {k: v for k, v in entry.items() if k not in ("type", "port")},
                            source=source, prefix=prefix)
    return cls(str(entry["port"]), options, name=name)
