"""A second process for bus tests: publishes gripper JointState messages (through the node's real family mapping and
StreamPublisher) on an explicit tcp endpoint with scouting off. Not collected by pytest (no test_ prefix).

    python tests/bus_peer.py --listen tcp/127.0.0.1:PORT --count N [--skip K] [--period S]

Message i carries opening 0.001*i m, rate -0.01 m/s, effort 0.5*i N at device time 10 + 0.01*i s. ``--skip K``
leaves out message K (its sequence number is still used), so subscribers must count one gap.
It waits until a subscriber matches, publishes, then stays up until its stdin closes (or --linger seconds).
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import threading
import time

from touchstack.apps import bus, messages
from touchstack.apps.mapping import Context, frame_messages
from touchstack.drivers.frames import GripperState


def free_endpoint() -> str:
    """A tcp endpoint on 127.0.0.1 with a port the OS just handed out (free unless someone races us for it)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"


def start_peer(endpoint: str, *args: str) -> subprocess.Popen[str]:
    """Start this script as a publisher process and wait for its "ready" line."""
    proc = subprocess.Popen([sys.executable, __file__, "--listen", endpoint, *args], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if line.strip() != "ready":
        proc.kill()
        raise RuntimeError(f"bus peer did not start: {line!r}")
    return proc


def stop_peer(proc: subprocess.Popen[str]) -> None:
    if proc.stdin:
        proc.stdin.close()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--listen", required=True)
    p.add_argument("--rig", default="testrig")
    p.add_argument("--device", default="gripper")
    p.add_argument("--count", type=int, default=5)
    p.add_argument("--skip", type=int, default=-1)
    p.add_argument("--period", type=float, default=0.02)
    p.add_argument("--linger", type=float, default=30.0)
    a = p.parse_args()
    session = bus.open_session(bus.BusConfig(listen=(a.listen,), multicast_scouting=False))
    key = bus.stream_key(a.rig, a.device, "joint_states")
    pub = bus.StreamPublisher(session, key, "sensor_msgs/msg/JointState")
    print("ready", flush=True)
    deadline = time.monotonic() + 20.0
    while not pub._pub.matching_status and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.2)  # let the subscriber's declaration settle on both sides
    for i in range(a.count):
        f = GripperState(device_time_s=10.0 + 0.01 * i, seq=i, position_m=0.001 * i, velocity_m_s=-0.01,
                         effort_n=0.5 * i)
        ((_, typename, msg),) = frame_messages(f, "gripper", Context(a.device))
        if i == a.skip:
            pub.seq += 1  # as if the bus had dropped it
        else:
            pub.put(messages.encode(msg, typename), f.device_time_s)
        time.sleep(a.period)
    print("published", flush=True)
    # stay up (so in-flight samples are delivered) until the test closes our stdin, at most --linger seconds
    timer = threading.Timer(a.linger, lambda: os._exit(0))
    timer.daemon = True
    timer.start()
    sys.stdin.read()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
