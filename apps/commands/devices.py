"""``touchstack devices``: the registered device types and the config keys each takes."""

from __future__ import annotations

import argparse
import dataclasses
import typing
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser("devices", help="list device types and their config keys",
                       description="List every registered device type, its family, its port forms and its options.")
    p.add_argument("type", nargs="?", help="show only this type")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from touchstack.drivers import device_class, device_types

    types = {args.type: device_class(args.type)} if args.type else device_types()
    if not types:
        print("no device types registered")
    for name, cls in types.items():
        print(f"{name}  ({getattr(cls, 'family', '')})  {(cls.__doc__ or '').strip().splitlines()[0] if cls.__doc__ else ''}")
        print(f"  port: {cls.port_help or 'see docs'}")
        if dataclasses.is_dataclass(cls.Options):
            hints = typing.get_type_hints(cls.Options)
            for f in dataclasses.fields(cls.Options):
                default = f.default if f.default is not dataclasses.MISSING else (
                    f.default_factory() if f.default_factory is not dataclasses.MISSING else "required")
                tp = getattr(hints[f.name], "__name__", str(hints[f.name]))
                print(f"  {f.name}: {tp} = {default!r}")
        print()
    return 0
