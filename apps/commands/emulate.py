"""``touchstack emulate``: run an emulated rig, list built-in rigs, inject faults into a running rig, inspect objects.

::

    touchstack emulate RIG [--speed X | --fast] [--max-lead-ms MS] [--seed N] [--set K=V ...] [--device-dir DIR]
                           [--ports-json FILE] [--gui] [--duration SIM_S]
    touchstack emulate --list
    touchstack emulate fault --ports-json FILE DEVICE drop|corrupt|delay|unplug|replug|stall|unstall|drift|clear [...]
    touchstack emulate status --ports-json FILE
    touchstack emulate objects | squeeze ...     (touchstack.emulators.squeeze)
"""

from __future__ import annotations

import argparse
import importlib
import json
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

_SUBCOMMANDS = ("run", "fault", "status", "objects", "squeeze")


class _AnyName(dict):  # type: ignore[type-arg]
    """Subcommand table that lets argparse's choice check pass any name (an unknown one is a rig)."""

    def __contains__(self, key: object) -> bool:
        return True


class _DefaultRun(argparse._SubParsersAction):  # type: ignore[type-arg]
    """``touchstack emulate RIG ...`` means ``touchstack emulate run RIG ...``."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.choices = _AnyName()  # only argparse's choice check reads it; the real table stays

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        if values and not dict.__contains__(self._name_parser_map, values[0]):
            values = ["run", *values]
        super().__call__(parser, namespace, values, option_string)


def register(sub: Any) -> None:
    p = sub.add_parser(
        "emulate", help="run an emulated rig (devices on ptys, sockets, CAN, I2C/SPI links)",
        description="Run an emulated rig: one pybullet world on a simulation clock with device emulators served on "
                    "real OS channels. RIG is a rig TOML file or a built-in rig name (--list).",
        epilog="subcommands: fault (inject faults into a running rig), status, objects, squeeze. "
               "See docs/rig.md.")
    p.add_argument("--list", action="store_true", help="list built-in rigs and their devices, then exit")
    p.set_defaults(func=_list_or_help, _emulate_parser=p)
    subs = p.add_subparsers(dest="emulate_command", metavar="RIG | fault | status | objects | squeeze",
                            action=_DefaultRun)

    r = subs.add_parser("run", help="run a rig (the default: touchstack emulate RIG ...)")
    r.add_argument("rig", help="rig TOML file or built-in rig name")
    clock = r.add_mutually_exclusive_group()
    clock.add_argument("--speed", type=float, default=1.0, help="simulation speed as a multiple of real time "
                       "(default 1.0)")
    clock.add_argument("--fast", action="store_true", help="run as fast as possible")
    r.add_argument("--seed", type=int, default=None, help="world seed (default: the rig file's, else 0)")
    r.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a rig option: NAME.KEY (device option), scene.KEY, or a top-level KEY")
    r.add_argument("--device-dir", default=None, help="where pty symlinks go (default /tmp/touchstack-RIG-PID)")
    r.add_argument("--ports-json", default=None, metavar="FILE",
                   help="write {device: {port, type, ...}} here once every device is serving (touchstack serve FILE)")
    r.add_argument("--max-lead-ms", type=float, default=None, metavar="MS",
                   help="host-paced: never run more than MS of simulation time past the last byte/frame/request a "
                        "host sent (for closed-loop apps under --fast; a host that only listens would stall the sim)")
    r.add_argument("--gui", action="store_true", help="open the pybullet GUI")
    r.add_argument("--duration", type=float, default=None, metavar="SIM_S",
                   help="stop after this much simulation time (default: run until Ctrl-C)")
    r.add_argument("--status-every", type=float, default=5.0, metavar="WALL_S",
                   help="print sim time and real-time factor this often (0: never)")
    r.set_defaults(func=_run)

    f = subs.add_parser("fault", help="inject a fault into a running rig",
                        description="Inject a fault through a running rig's control socket (found in its ports "
                                    "JSON). Byte faults act on host-bound bytes unless --direction says otherwise.")
    f.add_argument("--ports-json", required=True, metavar="FILE", help="the ports JSON the rig wrote")
    f.add_argument("device")
    f.add_argument("kind", choices=("drop", "corrupt", "delay", "unplug", "replug", "stall", "unstall", "drift",
                                    "clear"))
    f.add_argument("--probability", type=float, default=None, help="drop/corrupt: chance per byte/frame (default 1)")
    f.add_argument("--count", type=int, default=None, help="drop/corrupt: at most this many (default: unlimited)")
    f.add_argument("--direction", choices=("to_host", "to_device", "both"), default=None,
                   help="drop/corrupt/delay: which way (default to_host)")
    f.add_argument("--delay-s", type=float, default=None, help="delay: added latency (s of simulation time)")
    f.add_argument("--duration-s", type=float, default=None, help="delay/stall: for how long (default: until cleared)")
    f.add_argument("--rate-per-s", type=float, default=None, help="drift: rate in the sensor's unit per second")
    f.add_argument("--offset", type=float, default=None, help="drift: offset in the sensor's unit")
    f.add_argument("--what", default=None, help="clear: which fault (drop, corrupt, delay, stall, drift; default all)")
    f.set_defaults(func=_fault)

    s = subs.add_parser("status", help="print a running rig's sim time, real-time factor and per-device counters")
    s.add_argument("--ports-json", required=True, metavar="FILE")
    s.set_defaults(func=_status)

    _register_physics_tools(subs)


_PHYSICS_TOOLS = {"objects": ("register_objects", "list the emulated objects with their parameters"),
                  "squeeze": ("register_squeeze", "squeeze one object with the parallel gripper and report how it "
                                                  "feels")}


def _register_physics_tools(subs: Any) -> None:
    """``objects`` and ``squeeze`` belong to touchstack.emulators.squeeze (the physics side). That module imports
    pybullet, which is slow and prints a banner, so it is imported only when one of them runs: the stubs here take
    the rest of the command line unparsed and hand it to the module's own parser."""
    import importlib.util

    if importlib.util.find_spec("touchstack.emulators.squeeze") is None:
        return
    for name, (fn, text) in _PHYSICS_TOOLS.items():
        stub = subs.add_parser(name, help=text, add_help=False, prefix_chars="\0")
        stub.add_argument("rest", nargs="*")
        stub.set_defaults(func=_run_physics_tool, _tool=name)


def _run_physics_tool(args: argparse.Namespace) -> int:
    mod = importlib.import_module("touchstack.emulators.squeeze")
    register = getattr(mod, _PHYSICS_TOOLS[args._tool][0], None)
    if not callable(register):
        print(f"touchstack emulate {args._tool}: touchstack.emulators.squeeze has no "
              f"{_PHYSICS_TOOLS[args._tool][0]}()", file=sys.stderr)
        return 2
    parser = argparse.ArgumentParser(prog="touchstack emulate")
    register(parser.add_subparsers(dest="tool"))
    real = parser.parse_args([args._tool, *args.rest])
    return int(real.func(real) or 0)


def _list_or_help(args: argparse.Namespace) -> int:
    if args.list:
        return _list()
    args._emulate_parser.print_help()
    return 0


def _list() -> int:
    import tomllib

    from touchstack.emulators.rigfile import builtin_rigs

    rigs = builtin_rigs()
    if not rigs:
        print("no built-in rigs yet (emulators/rigs/*.toml)")
    for name, path in rigs.items():
        try:
            raw = tomllib.loads(path.read_text())
        except (OSError, tomllib.TOMLDecodeError) as e:
            print(f"{name}  (unreadable: {e})")
            continue
        desc = f"  {raw['description']}" if raw.get("description") else ""
        print(f"{name}{desc}")
        for dev, entry in (raw.get("devices") or {}).items():
            emu = entry.get("emulator", "?") if isinstance(entry, dict) else "?"
            print(f"  {dev}: {emu}")
    return 0


def _run(args: argparse.Namespace) -> int:
    import logging

    from touchstack.emulators.rig import Rig

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    # the physics thread holds the GIL for long stretches; a short switch interval lets the I/O threads move
    # bytes promptly (this process does nothing else)
    old_interval = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    stop = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        stop.set()

    old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    speed = None if args.fast else args.speed
    ports_path = Path(args.ports_json) if args.ports_json else None
    rig: Rig | None = None
    try:
        rig = Rig(args.rig, seed=args.seed, speed=speed, sets=args.sets, device_dir=args.device_dir, gui=args.gui,
                  max_lead_s=None if args.max_lead_ms is None else args.max_lead_ms / 1000.0)
        rig.start()
        clock = "as fast as possible" if speed is None else f"{speed:g}x real time"
        if rig.max_lead_s is not None:
            clock += f", at most {rig.max_lead_s * 1000:g} ms ahead of the hosts"
        print(f"rig {rig.spec.name}: seed {rig.seed}, {rig.spec.physics_hz:g} Hz physics, {clock}")
        for name, slot in rig.slots.items():
            print(f"  {name:<12} {slot.emulator.driver_type:<18} {slot.endpoint.port}")
        print(f"  control socket {rig.control_path}")
        if ports_path is not None:
            rig.write_ports_json(ports_path)
            print(f"ports: {ports_path}")
        sys.stdout.flush()
        last = time.monotonic()
        while not stop.is_set():
            stop.wait(0.05)
            if rig.error is not None:
                print(f"touchstack emulate: physics thread failed: {rig.error!r}", file=sys.stderr)
                return 1
            if args.duration is not None and rig.time_s >= args.duration:
                break
            if args.status_every and time.monotonic() - last >= args.status_every:
                last = time.monotonic()
                print(f"t = {rig.time_s:9.3f} s sim, real-time factor {rig.real_time_factor:.2f}", flush=True)
        print(f"stopped at t = {rig.time_s:.3f} s sim; achieved real-time factor {rig.real_time_factor:.2f}",
              flush=True)
        return 0
    finally:
        if rig is not None:
            rig.stop()
        if ports_path is not None and ports_path.exists():
            ports_path.unlink()  # its ports are gone
        for sig, h in old.items():
            signal.signal(sig, h)
        sys.setswitchinterval(old_interval)


def _control_path(ports_json: str) -> str:
    from touchstack.drivers.errors import ConfigError

    try:
        raw = json.loads(Path(ports_json).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ConfigError(f"cannot read ports JSON: {e}", source=ports_json) from None
    ctl = raw.get("_control", {})
    if not isinstance(ctl, dict) or "socket" not in ctl:
        raise ConfigError("no _control entry (was it written by touchstack emulate?)", source=ports_json)
    return str(ctl["socket"])


def _fault(args: argparse.Namespace) -> int:
    from touchstack.emulators.control import send_control

    req: dict[str, Any] = {"op": "fault", "device": args.device, "kind": args.kind}
    for key in ("probability", "count", "direction", "delay_s", "duration_s", "rate_per_s", "offset"):
        v = getattr(args, key)
        if v is not None:
            req[key] = v
    if args.kind == "delay" and "delay_s" not in req:
        print("touchstack emulate fault: delay needs --delay-s", file=sys.stderr)
        return 2
    if args.kind == "clear":
        req["what"] = args.what
    try:
        result = send_control(_control_path(args.ports_json), req)
    except (ConnectionError, RuntimeError) as e:
        print(f"touchstack emulate fault: {e}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2))
    return 0


def _status(args: argparse.Namespace) -> int:
    from touchstack.emulators.control import send_control

    try:
        result = send_control(_control_path(args.ports_json), {"op": "status"})
    except (ConnectionError, RuntimeError) as e:
        print(f"touchstack emulate status: {e}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2))
    return 0
