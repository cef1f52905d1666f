"""A second process for bus tests: publishes gripper JointState messages (through the node's real family mapping and
StreamPublisher) on an explicit tcp endpoint with scouting off. Not collected by pytest (no test_ prefix).

    python tests/bus_peer.py --listen tcp/127.0.0.1:PORT [--skip-every K] [--period S]

Message seq carries opening 0.001*seq m, rate -0.01 m/s, effort 0.5*seq N at device time 10 + 0.01*seq s. With
``--skip-every K`` the messages with seq % K == K - 1 are left out (their sequence numbers still used), as if the bus
had dropped them, so subscribers must count those gaps. It publishes continuously, every --period seconds, until its
stdin closes (or --linger seconds pass): a subscriber joins whenever it is ready and checks the window it saw, so the
tests do not depend on when zenoh has propagated the subscription.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import threading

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


def expected_skips(first: int, last: int, every: int) -> set[int]:
    return {q for q in range(first, last + 1) if every and q % every == every - 1}


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--listen", required=True)
    p.add_argument("--rig", default="testrig")
    p.add_argument("--device", default="gripper")
    p.add_argument("--skip-every", type=int, default=0)
    p.add_argument("--period", type=float, default=0.02)
    p.add_argument("--linger", type=float, default=60.0)
    a = p.parse_args()
    session = bus.open_session(bus.BusConfig(listen=(a.listen,), multicast_scouting=False))
    key = bus.stream_key(a.rig, a.device, "joint_states")
    pub = bus.StreamPublisher(session, key, "sensor_msgs/msg/JointState")
    done = threading.Event()

    def wait_stdin() -> None:
        sys.stdin.read()
        done.set()

    threading.Thread(target=wait_stdin, daemon=True).start()
    timer = threading.Timer(a.linger, done.set)
    timer.daemon = True
    timer.start()
    print("ready", flush=True)
    while not done.is_set():
        i = pub.seq
        f = GripperState(device_time_s=10.0 + 0.01 * i, seq=i, position_m=0.001 * i, velocity_m_s=-0.01,
                         effort_n=0.5 * i)
        ((_, typename, msg),) = frame_messages(f, "gripper", Context(a.device))
        if a.skip_every and i % a.skip_every == a.skip_every - 1:
            pub.seq += 1  # as if the bus had dropped it
        else:
            pub.put(messages.encode(msg, typename), f.device_time_s)
        done.wait(a.period)
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
