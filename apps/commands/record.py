"""``touchstack record KEYEXPR... --out FILE.mcap``: record bus traffic as MCAP (ros2msg schemas, cdr encoding)."""

from __future__ import annotations

import argparse
import queue
import signal
import sys
import time
from typing import Any

from touchstack.apps.bus import add_bus_arguments


def register(sub: Any) -> None:
    p = sub.add_parser(
        "record", help="record keys to an MCAP file (Foxglove, mcap tools, rosbag2 read it)",
        description="Subscribe to each KEYEXPR and write every CDR sample to an MCAP file with the ros2 profile: one "
                    "channel per key (topic '/<key>'), ros2msg schemas, cdr message encoding, log_time = receive "
                    "time, publish_time = device time from the attachment, sequence = the attachment's seq. "
                    "Stops after --duration seconds, --count messages, or Ctrl-C / SIGTERM.")
    p.add_argument("keyexprs", nargs="+", metavar="KEYEXPR", help="key expression(s), e.g. touchstack/bench/**")
    p.add_argument("--out", "-o", required=True, metavar="FILE.mcap", help="output file")
    stop = p.add_mutually_exclusive_group()
    stop.add_argument("--duration", type=float, metavar="S", help="record for S seconds")
    stop.add_argument("--count", type=int, metavar="N", help="record N messages")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd", help="chunk compression")
    add_bus_arguments(p)
    p.set_defaults(func=run)


class McapRecorder:
    """Writes CDR samples to MCAP, registering one schema per type and one channel per key."""

    def __init__(self, path: str, compression: str = "zstd", session: Any = None) -> None:
        from mcap.writer import CompressionType, Writer

        self._file = open(path, "wb")
        self._writer = Writer(self._file, compression={"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                                                       "none": CompressionType.NONE}[compression])
        self._writer.start(profile="ros2", library="touchstack")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._session = session
        self._asked: set[str] = set()
        self.written = 0
        self.skipped: dict[str, int] = {}

    def _schema(self, key: str, typename: str) -> int | None:
        from touchstack.apps import bus, messages

        if typename in self._schemas:
            return self._schemas[typename]
        if not messages.known(typename) and self._session is not None:
            try:
                rig, device, _ = bus.split_key(key)
            except ValueError:
                rig = device = ""
            if device and f"{rig}/{device}" not in self._asked:
                self._asked.add(f"{rig}/{device}")
                for _, info in bus.query_json(self._session, bus.info_key(rig, device)):
                    for name, text in info.get("message_definitions", {}).items():
                        if not messages.known(name):
                            messages.register_definition(name, text)
        if not messages.known(typename):
            return None
        sid = int(self._writer.register_schema(typename, "ros2msg", messages.message_definition(typename).encode()))
        self._schemas[typename] = sid
        return sid

    def add(self, key: str, typename: str | None, payload: bytes, seq: int, device_time_ns: int,
            log_time_ns: int) -> bool:
        if typename is None:
            self.skipped["not cdr"] = self.skipped.get("not cdr", 0) + 1
            return False
        if key not in self._channels:
            sid = self._schema(key, typename)
            if sid is None:
                self.skipped[f"unknown type {typename}"] = self.skipped.get(f"unknown type {typename}", 0) + 1
                return False
            self._channels[key] = self._writer.register_channel(f"/{key}", "cdr", sid, {"zenoh_key": key,
                                                                                       "ros_type": typename})
        self._writer.add_message(self._channels[key], log_time=log_time_ns, data=payload,
                                 publish_time=max(device_time_ns, 0), sequence=seq & 0xFFFFFFFF)
        self.written += 1
        return True

    @property
    def channel_count(self) -> int:
        return len(self._channels)

    def close(self) -> None:
        self._writer.finish()
        self._file.close()


def run(args: argparse.Namespace) -> int:
    from touchstack.apps import bus
    from touchstack.drivers.errors import ProtocolError

    if args.count is not None and args.count < 1:
        print("touchstack record: --count must be at least 1", file=sys.stderr)
        return 2
    session = bus.session_from_args(args)
    samples: queue.Queue[tuple[Any, int]] = queue.Queue()
    subs = [session.declare_subscriber(k, lambda s: samples.put((s, time.time_ns()))) for k in args.keyexprs]
    rec = McapRecorder(args.out, args.compression, session)
    gaps = bus.GapCounter()
    stop = {"now": False}
    previous = {s: signal.signal(s, lambda *_: stop.__setitem__("now", True)) for s in (signal.SIGINT, signal.SIGTERM)}
    end = None if args.duration is None else time.monotonic() + args.duration
    print(f"recording {' '.join(args.keyexprs)} to {args.out}", file=sys.stderr, flush=True)
    try:
        while not stop["now"] and (args.count is None or rec.written < args.count):
            if end is not None and time.monotonic() >= end:
                break
            try:
                s, t_rx = samples.get(timeout=0.05)
            except queue.Empty:
                continue
            key = str(s.key_expr)
            try:
                seq, t_ns = bus.unpack_attachment(s.attachment.to_bytes() if s.attachment is not None else None)
                gaps.feed(key, seq)
            except ProtocolError:
                seq, t_ns = 0, 0
            rec.add(key, bus.typename_of(s.encoding), s.payload.to_bytes(), seq, t_ns, t_rx)
    finally:
        for sub in subs:
            sub.undeclare()
        rec.close()
        session.close()
        for sig, h in previous.items():
            signal.signal(sig, h)
    skipped = "".join(f", skipped {n} ({why})" for why, n in rec.skipped.items())
    print(f"wrote {rec.written} messages on {rec.channel_count} channel(s) to {args.out}{skipped}; "
          f"{gaps.summary()}", file=sys.stderr)
    return 0
