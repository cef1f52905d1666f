"""The bus's own cost, as ratios against baselines measured in the same run.

1. Encoding: frame → ROS message → CDR bytes (touchstack.apps.mapping + rosbags) per message, against the baseline of
   copying the frame's payload arrays to bytes (``ndarray.tobytes``), the least any serialisation must do.
   Types: gripper JointState, Teensy-sized TactileState (2 pads x 7), DSACON-sized TactileState (6 pads of 6x14/6x13),
   BioTacHand (22 pac samples), Image rgb8 640x480.
2. Pub/sub over tcp/127.0.0.1 between two processes: JointState samples through StreamPublisher (CDR + attachment,
   best effort) against raw zenoh puts of the same payload size without encoding or attachment; messages/s received by
   the subscriber, and the fraction that arrived (newest-wins streams may drop under overload; drops are counted).

Run: ``/work/venv/bin/python benchmarks/bench_bus.py [--seconds 3]``. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from touchstack.apps import bus, messages  # noqa: E402
from touchstack.apps.mapping import Context, frame_messages  # noqa: E402
from touchstack.drivers.frames import (  # noqa: E402
    CameraIntrinsics,
    FingertipFrame,
    GripperState,
    PadGeometry,
    RgbdFrame,
    TactileFrame,
    TactileGeometry,
)


def per_call_s(fn: Callable[[], Any], min_s: float = 0.3) -> float:
    n, t0 = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        dt = time.perf_counter() - t0
        if dt >= min_s and n >= 5:
            return dt / n


def tactile(pads: list[tuple[str, int, int]], t: float = 1.0) -> TactileFrame:
    g = TactileGeometry(tuple(PadGeometry(n, r, c, (0.0034, 0.0034)) for n, r, c in pads), "N")
    rng = np.random.default_rng(0)
    return TactileFrame(t, 0, tuple(rng.random((r, c)) for _, r, c in pads),
                        tuple(rng.integers(0, 4096, (r, c)) for _, r, c in pads), g)


def encoding_cases() -> dict[str, tuple[str, Any, list[np.ndarray]]]:
    rng = np.random.default_rng(1)
    k = CameraIntrinsics(640, 480, 615.0, 615.0, 320.0, 240.0)
    color = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    depth = rng.integers(0, 4000, (480, 640), dtype=np.uint16)
    finger = FingertipFrame(2.0, 0, 0, 1000.0, rng.normal(0, 10, 22), 2.0 + np.arange(22) * 1e-3, 30.0, 0.0,
                            np.ones(19), 2000, rng.integers(0, 4096, 22), 2900, 2048, rng.integers(0, 4096, 19))
    sdh = [(f"m{i}", 6, 14 if i % 2 == 0 else 13) for i in range(6)]
    teensy = tactile([("finger_a", 7, 1), ("finger_b", 7, 1)])
    big = tactile(sdh)
    return {
        "gripper_joint_state": ("gripper", GripperState(1.0, 0, 0.05, 0.0, 1.0),
                                [np.array([0.05, 0.0, 1.0])]),
        "teensy_tactile_state": ("tactile_array", teensy, [*teensy.values, *teensy.raw]),
        "dsacon_tactile_state": ("tactile_array", big, [*big.values, *big.raw]),
        "biotac_hand": ("fingertip", finger, [finger.pac_pa, finger.pac_time_s, finger.electrodes_ohm,
                                              finger.raw_pac, finger.raw_electrodes]),
        "rgbd_640x480": ("rgbd_camera", RgbdFrame(1.0, 0, color, depth, 0.001, k), [color, depth]),
    }


def bench_encoding() -> dict[str, Any]:
    out = {}
    ctx = Context("dev")
    for name, (family, frame, arrays) in encoding_cases().items():
        def ours() -> None:
            for _, typename, msg in frame_messages(frame, family, ctx):
                messages.encode(msg, typename)

        def baseline() -> None:
            for a in arrays:
                a.tobytes()

        ours()  # warm up: rosbags generates each type's serializer on first use
        baseline()
        t_ours, t_base = per_call_s(ours), per_call_s(baseline)
        out[name] = {"encode_us": round(t_ours * 1e6, 2), "baseline_tobytes_us": round(t_base * 1e6, 2),
                     "ratio_vs_tobytes": round(t_ours / t_base, 1)}
    return out


SUBSCRIBER = r"""
import sys, time, threading, json
from touchstack.apps import bus
ep, seconds = sys.argv[1], float(sys.argv[2])
s = bus.open_session(bus.BusConfig(connect=(ep,), multicast_scouting=False))
gaps = bus.GapCounter()
count = [0, 0.0, 0.0]
def on(sample):
    now = time.perf_counter()
    if count[0] == 0:
        count[1] = now
    count[0] += 1
    count[2] = now
    if sample.attachment is not None:
        gaps.feed(str(sample.key_expr), bus.unpack_attachment(sample.attachment.to_bytes())[0])
sub = s.declare_subscriber("bench/**", on)
print("ready", flush=True)
sys.stdin.readline()
time.sleep(0.5)
sub.undeclare(); s.close()
dt = max(count[2] - count[1], 1e-9)
print(json.dumps({"received": count[0], "rate_hz": count[0] / dt, "lost": gaps.lost}), flush=True)
"""


def bench_pubsub(seconds: float) -> dict[str, Any]:
    from bus_peer import free_endpoint

    f = GripperState(1.0, 0, 0.05, 0.0, 1.0)
    ((_, typename, msg),) = frame_messages(f, "gripper", Context("g"))
    payload = messages.encode(msg, typename)
    results = {}
    for mode in ("raw_zenoh_put", "touchstack_stream"):
        ep = free_endpoint()
        session = bus.open_session(bus.BusConfig(listen=(ep,), multicast_scouting=False))
        proc = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, ep, str(seconds)], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None and proc.stdin is not None
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.5)
        sent = 0
        if mode == "raw_zenoh_put":
            raw = session.declare_publisher("bench/raw")
            end = time.perf_counter() + seconds
            while time.perf_counter() < end:
                raw.put(payload)
                sent += 1
        else:
            pub = bus.StreamPublisher(session, "bench/g/joint_states", typename)
            end = time.perf_counter() + seconds
            while time.perf_counter() < end:  # the node's per-frame work: map, encode, put with attachment
                ((_, t, m),) = frame_messages(f, "gripper", Context("g"))
                pub.put(messages.encode(m, t), f.device_time_s)
                sent += 1
        proc.stdin.write("\n")
        proc.stdin.flush()
        res = json.loads(proc.stdout.readline())
        proc.wait(timeout=20)
        session.close()
        results[mode] = {"sent": sent, "sent_hz": round(sent / seconds), "received": res["received"],
                         "received_hz": round(res["rate_hz"]), "delivered_fraction": round(res["received"] / sent, 4),
                         "seq_gaps_counted": res["lost"]}
    results["ratio_received_hz_vs_raw"] = round(results["touchstack_stream"]["received_hz"] /
                                                max(results["raw_zenoh_put"]["received_hz"], 1), 3)
    return results


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    a = ap.parse_args()
    report = {
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_avg": os.getloadavg()},
        "encoding": bench_encoding(),
        "pubsub_joint_state_tcp_loopback": bench_pubsub(a.seconds),
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
