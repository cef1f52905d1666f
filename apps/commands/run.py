"""``touchstack run APP``: the applications. Each app module exposes ``register(subparsers)`` adding ``run <app>``."""

from __future__ import annotations

import argparse
from typing import Any

#: app modules; each adds one ``touchstack run <name>`` subcommand
APP_MODULES: tuple[str, ...] = (
    "touchstack.apps.tactile_test",
    "touchstack.apps.container_state",
    "touchstack.apps.liquid",
    "touchstack.apps.adjectives",
)


def register(sub: Any) -> None:
    p = sub.add_parser("run", help="run an application (touchstack run lists them)",
                       description="Run one of touchstack's applications against the rig or real devices.")
    from touchstack.apps.cli import register_modules

    register_modules(p.add_subparsers(dest="app", metavar="APP"), APP_MODULES)
    p.set_defaults(func=lambda args: _list(p, args))


def _list(p: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    p.print_help()
    return 0
