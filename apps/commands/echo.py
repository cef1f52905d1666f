"""``touchstack echo KEY``: decode and print messages, like ``ros2 topic echo``."""

from __future__ import annotations

import argparse
import json
import queue
import signal
import sys
import time
from typing import Any

from touchstack.apps.bus import add_bus_arguments


def register(sub: Any) -> None:
    p = sub.add_parser(
        "echo", help="print decoded messages of a key (like ros2 topic echo)",
        description="Subscribe to KEY (a key expression, e.g. touchstack/bench/gripper/joint_states or "
                    "touchstack/*/gripper/**), decode each CDR sample by the type its encoding names and print it as "
                    "YAML, each message followed by '---'. Sequence gaps are counted and reported at the end.")
    p.add_argument("key", metavar="KEY", help="key expression to subscribe to")
    p.add_argument("--once", action="store_true", help="print one message and exit")
    p.add_argument("--count", type=int, metavar="N", help="exit after N messages")
    p.add_argument("--timeout", type=float, metavar="S", help="give up after S seconds without the messages asked for")
    p.add_argument("--full", action="store_true", help="print arrays in full (default: first 32 items)")
    p.add_argument("--json", action="store_true", help="one JSON object per line instead of YAML")
    p.add_argument("--no-meta", action="store_true", help="omit the '# key seq device_time' comment line")
    add_bus_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from touchstack.apps import bus, messages
    from touchstack.drivers.errors import ProtocolError

    want = 1 if args.once else args.count
    if want is not None and want < 1:
        print("touchstack echo: --count must be at least 1", file=sys.stderr)
        return 2
    session = bus.session_from_args(args)
    samples: queue.Queue[Any] = queue.Queue()
    gaps = bus.GapCounter()
    fetched: set[str] = set()
    sub = session.declare_subscriber(args.key, samples.put)
    stopping = {"now": False}
    previous = signal.signal(signal.SIGTERM, lambda *_: stopping.__setitem__("now", True))
    printed = 0
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    try:
        while not stopping["now"] and (want is None or printed < want):
            if deadline is not None and time.monotonic() > deadline:
                print(f"touchstack echo: timeout: {printed} message(s) on {args.key} within {args.timeout} s",
                      file=sys.stderr)
                return 1
            try:
                s = samples.get(timeout=0.1)
            except queue.Empty:
                continue
            key = str(s.key_expr)
            typename = bus.typename_of(s.encoding)
            try:
                seq, t_ns = bus.unpack_attachment(s.attachment.to_bytes() if s.attachment is not None else None)
                gaps.feed(key, seq)
            except ProtocolError:
                seq, t_ns = -1, 0
            if typename is None:
                print(f"# {key}: encoding {s.encoding} is not application/cdr;<type>, {len(s.payload.to_bytes())} "
                      "bytes not decoded", flush=True)
                continue
            if not messages.known(typename):
                _fetch_definitions(session, key, fetched)
            try:
                msg = messages.decode(s.payload.to_bytes(), typename)
            except ProtocolError as e:
                print(f"# {key}: {e}", flush=True)
                continue
            if args.json:
                print(json.dumps({"key": key, "type": typename, "seq": seq, "device_time_ns": t_ns,
                                  "msg": messages.to_plain(msg)}, default=str), flush=True)
            else:
                if not args.no_meta:
                    print(f"# {key} [{typename}] seq={seq} device_time={t_ns / 1e9:.6f}s")
                print(messages.format_yaml(msg, None if args.full else 32))
                print("---", flush=True)
            printed += 1
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        sub.undeclare()
        session.close()
        if gaps.lost or gaps.restarts or want is None:
            print(f"touchstack echo: {gaps.summary()}", file=sys.stderr)
    return 0


def _fetch_definitions(session: Any, key: str, fetched: set[str]) -> None:
    """Learn types this install does not ship from the publishing node's info queryable."""
    from touchstack.apps import bus, messages

    try:
        rig, device, _ = bus.split_key(key)
    except ValueError:
        return
    if f"{rig}/{device}" in fetched:
        return
    fetched.add(f"{rig}/{device}")
    for _, info in bus.query_json(session, bus.info_key(rig, device)):
        for name, text in info.get("message_definitions", {}).items():
            if not messages.known(name):
                messages.register_definition(name, text)
