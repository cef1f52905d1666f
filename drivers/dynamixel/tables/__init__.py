"""Dynamixel control tables as data: one ``<model>.toml`` (model facts, roles) and one ``<model>.csv`` (the items,
transcribed from the ROBOTIS e-Manual) per model and protocol.

A *role* is what driver and emulator mean ("goal_position", "present_load", "torque_limit"); each model maps roles onto
its own item names, because the same idea lives at different addresses (and sometimes as a different quantity: the
XM430 has Present Current where the MX-28 has Present Load). Limits that depend on other items (``goal_position`` in
``min_position_limit .. max_position_limit``) are written as item names, resolved against the servo's present table.
"""

from __future__ import annotations

import csv
import functools
import io
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

from ...errors import ConfigError


@dataclass(frozen=True)
class Item:
    name: str
    address: int
    size: int
    access: str  # "R" or "RW"
    area: str  # "EEPROM" or "RAM"
    initial: int | None
    min: int | str | None  # an int, an item name, "-item", or None (read-only / unchecked)
    max: int | str | None
    encoding: str  # "unsigned", "signed" (two's complement), "dir10" (1.0 sign-magnitude, bit 10 = CW)
    unit: str
    si_scale: float
    si_unit: str

    @property
    def writable(self) -> bool:
        return self.access == "RW"

    def decode(self, raw: int) -> int:
        """Register bits → signed integer value."""
        if self.encoding == "signed" and raw >= 1 << (8 * self.size - 1):
            return raw - (1 << (8 * self.size))
        if self.encoding == "dir10":
            mag = raw & 0x3FF
            return -mag if raw & 0x400 else mag  # bit 10 set = CW = negative
        return raw

    def encode(self, value: int) -> int:
        """Integer value → register bits (inverse of :meth:`decode`)."""
        if self.encoding == "dir10":
            return (min(abs(value), 0x3FF)) | (0x400 if value < 0 else 0)
        return value & ((1 << (8 * self.size)) - 1)

    def to_si(self, value: int) -> float:
        return value * self.si_scale

    def from_si(self, value_si: float) -> int:
        return int(round(value_si / self.si_scale))


def _bound(text: str) -> int | str | None:
    text = text.strip()
    if not text:
        return None
    try:
        return int(text)
    except ValueError:
        return text


@dataclass(frozen=True)
class ControlTable:
    key: str
    model: str
    protocol: int
    model_number: int
    items: dict[str, Item]
    facts: dict[str, Any]
    roles: dict[str, str]
    _by_address: dict[int, Item] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._by_address.update({it.address: it for it in self.items.values()})

    # -- lookup -------------------------------------------------------------------------------------------------
    def item(self, name: str) -> Item:
        """An item by its control-table name or by role."""
        it = self.items.get(name) or self.items.get(self.roles.get(name, ""))
        if it is None:
            raise ConfigError(f"{self.model} (Protocol {self.protocol}.0) has no control-table item {name!r}",
                              allowed=", ".join(self.items))
        return it

    def has(self, name: str) -> bool:
        return name in self.items or self.roles.get(name, "") in self.items

    def role(self, role: str) -> Item | None:
        name = self.roles.get(role)
        return self.items.get(name) if name else None

    def at(self, address: int) -> Item | None:
        return self._by_address.get(address)

    @property
    def size(self) -> int:
        """Bytes of register memory the table spans."""
        return max(it.address + it.size for it in self.items.values())

    @property
    def eeprom_end(self) -> int:
        return int(self.facts["eeprom_end"])

    def initial_memory(self) -> bytearray:
        """The register image after a factory reset (items without an initial value read 0)."""
        mem = bytearray(self.size)
        for it in self.items.values():
            if it.initial is not None:
                mem[it.address:it.address + it.size] = it.encode(it.initial).to_bytes(it.size, "little")
        return mem

    # -- limits -------------------------------------------------------------------------------------------------
    def bounds(self, name: str, values: Mapping[str, int]) -> tuple[int | None, int | None]:
        """(min, max) of ``name`` given the present values of the items its limits refer to."""
        it = self.item(name)
        lo, hi = self._resolve(it.min, values), self._resolve(it.max, values)
        mode = values.get("operating_mode")
        if it is self.role("goal_position") and mode == 4 and "extended_position_range" in self.facts:
            r = int(self.facts["extended_position_range"])
            lo, hi = -r, r
        return lo, hi

    @staticmethod
    def _resolve(bound: int | str | None, values: Mapping[str, int]) -> int | None:
        if bound is None or isinstance(bound, int):
            return bound
        neg = bound.startswith("-")
        v = values.get(bound.lstrip("-"))
        if v is None:
            return None
        return -v if neg else v

    # -- facts --------------------------------------------------------------------------------------------------
    def baud_bps(self, value: int) -> int:
        """The baud rate a Baud Rate register value selects."""
        if "baud_table" in self.facts:
            table = {int(k): int(v) for k, v in self.facts["baud_table"].items()}
            if value not in table:
                raise ConfigError(f"{self.model}: baud rate value {value} undefined", allowed=str(table))
            return table[value]
        special = {int(k): int(v) for k, v in self.facts.get("baud_special", {}).items()}
        if value in special:
            return special[value]
        return int(round(int(self.facts["baud_divisor_bps"]) / (value + 1)))

    def baud_value(self, bps: int) -> int:
        """The register value closest to ``bps`` (1.0's divisor table cannot hit 57600 exactly: 34 → 57142)."""
        if "baud_table" in self.facts:
            for k, v in self.facts["baud_table"].items():
                if int(v) == bps:
                    return int(k)
            raise ConfigError(f"{self.model}: no Baud Rate value for {bps} bps",
                              allowed=", ".join(str(v) for v in self.facts["baud_table"].values()))
        return min(range(0, 255), key=lambda v: abs(self.baud_bps(v) - bps))

    @property
    def position_scale_rad(self) -> float:
        return self.item("present_position").si_scale

    @property
    def center(self) -> int:
        return int(self.facts.get("center", 2048))

    @property
    def stall_torque_nm(self) -> float:
        return float(self.facts["stall_torque_nm"])


_MODEL_FILES = ("mx28_p1", "mx28_p2", "xm430_w350")


def _read_text(name: str) -> str:
    return resources.files(__name__).joinpath(name).read_text(encoding="utf-8")


def load_table(key: str) -> ControlTable:
    """A table by key (``mx28-p1``, ``mx28-p2``, ``xm430-w350``) or file stem."""
    stem = key.replace("-", "_").lower()
    if stem not in _MODEL_FILES:
        raise ConfigError("unknown Dynamixel model table", value=key, allowed="mx28-p1, mx28-p2, xm430-w350")
    return _load(stem)


@functools.cache
def _load(stem: str) -> ControlTable:
    facts = tomllib.loads(_read_text(f"{stem}.toml"))
    items: dict[str, Item] = {}
    for row in csv.DictReader(io.StringIO(_read_text(str(facts["table"])))):
        items[row["name"]] = Item(
            name=row["name"], address=int(row["address"]), size=int(row["size"]), access=row["access"],
            area=row["area"], initial=int(row["initial"]) if row["initial"].strip() else None,
            min=_bound(row["min"]), max=_bound(row["max"]), encoding=row["encoding"], unit=row["unit"],
            si_scale=float(row["si_scale"]), si_unit=row["si_unit"])
    roles = dict(facts.pop("roles", {}))
    return ControlTable(key=str(facts["key"]), model=str(facts["model"]), protocol=int(facts["protocol"]),
                        model_number=int(facts["model_number"]), items=items, facts=facts, roles=roles)


def all_tables() -> list[ControlTable]:
    return [load_table(k) for k in _MODEL_FILES]


def table_for(protocol: int, model_number: int) -> ControlTable | None:
    """The table of the model that answers ``model_number`` under ``protocol`` (None when we have none)."""
    for t in all_tables():
        if t.protocol == protocol and t.model_number == model_number:
            return t
    return None


def table_for_model(model: str, protocol: int) -> ControlTable:
    """By model name as a config says it (``MX-28``, ``mx28``, ``XM430-W350``) and protocol."""
    want = model.replace("-", "").replace("_", "").lower()
    for t in all_tables():
        if t.protocol == protocol and t.model.replace("-", "").lower() == want:
            return t
    raise ConfigError(f"no control table for model {model!r} under Protocol {protocol}.0",
                      allowed=", ".join(f"{t.model} (Protocol {t.protocol}.0)" for t in all_tables()))
