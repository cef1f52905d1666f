"""``touchstack record-camera CONFIG --out FILE.db3 [--frames N]``: record any RealSense source (a camera, a file,
the emulated D435) to a file the ordinary ``rs.pipeline`` plays back (port ``file:FILE.db3``)."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser("record-camera", help="record a RealSense source to a .db3 file",
                       description=__doc__)
    p.add_argument("config", help="device config (TOML, or a rig's ports JSON) with one realsense-d435 device")
    p.add_argument("--out", required=True, help="output file, must end in .db3")
    p.add_argument("--frames", type=int, default=30, help="number of color+depth pairs to record (default 30)")
    p.add_argument("--device", help="device name, when the config has several cameras")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from touchstack.drivers import ConfigError, load_config, open_device
    from touchstack.drivers.realsense.driver import RealSenseCamera

    cfg = load_config(args.config)
    cams = {n: d for n, d in cfg.devices.items() if d.type == RealSenseCamera.type_name
            and (args.device is None or n == args.device)}
    if len(cams) != 1:
        raise ConfigError(f"needs exactly one {RealSenseCamera.type_name} device, found {len(cams)}",
                          source=cfg.source, key="devices", allowed="--device NAME to pick one")
    (name, dc), = cams.items()
    cam = open_device(dc.entry(), name=name, source=cfg.source)
    assert isinstance(cam, RealSenseCamera)
    cam.options = dataclasses.replace(cam.options, record_to=args.out)
    cam.options.validate()
    with cam:
        for _ in tqdm(range(args.frames), desc=f"recording {name}", unit="frame"):
            cam.read_frame()
    print(f"wrote {args.frames} frames to {args.out}; play back with port file:{args.out}")
    return 0
