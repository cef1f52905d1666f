"""Emulator types by name, as rig files refer to them (``[devices.NAME] emulator = "..."``).

Like the driver registry: emulator modules register with :func:`register_emulator`, and the registry imports every
built-in module before answering, so nothing depends on import order.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TypeVar

from .device import DeviceEmulator

BUILTIN_MODULES: tuple[str, ...] = (
    "touchstack.emulators.teensy",
    "touchstack.emulators.dynamixel",
    "touchstack.emulators.ltc2499",
    "touchstack.emulators.biotac",
    "touchstack.emulators.dsacon32",
    "touchstack.emulators.realsense",
)

_types: dict[str, type[DeviceEmulator]] = {}
_loaded = False

E = TypeVar("E", bound=type[DeviceEmulator])


def register_emulator(name: str) -> Callable[[E], E]:
    def deco(cls: E) -> E:
        _types[name] = cls
        return cls
    return deco


def emulator_types() -> dict[str, type[DeviceEmulator]]:
    global _loaded
    if not _loaded:
        for mod in BUILTIN_MODULES:
            try:
                importlib.import_module(mod)
            except ModuleNotFoundError as e:
                if e.name is None or not mod.startswith(e.name):
                    raise
        _loaded = True
    return dict(sorted(_types.items()))


def emulator_class(name: str) -> type[DeviceEmulator]:
    types = emulator_types()
    if name not in types:
        raise KeyError(f"unknown emulator {name!r}; known: {', '.join(types) or '(none)'}")
    return types[name]
