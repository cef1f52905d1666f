"""``touchstack serve CONFIG``: one device node per configured device, until Ctrl-C or SIGTERM."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any

from touchstack.apps.bus import add_bus_arguments, bus_config_from_args


def register(sub: Any) -> None:
    p = sub.add_parser(
        "serve", help="serve the configured devices on the bus",
        description="Open every device of CONFIG (a TOML config or the JSON ports file a running rig writes) and serve "
                    "each as a device node on touchstack/<rig>/<device>/..., until Ctrl-C or SIGTERM. "
                    "Bus options override the config's [bus] table.")
    p.add_argument("config", metavar="CONFIG", help="TOML config or the rig's ports JSON")
    p.add_argument("--only", action="append", metavar="DEVICE", help="serve only this device (repeatable)")
    p.add_argument("--rig", help="rig name in the keys (default: the config's `rig`, else the file's stem)")
    p.add_argument("--health-period", type=float, default=1.0, metavar="S",
                   help="seconds between health messages (default 1)")
    add_bus_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from touchstack.apps.bus import device_key, open_session
    from touchstack.apps.node import DeviceNode
    from touchstack.drivers import ConfigError, TouchstackError, load_config, open_device

    cfg = load_config(args.config)
    bus_cfg = bus_config_from_args(args, cfg.bus, cfg.source)
    rig = args.rig or cfg.rig
    names = list(cfg.devices)
    if args.only:
        unknown = [n for n in args.only if n not in cfg.devices]
        if unknown:
            raise ConfigError("no such device", source=cfg.source, key="--only", value=unknown[0],
                              allowed=", ".join(names))
        names = [n for n in names if n in args.only]
    # every config error is reported before anything is opened; names become key chunks
    for n in names:
        try:
            device_key(rig, n)
        except ConfigError as e:
            raise ConfigError(str(e), source=cfg.source) from None
    drivers = [(n, open_device(cfg.devices[n].entry(), name=n, source=cfg.source)) for n in names]

    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    session = open_session(bus_cfg)
    nodes: list[DeviceNode] = []
    try:
        for name, drv in drivers:
            node = DeviceNode(session, rig, name, drv, health_period_s=args.health_period)
            try:
                node.start()
            except TouchstackError:
                print(f"touchstack serve: cannot start devices.{name} ({drv.type_name} on {drv.port}); "
                      f"stopping the {len(nodes)} node(s) already up", file=sys.stderr, flush=True)
                raise
            nodes.append(node)
            desc = node.describe()
            print(f"{node.key}: {drv.type_name} on {drv.port}", flush=True)
            for s in desc["streams"]:
                print(f"  stream  {s['key']}  [{s['type']}]", flush=True)
            for c in desc["commands"]:
                print(f"  command {c['key']}  [{c['type']}]", flush=True)
        print(f"serving {len(nodes)} device(s) on rig {rig!r}; Ctrl-C to stop", flush=True)
        stop.wait()
    finally:
        for node in reversed(nodes):
            node.stop()
        session.close()
        for s, h in previous.items():
            signal.signal(s, h)
    print("stopped", file=sys.stderr, flush=True)
    return 0
