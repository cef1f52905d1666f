"""The zenoh bus: sessions from config, key names, the attachment layout, QoS per traffic class, gap counting.

Keys::

    touchstack/<rig>/<device>/<stream>        sensor streams (best effort, newest wins)
    touchstack/<rig>/<device>/cmd/<name>      commands (reliable, blocking)
    touchstack/<rig>/<device>/info            queryable: device info, streams, health, message definitions
    touchstack/<rig>/<device>                 liveliness token of the device node

Every sample's Encoding is ``application/cdr;<ros type>`` (zenoh's schema suffix carries the ROS 2 type name, e.g.
``application/cdr;sensor_msgs/msg/JointState``). Its attachment is :data:`ATTACHMENT` (see :func:`pack_attachment`).
See docs/bus.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import struct
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import zenoh

from touchstack.drivers.config import build_options
from touchstack.drivers.errors import ConfigError, ProtocolError

ROOT = "touchstack"
CDR = "application/cdr"

# --- keys ---------------------------------------------------------------------------------------------------------

_FORBIDDEN = set("/*$#?@ ")


def _chunk(value: str, what: str) -> str:
    if not value or _FORBIDDEN & set(value):
        raise ConfigError(f"{what} {value!r} cannot be part of a zenoh key: it must be non-empty and contain none of "
                          "/ * $ # ? @ or spaces", key=what)
    return value


def device_key(rig: str, device: str) -> str:
    return f"{ROOT}/{_chunk(rig, 'rig')}/{_chunk(device, 'device')}"


def stream_key(rig: str, device: str, stream: str) -> str:
    return f"{device_key(rig, device)}/{_chunk(stream, 'stream')}"


def cmd_key(rig: str, device: str, name: str) -> str:
    return f"{device_key(rig, device)}/cmd/{_chunk(name, 'command')}"


def info_key(rig: str, device: str) -> str:
    return f"{device_key(rig, device)}/info"


def split_key(key: str) -> tuple[str, str, str]:
    """``touchstack/<rig>/<device>/<rest>`` → (rig, device, rest)."""
    parts = str(key).split("/", 3)
    if len(parts) < 3 or parts[0] != ROOT:
        raise ValueError(f"{key!r} is not a touchstack key (touchstack/<rig>/<device>/...)")
    return parts[1], parts[2], parts[3] if len(parts) > 3 else ""


# --- encoding and attachment ----------------------------------------------------------------------------------------

def encoding_for(typename: str) -> zenoh.Encoding:
    return zenoh.Encoding.APPLICATION_CDR.with_schema(typename)


def typename_of(encoding: zenoh.Encoding | str | None) -> str | None:
    """The ROS type named by an ``application/cdr;<type>`` encoding, or None for any other encoding."""
    text = str(encoding) if encoding is not None else ""
    prefix, _, schema = text.partition(";")
    return schema if prefix == CDR and schema else None


#: little-endian: uint64 sequence number (per key, from 0), int64 device time (ns since the device's epoch).
#: Readers accept longer attachments and ignore the bytes after these 16, so fields can be appended later.
ATTACHMENT = struct.Struct("<Qq")


def pack_attachment(seq: int, device_time_s: float) -> bytes:
    return ATTACHMENT.pack(seq, int(round(device_time_s * 1e9)))


def unpack_attachment(data: bytes | None) -> tuple[int, int]:
    """(seq, device_time_ns); raises ProtocolError for a missing or short attachment."""
    if data is None or len(data) < ATTACHMENT.size:
        raise ProtocolError(f"attachment of {0 if data is None else len(data)} bytes; touchstack samples carry "
                            f"{ATTACHMENT.size} (uint64 seq, int64 device time ns, little-endian)")
    seq, t_ns = ATTACHMENT.unpack_from(data)
    return int(seq), int(t_ns)


class GapCounter:
    """Counts sequence gaps per key: messages the publisher sent that this subscriber never saw.

    A jump from n to n+k adds k-1 to ``lost``; a sequence going backwards means the publisher restarted (counted in
    ``restarts``, not as loss); a repeat is counted in ``duplicates``.
    """

    def __init__(self) -> None:
        self._last: dict[str, int] = {}
        self.received = 0
        self.lost = 0
        self.duplicates = 0
        self.restarts = 0
        self._lock = threading.Lock()

    def feed(self, key: str, seq: int) -> int:
        """Record one message; returns how many were lost right before it."""
        with self._lock:
            self.received += 1
            last = self._last.get(key)
            self._last[key] = seq
            if last is None:
                return 0
            if seq == last:
                self.duplicates += 1
                return 0
            if seq < last:
                self.restarts += 1
                return 0
            gap = seq - last - 1
            self.lost += gap
            return gap

    def summary(self) -> str:
        return (f"{self.received} received, {self.lost} lost (sequence gaps), {self.duplicates} duplicates, "
                f"{self.restarts} publisher restarts")


# --- publishers ----------------------------------------------------------------------------------------------------

class StreamPublisher:
    """A sensor stream: best effort, congestion control DROP (newest wins), own sequence counter."""

    def __init__(self, session: zenoh.Session, key: str, typename: str) -> None:
        self.key = key
        self.typename = typename
        self.seq = 0
        self._pub = session.declare_publisher(
            key, encoding=encoding_for(typename), congestion_control=zenoh.CongestionControl.DROP,
            reliability=zenoh.Reliability.BEST_EFFORT, priority=zenoh.Priority.DATA)

    def put(self, payload: bytes, device_time_s: float) -> int:
        seq = self.seq
        self._pub.put(payload, attachment=pack_attachment(seq, device_time_s))
        self.seq += 1
        return seq

    def undeclare(self) -> None:
        self._pub.undeclare()


def put_command(session: zenoh.Session, key: str, payload: bytes, typename: str, seq: int = 0,
                device_time_s: float = 0.0) -> None:
    """Fire-and-forget command: reliable, blocking on congestion, so it is never dropped on the way."""
    session.put(key, payload, encoding=encoding_for(typename), congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.INTERACTIVE_HIGH, attachment=pack_attachment(seq, device_time_s))


def call_command(session: zenoh.Session, key: str, payload: bytes, typename: str, timeout_s: float = 5.0) -> str:
    """Command with an answer: a query the node replies to once the driver has executed it. Returns the reply text;
    raises ProtocolError carrying the node's error message (e.g. a safety limit) or when no node answers."""
    replies = session.get(key, payload=payload, encoding=encoding_for(typename), timeout=timeout_s,
                          congestion_control=zenoh.CongestionControl.BLOCK, priority=zenoh.Priority.INTERACTIVE_HIGH)
    for reply in replies:
        if reply.ok is not None:
            return reply.ok.payload.to_string()
        raise ProtocolError(f"{key}: {reply.err.payload.to_string() if reply.err else 'error'}")
    raise ProtocolError(f"{key}: no node answered within {timeout_s} s (is `touchstack serve` running, and on the "
                        "same zenoh network?)")


def query_json(session: zenoh.Session, selector: str, timeout_s: float = 2.0) -> list[tuple[str, Any]]:
    """(key, decoded JSON) of every reply to a query (e.g. ``touchstack/*/*/info``); error replies are skipped."""
    out: list[tuple[str, Any]] = []
    for reply in session.get(selector, timeout=timeout_s):
        if reply.ok is not None:
            try:
                out.append((str(reply.ok.key_expr), json.loads(reply.ok.payload.to_string())))
            except ValueError:
                continue
    return out


# --- session config -----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BusConfig:
    """Keys of the ``[bus]`` table. Endpoints are zenoh locators such as ``tcp/192.168.1.2:7447`` or
    ``tls/router.lab:7447``; the TLS paths are PEM files."""

    mode: Literal["peer", "client", "router"] = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    multicast_scouting: bool = True
    #: CA that signs the routers' (or peers') certificates
    tls_root_ca_certificate: str = ""
    tls_listen_certificate: str = ""
    tls_listen_private_key: str = ""
    tls_connect_certificate: str = ""
    tls_connect_private_key: str = ""
    tls_enable_mtls: bool = False
    #: a zenoh JSON5 config file to start from; the keys above are applied on top
    zenoh_config: str = ""

    def validate(self) -> None:
        for ep in (*self.connect, *self.listen):
            proto, sep, addr = ep.partition("/")
            if not sep or not proto or not addr:
                raise ValueError(f"endpoint {ep!r} is not a zenoh locator like tcp/127.0.0.1:7447")
        if self.mode == "client" and not self.connect and not self.multicast_scouting:
            raise ValueError("mode 'client' with multicast scouting off needs at least one connect endpoint")


def parse_bus_config(raw: Mapping[str, Any], *, source: str = "") -> BusConfig:
    names = [f.name for f in dataclasses.fields(BusConfig)]
    for k in raw:
        if k not in names:
            raise ConfigError("unknown bus key", source=source, key=f"bus.{k}", allowed=", ".join(names))
    return build_options(BusConfig, raw, source=source, prefix="bus")  # type: ignore[no-any-return]


def zenoh_config(bus: BusConfig) -> zenoh.Config:
    cfg = zenoh.Config.from_file(bus.zenoh_config) if bus.zenoh_config else zenoh.Config()
    cfg.insert_json5("mode", json.dumps(bus.mode))
    if bus.connect:
        cfg.insert_json5("connect/endpoints", json.dumps(list(bus.connect)))
    if bus.listen:
        cfg.insert_json5("listen/endpoints", json.dumps(list(bus.listen)))
    cfg.insert_json5("scouting/multicast/enabled", json.dumps(bus.multicast_scouting))
    tls = {
        "root_ca_certificate": bus.tls_root_ca_certificate, "listen_certificate": bus.tls_listen_certificate,
        "listen_private_key": bus.tls_listen_private_key, "connect_certificate": bus.tls_connect_certificate,
        "connect_private_key": bus.tls_connect_private_key,
    }
    for k, v in tls.items():
        if v:
            cfg.insert_json5(f"transport/link/tls/{k}", json.dumps(v))
    if bus.tls_enable_mtls:
        cfg.insert_json5("transport/link/tls/enable_mtls", "true")
    return cfg


def open_session(bus: BusConfig | None = None) -> zenoh.Session:
    bus = bus or BusConfig()
    try:
        return zenoh.open(zenoh_config(bus))
    except zenoh.ZError as e:
        raise ConfigError(f"cannot open the zenoh session: {e}", key="bus",
                          allowed="check the endpoints (is the port free / the router up?) and TLS paths") from None


# --- command-line options shared by every bus command ----------------------------------------------------------------

def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("bus (zenoh) options; they override a config file's [bus] table")
    g.add_argument("--mode", choices=("peer", "client", "router"), help="zenoh mode (default peer)")
    g.add_argument("--connect", action="append", metavar="ENDPOINT", default=None,
                   help="endpoint to connect to, e.g. tcp/192.168.1.10:7447 (repeatable)")
    g.add_argument("--listen", action="append", metavar="ENDPOINT", default=None,
                   help="endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)")
    g.add_argument("--no-multicast", action="store_true",
                   help="switch off multicast scouting (only explicit endpoints; hermetic tests)")
    g.add_argument("--zenoh-config", metavar="FILE", help="zenoh JSON5 config file to start from")
    g.add_argument("--tls-ca", metavar="PEM", help="root CA certificate for tls/ endpoints")


def bus_config_from_args(args: argparse.Namespace, base: Mapping[str, Any] | None = None,
                         source: str = "") -> BusConfig:
    raw = dict(base or {})
    if args.mode:
        raw["mode"] = args.mode
    if args.connect:
        raw["connect"] = list(args.connect)
    if args.listen:
        raw["listen"] = list(args.listen)
    if args.no_multicast:
        raw["multicast_scouting"] = False
    if args.zenoh_config:
        raw["zenoh_config"] = args.zenoh_config
    if args.tls_ca:
        raw["tls_root_ca_certificate"] = args.tls_ca
    return parse_bus_config(raw, source=source or "command line")


def session_from_args(args: argparse.Namespace, base: Mapping[str, Any] | None = None,
                      source: str = "") -> zenoh.Session:
    return open_session(bus_config_from_args(args, base, source))
