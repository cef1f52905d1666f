"""``touchstack info``: the device nodes alive on the bus, their devices, streams and commands."""

from __future__ import annotations

import argparse
import json
from typing import Any

from touchstack.apps.bus import add_bus_arguments


def register(sub: Any) -> None:
    p = sub.add_parser(
        "info", help="list the device nodes alive on the bus",
        description="Find device nodes by their liveliness tokens (touchstack/<rig>/<device>) and ask each one's info "
                    "queryable for its device, streams, commands and health.")
    p.add_argument("--rig", default="*", help="only this rig (default: all)")
    p.add_argument("--timeout", type=float, default=2.0, metavar="S", help="seconds to wait for answers (default 2)")
    p.add_argument("--json", action="store_true", help="print the nodes' full info replies as JSON")
    p.add_argument("--defs", action="store_true", help="also print the message definitions")
    add_bus_arguments(p)
    p.set_defaults(func=run)


def alive_nodes(session: Any, rig: str = "*", timeout_s: float = 2.0) -> list[str]:
    """Keys of the liveliness tokens of device nodes (``touchstack/<rig>/<device>``)."""
    from touchstack.apps.bus import ROOT

    keys = []
    for reply in session.liveliness().get(f"{ROOT}/{rig}/*", timeout=timeout_s):
        if reply.ok is not None:
            keys.append(str(reply.ok.key_expr))
    return sorted(set(keys))


def run(args: argparse.Namespace) -> int:
    from touchstack.apps import bus

    session = bus.session_from_args(args)
    try:
        alive = alive_nodes(session, args.rig, args.timeout)
        infos = {}
        for key in alive:
            rig, device, _ = bus.split_key(key)
            for _, info in bus.query_json(session, bus.info_key(rig, device), args.timeout):
                infos[key] = info
    finally:
        session.close()
    if args.json:
        for info in infos.values():
            if not args.defs:
                info.pop("message_definitions", None)
        print(json.dumps({k: infos.get(k) for k in alive}, indent=2, default=str))
        return 0
    if not alive:
        print("no touchstack nodes found (is `touchstack serve` running, and on the same zenoh network? try "
              "--connect ENDPOINT)")
        return 1
    for key in alive:
        info = infos.get(key)
        if info is None:
            print(f"{key}: alive, no info reply within {args.timeout} s")
            continue
        node = info.get("node", {})
        print(f"{key}: {info['type']} ({info['family']}) on {info['port']}, {info['state']}, "
              f"node {node.get('host', '?')} pid {node.get('pid', '?')}")
        dev = info.get("info", {})
        ident = ", ".join(f"{k} {dev[k]}" for k in ("model", "serial", "firmware") if dev.get(k))
        if ident:
            print(f"  device: {ident}")
        for s in info.get("streams", []):
            print(f"  stream  {s['key']}  [{s['type']}]  {s['doc']}")
        for c in info.get("commands", []):
            print(f"  command {c['key']}  [{c['type']}]  {c['doc']}")
        h = info.get("health", {})
        print("  health: " + ", ".join(f"{k} {v}" for k, v in h.items()))
        if info.get("last_error"):
            print(f"  last error: {info['last_error']}")
        if "geometry" in info:
            g = info["geometry"]
            pads = ", ".join(f"{p['name']} {p['rows']}x{p['cols']}" for p in g["pads"])
            print(f"  geometry: {pads} ({g['units']})")
        if args.defs:
            for name, text in info.get("message_definitions", {}).items():
                print(f"  --- {name}\n" + "\n".join("    " + line for line in text.splitlines()))
    return 0
