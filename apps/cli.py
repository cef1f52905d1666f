"""The ``touchstack`` command. Each subcommand lives in its own module under ``apps/commands/`` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` (taking the parsed args, returning an exit code)."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
from typing import Any

#: subcommand modules, in the order ``touchstack --help`` lists them
COMMAND_MODULES: tuple[str, ...] = (
    "touchstack.apps.commands.devices",
    "touchstack.apps.commands.serve",
    "touchstack.apps.commands.echo",
    "touchstack.apps.commands.info",
    "touchstack.apps.commands.record",
    "touchstack.apps.commands.emulate",
    "touchstack.apps.commands.run",
    "touchstack.apps.commands.adjectives",
    "touchstack.apps.commands.record_camera",
)


def register_modules(sub: Any, modules: tuple[str, ...]) -> None:
    """Let each module add its subcommand; a module that does not exist (yet) is skipped, a broken one raises."""
    for mod in modules:
        try:
            m = importlib.import_module(mod)
        except ModuleNotFoundError as e:
            if e.name == mod:
                continue
            raise
        m.register(sub)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="touchstack",
        description="Tactile-manipulation stack: device drivers, emulated rigs, and apps over zenoh.")
    register_modules(parser.add_subparsers(dest="command", metavar="COMMAND"), COMMAND_MODULES)
    return parser


def main(argv: list[str] | None = None) -> int:
    from touchstack.drivers.errors import TouchstackError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    # SIGTERM unwinds like Ctrl-C, so an app's finally blocks run: an emulated lab's rig and node processes (their
    # own sessions) would otherwise outlive a terminated `touchstack run`. Commands that serve (emulate, serve)
    # install their own handlers on top.
    previous = signal.signal(signal.SIGTERM, _raise_interrupt) if threading.current_thread() is \
        threading.main_thread() else None
    try:
        return int(args.func(args) or 0)
    except TouchstackError as e:
        print(f"touchstack {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader went away (`touchstack devices | head`): not an error of ours
        sys.stderr.close()
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


if __name__ == "__main__":
    sys.exit(main())
