"""ROS 2 message types and their CDR encoding, without a ROS install.

One rosbags typestore holds the standard ROS 2 (Jazzy) interfaces plus every ``.msg`` file shipped in
``touchstack/apps/msg/<package>/``. Payloads on the bus are CDR (little-endian, with the 4-byte encapsulation header
ROS 2 uses), so rosbag2, MCAP readers, Foxglove and rmw_zenoh all read the same bytes.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from importlib import resources
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.typesys.store import Typestore

from touchstack.drivers.errors import ProtocolError

#: the ROS 2 distribution whose standard interfaces we use (message layouts are identical since Humble)
ROS_DISTRO = Stores.ROS2_JAZZY
_MSG_PACKAGE = "touchstack.apps.msg"


def shipped_msg_files() -> Iterator[tuple[str, str]]:
    """(type name, .msg text) for every definition shipped in the package, e.g. ``tactile_msgs/msg/TactileState``."""
    root = resources.files(_MSG_PACKAGE)
    for pkg in sorted(root.iterdir(), key=lambda p: p.name):
        if not pkg.is_dir() or pkg.name.startswith("_"):
            continue
        for f in sorted(pkg.iterdir(), key=lambda p: p.name):
            if f.name.endswith(".msg"):
                yield f"{pkg.name}/msg/{f.name[:-4]}", f.read_text()


@functools.cache
def typestore() -> Typestore:
    store = get_typestore(ROS_DISTRO)
    types: dict[str, Any] = {}
    for name, text in shipped_msg_files():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def shipped_types() -> tuple[str, ...]:
    return tuple(name for name, _ in shipped_msg_files())


def known(typename: str) -> bool:
    return typename in typestore().types


def _require(typename: str) -> Any:
    try:
        return typestore().types[typename]
    except KeyError:
        raise ProtocolError(f"unknown message type {typename!r}: not a ROS 2 {ROS_DISTRO.value} standard type and "
                            f"not shipped in touchstack/apps/msg; register its .msg definition first") from None


@functools.cache
def _class_and_fields(typename: str) -> tuple[Any, tuple[Any, ...]]:
    return _require(typename), tuple(typestore().fielddefs[typename][1])


def make(typename: str, **fields: Any) -> Any:
    """Build a message; fields left out get their zero value (nested messages included)."""
    cls, fdefs = _class_and_fields(typename)
    kwargs: dict[str, Any] = {}
    for fname, fdesc in fdefs:
        kwargs[fname] = fields.pop(fname) if fname in fields else _zero(fdesc)
    if fields:
        raise TypeError(f"{typename} has no field(s) {sorted(fields)}")
    return cls(**kwargs)


_PRIMITIVE_DTYPES = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8,
    "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32, "int64": np.int64,
    "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
}


def _zero(fdesc: Any) -> Any:
    """Zero value for a rosbags field description (node type 1 base, 2 name, 3 array, 4 sequence)."""
    kind, detail = fdesc
    if kind == 1:  # base type
        base = detail[0]
        return "" if base in ("string", "wstring") else (False if base == "bool" else 0)
    if kind == 2:
        return make(detail)
    sub, count = detail
    if sub[0] == 1 and sub[1][0] in _PRIMITIVE_DTYPES:
        return np.zeros(count if kind == 3 else 0, dtype=_PRIMITIVE_DTYPES[sub[1][0]])
    return [_zero(sub) for _ in range(count)] if kind == 3 else []


def array(values: Any, base: str) -> Any:
    """A primitive sequence as rosbags wants it (a numpy array of the field's dtype)."""
    return np.ascontiguousarray(np.asarray(values, dtype=_PRIMITIVE_DTYPES[base]).ravel())


def encode(msg: Any, typename: str) -> bytes:
    _require(typename)
    return bytes(typestore().serialize_cdr(msg, typename))


def decode(data: bytes | memoryview, typename: str) -> Any:
    _require(typename)
    try:
        return typestore().deserialize_cdr(bytes(data), typename)
    except Exception as e:  # rosbags raises several types for truncated/garbled input
        raise ProtocolError(f"payload is not valid CDR of {typename}: {e}") from None


@functools.cache
def message_definition(typename: str) -> str:
    """The ``ros2msg`` schema text (the type, then ``MSG: pkg/Name`` sections for its dependencies) used by MCAP."""
    _require(typename)
    text, _ = typestore().generate_msgdef(typename, ros_version=2)
    return text


def register_definition(typename: str, text: str) -> None:
    """Teach the typestore a type from its ``ros2msg`` schema text (as the info queryable and MCAP files carry it):
    the type's own fields, then ``MSG: pkg/Name`` sections for dependencies the store does not know yet."""
    store = typestore()
    bodies: dict[str, list[str]] = {typename: []}
    current = typename
    for line in text.splitlines():
        if line.startswith("====="):
            continue
        if line.startswith("MSG: "):
            pkg, _, name = line[5:].strip().partition("/")
            current = f"{pkg}/msg/{name}" if "/msg/" not in line else line[5:].strip()
            bodies[current] = []
            continue
        bodies[current].append(line)
    new: dict[str, Any] = {}
    for name, lines in bodies.items():
        if name not in store.types:
            new.update(get_types_from_msg("\n".join(lines), name))
    if new:
        store.register(new)
    message_definition.cache_clear()
    _class_and_fields.cache_clear()


def type_hash(typename: str) -> str:
    """RIHS01 hash, as rmw_zenoh puts in its key expressions."""
    return str(typestore().hash_rihs01(typename))


# --- time ---------------------------------------------------------------------------------------------------------

def time_msg(t_s: float) -> Any:
    """builtin_interfaces/Time from seconds (device time; NaN becomes 0)."""
    if not math.isfinite(t_s):
        t_s = 0.0
    ns = int(round(t_s * 1e9))
    sec, nanosec = divmod(ns, 1_000_000_000)
    return make("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)


def time_s(stamp: Any) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def header(t_s: float, frame_id: str) -> Any:
    return make("std_msgs/msg/Header", stamp=time_msg(t_s), frame_id=frame_id)


# --- printing -----------------------------------------------------------------------------------------------------

def to_plain(msg: Any, max_items: int | None = None, short_floats: bool = False) -> Any:
    """Message → dicts, lists and scalars (numpy arrays become lists), for printing and JSON. Only the fields of the
    definition appear (not its constants). ``short_floats`` prints float32 values by their shortest float32 repr
    (0.013, not 0.013000000268220901), as ``ros2 topic echo`` does; off, they keep their exact double value."""
    msgtype = getattr(msg, "__msgtype__", None)
    if msgtype is not None:
        # rosbags gives empty messages a placeholder field (the byte ROS 2 puts on the wire), not in the .msg
        names = [f for f, _ in _class_and_fields(msgtype)[1] if f != "structure_needs_at_least_one_member"]
        return {k: to_plain(getattr(msg, k), max_items, short_floats) for k in names}
    if isinstance(msg, np.ndarray):  # cut before converting: an image is a million items
        flat = msg.ravel()[: max_items] if max_items is not None else msg.ravel()
        items = [float(str(x)) for x in flat] if short_floats and msg.dtype == np.float32 else flat.tolist()
        if max_items is not None and msg.size > max_items:
            items.append(f"... ({msg.size} items)")
        return items
    if isinstance(msg, (list, tuple)):
        items = [to_plain(v, max_items, short_floats) for v in (msg if max_items is None else msg[:max_items])]
        if max_items is not None and len(msg) > max_items:
            items.append(f"... ({len(msg)} items)")
        return items
    if isinstance(msg, np.float32) and short_floats:
        return float(str(msg))
    if isinstance(msg, np.generic):
        return msg.item()
    return msg


def format_yaml(msg: Any, max_items: int | None = 32) -> str:
    """Print a message the way ``ros2 topic echo`` does (YAML, nested by indentation)."""
    lines: list[str] = []
    _emit(to_plain(msg, max_items, short_floats=True), 0, lines)
    return "\n".join(lines)


_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "~", ".nan", ".inf", "-.inf"}


def _needs_quotes(v: str) -> bool:
    """Strings YAML would read as something else (numbers, booleans, null) or mangle, are quoted."""
    if v == "" or v.strip() != v or v.lower() in _YAML_WORDS or v[0] in "!&*[]{}|>'\"%@`#,-?":
        return True
    if ": " in v or " #" in v or v.endswith(":"):
        return True
    try:
        float(v)
        return True
    except ValueError:
        return False


def _scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return repr(v) if _needs_quotes(v) else v
    if isinstance(v, float) and math.isnan(v):
        return ".nan"
    return str(v)


def _emit(value: Any, indent: int, lines: list[str]) -> None:
    pad = "  " * indent
    for k, v in value.items():
        if isinstance(v, dict):
            lines.append(f"{pad}{k}:")
            _emit(v, indent + 1, lines)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            lines.append(f"{pad}{k}:")
            for item in v:
                if not isinstance(item, dict):  # the "... (N items)" marker of a truncated list
                    lines.append(f"{pad}- {_scalar(item)}")
                    continue
                sub: list[str] = []
                _emit(item, indent + 1, sub)
                if sub:
                    sub[0] = f"{pad}- " + sub[0][len(pad) + 2:]
                lines.extend(sub)
        elif isinstance(v, list):
            lines.append(f"{pad}{k}: [{', '.join(_scalar(x) for x in v)}]")
        else:
            lines.append(f"{pad}{k}: {_scalar(v)}")
