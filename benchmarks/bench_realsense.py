"""RealSense emulation: rendered frames per second at 640×480 and render→bus latency.

Ratios, each against a baseline measured in the same run:
* capture cost (two renders at the D435's color and depth intrinsics + D400 noise + occlusion holes) against one bare
  pybullet ``getCameraImage`` at 640×480 — what the emulator adds on top of the renderer;
* rendered frames per second against the real D435's 30 fps;
* end-to-end latency from the moment a frame is rendered to the moment a plain zenoh subscriber has decoded its depth
  Image, against the frame interval (1/30 s).

Run: ``.venv/bin/python benchmarks/bench_realsense.py [--frames N]``
"""

from __future__ import annotations

import argparse
import os
import platform
import queue
import socket
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as p


def machine() -> str:
    return f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def render_rates(frames: int) -> dict[str, float]:
    from touchstack.emulators.device import EmulatorContext
    from touchstack.emulators.realsense import RealSenseEmulator, projection_matrix
    from touchstack.emulators.scene import build_scene
    from touchstack.emulators.world import World

    w = World(seed=0)
    build_scene(w, {"objects": [{"name": "rigid_block"}]})
    emu = RealSenseEmulator(EmulatorContext(world=w, name="camera", options={}, rng=np.random.default_rng(0)))
    view = p.computeViewMatrix(emu.eye, emu.target, emu.up, physicsClientId=w.client)
    proj = projection_matrix(emu.color_k, emu.near_m, emu.far_m)
    t0 = time.perf_counter()
    for _ in range(frames):
        p.getCameraImage(640, 480, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=w.client)
    bare = (time.perf_counter() - t0) / frames
    t0 = time.perf_counter()
    for i in range(frames):
        emu.capture(i / 30)
    full = (time.perf_counter() - t0) / frames
    w.close()
    return {"bare_render_s": bare, "capture_s": full}


def latency(frames: int) -> list[float]:
    """Wall seconds from render to a decoded depth Image on the bus, per frame (instrumented capture)."""
    from mcap_ros2._dynamic import generate_dynamic

    from touchstack.apps import messages
    from touchstack.apps.bus import BusConfig, open_session
    from touchstack.apps.node import DeviceNode
    from touchstack.drivers import open_device
    from touchstack.emulators.realsense import RealSenseEmulator
    from touchstack.emulators.rig import Rig

    rendered: dict[int, float] = {}  # capture timestamp (µs of device time) → wall time the render finished
    original = RealSenseEmulator.capture

    def timed(self: RealSenseEmulator, t_s: float):  # type: ignore[no-untyped-def]
        f = original(self, t_s)
        rendered[round(t_s * 1e6)] = time.perf_counter()
        return f

    RealSenseEmulator.capture = timed  # type: ignore[method-assign]
    img_t = "sensor_msgs/msg/Image"
    decode = generate_dynamic(img_t, messages.message_definition(img_t))[img_t]
    arrivals: queue.Queue[tuple[float, bytes]] = queue.Queue()
    ep = f"tcp/127.0.0.1:{_free_port()}"
    out: list[float] = []
    with tempfile.TemporaryDirectory() as d, Rig("camera-test", seed=0, speed=1.0, device_dir=Path(d)) as rig:
        cam = open_device(rig.ports_json()["camera"], name="camera")
        pub = open_session(BusConfig(listen=(ep,), multicast_scouting=False))
        sub = open_session(BusConfig(connect=(ep,), multicast_scouting=False))
        s = sub.declare_subscriber("touchstack/bench/camera/depth",
                                   lambda smp: arrivals.put((time.perf_counter(), bytes(smp.payload))))
        with DeviceNode(pub, "bench", "camera", cam):
            while len(out) < frames:
                t_arrive, data = arrivals.get(timeout=60)
                msg = decode(data)
                t_decoded = time.perf_counter()
                key = round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9) * 1e6)
                if key in rendered:
                    out.append(t_decoded - rendered[key])
        s.undeclare()
        pub.close()
        sub.close()
    RealSenseEmulator.capture = original  # type: ignore[method-assign]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=10)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    r = render_rates(args.frames)
    fps = 1 / r["capture_s"]
    print(f"bare getCameraImage 640x480 (baseline): {r['bare_render_s'] * 1e3:.1f} ms")
    print(f"emulated D435 capture (color + depth + noise): {r['capture_s'] * 1e3:.1f} ms "
          f"= {r['capture_s'] / r['bare_render_s']:.2f}x the baseline")
    print(f"rendered frames per second: {fps:.2f} = {fps / 30:.3f}x the real D435's 30 fps")
    lat = latency(args.frames)
    med = statistics.median(lat)
    print(f"render -> decoded depth Image on the bus, median of {len(lat)}: {med * 1e3:.1f} ms "
          f"= {med * 30:.2f}x the 33.3 ms frame interval (min {min(lat) * 1e3:.1f}, max {max(lat) * 1e3:.1f} ms); "
          "this includes the emulated 30 ms sensor latency in simulation time")


if __name__ == "__main__":
    main()
