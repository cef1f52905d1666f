"""DSACON32m at 115200 baud: frames per second the driver receives, raw vs RLE, sparse vs dense contact, against the
wire limit — and what decoding costs the host.

Ratios, each against a baseline measured in the same run:
* achieved fps (device timestamps, i.e. simulated time: the rig models every byte at 10 bits / 115200 s) against the
  wire limit for the frames' mean size (115200 / 10 / bytes); the controller is asked for 1000 fps so only the wire
  limits it;
* RLE fps against raw fps for the same layout and contact (the baseline);
* host decode time per frame (wall clock, codec only) for RLE against raw.

Sparse: a 10 mm bar pressed on one matrix. Dense: every cell of every matrix loaded with a field that changes from
cell to cell and frame to frame (no runs: RLE's worst case).

Run: ``/work/venv/bin/python benchmarks/bench_dsacon32.py [--sim-s 4]``
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def machine() -> str:
    return f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def stream_rate(layout: str, pattern: str, rle: bool, sim_s: float) -> dict[str, float]:
    from touchstack.drivers import open_device
    from touchstack.emulators.rig import Rig

    press: dict[str, Any] = {"matrix": 1, "width_mm": 10.0, "angle_deg": 30.0, "period_s": 1.0, "pattern": pattern}
    if pattern == "dense":
        press["matrix"] = -1
    spec = {"name": "bench", "devices": {"dsa": {"emulator": "dsacon32", "layout": layout, "boot_s": 0.2,
                                                 "ready_s": 0.3, "contact": press}}}
    with tempfile.TemporaryDirectory() as d, Rig(spec, seed=1, speed=10.0, device_dir=Path(d) / "dev") as rig:
        dev = open_device({"type": "dsacon32", "port": rig.port("dsa"), "framerate_hz": 1000, "rle": rle,
                           "buffer_frames": 100_000}, name="dsa")
        with dev:
            frames = [dev.read_frame(timeout_s=5.0)]
            while frames[-1].device_time_s < frames[0].device_time_s + sim_s:
                frames.append(dev.read_frame(timeout_s=5.0))
            health = dev.health.snapshot()
        fw = rig.emulator("dsa").fw  # type: ignore[attr-defined]
        sizes = fw.frame_bytes[-len(frames):]
    span = frames[-1].device_time_s - frames[0].device_time_s
    fps = (len(frames) - 1) / span
    mean_bytes = float(np.mean(sizes))
    wire = 115200 / 10 / mean_bytes
    return {"fps": fps, "bytes": mean_bytes, "wire_fps": wire, "drops": health["drops"],
            "errors": health["protocol_errors"]}


def decode_cost(layout: str, pattern: str, rle: bool, n: int = 400) -> float:
    """Mean wall seconds to frame-decode and texel-decode one frame."""
    from touchstack.drivers.dsacon32 import codec as c
    from touchstack.emulators.dsacon32 import ScriptedPress, load_layout

    lay = load_layout(layout)
    cells = sum(m.cells_x * m.cells_y for m in lay.matrices)
    press = ScriptedPress(matrix=-1 if pattern == "dense" else 1, pattern=pattern, period_s=0.0, peak_pa=60e3)
    rng = np.random.default_rng(0)
    wires = []
    for i in range(n):
        imgs = press.images(i * 0.01, lay.matrices, rng)
        tex = np.concatenate([np.clip(im / 60e3 * 2000, 0, 4095).astype(np.uint16).ravel() for im in imgs])
        wires.append(c.encode_packet(0, c.encode_full_frame(i, tex, rle=rle)))
    dec = c.PacketDecoder(size_limits=c.response_size_limits(cells))
    t0 = time.perf_counter()
    for w in wires:
        for pkt in dec.feed(w):
            assert isinstance(pkt, c.Packet)
            c.decode_full_frame(pkt.payload, cells)
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sim-s", type=float, default=4.0, help="simulated seconds per configuration")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    print(f"{'layout':13} {'contact':7} {'enc':4} {'bytes/frame':>11} {'fps':>7} {'wire fps':>8} {'fps/wire':>8} "
          f"{'RLE/raw':>7} {'decode µs':>9} {'dec RLE/raw':>11} {'drops':>5}")
    for layout in ("three-finger", "sdh"):
        for pattern in ("sparse", "dense"):
            pat = "bar" if pattern == "sparse" else "dense"
            base: dict[str, float] = {}
            for rle in (False, True):
                r = stream_rate(layout, pat, rle, args.sim_s)
                cost = decode_cost(layout, pat, rle)
                if not rle:
                    base = {"fps": r["fps"], "cost": cost}
                print(f"{layout:13} {pattern:7} {'RLE' if rle else 'raw':4} {r['bytes']:11.1f} {r['fps']:7.1f} "
                      f"{r['wire_fps']:8.1f} {r['fps'] / r['wire_fps']:8.3f} {r['fps'] / base['fps']:7.2f} "
                      f"{cost * 1e6:9.1f} {cost / base['cost']:11.2f} {int(r['drops']):5d}")


if __name__ == "__main__":
    main()
