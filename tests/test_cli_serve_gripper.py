"""`touchstack serve` on the rig's ports JSON with the emulated Teensy gripper (seed 002's bench): the node serves the
gripper's JointState and its companion tactile array, `touchstack echo` decodes the JointState in another process, and
commands over the bus move the emulated jaws, are refused by the driver's safety limits, or tare the taxels.
Hermetic: explicit tcp endpoint, multicast scouting off; the rig runs here with a fixed seed."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from bus_peer import free_endpoint
from touchstack.apps import bus, messages
from touchstack.emulators.rig import Rig

RIG_FILE = Path(__file__).resolve().parents[1] / "emulators" / "rigs" / "teensy-gripper.toml"
BASE = "touchstack/teensy-gripper/gripper"


def touchstack(*args: str, timeout: float = 90) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "touchstack.apps.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


class Latest:
    """Newest decoded message per key, from an in-test subscriber."""

    def __init__(self, session: Any, keyexpr: str) -> None:
        self.msgs: dict[str, Any] = {}
        self.lock = threading.Lock()
        self.sub = session.declare_subscriber(keyexpr, self._on)

    def _on(self, s: Any) -> None:
        typename = bus.typename_of(s.encoding)
        if typename:
            with self.lock:
                self.msgs[str(s.key_expr)] = messages.decode(s.payload.to_bytes(), typename)

    def wait(self, key: str, cond: Any = lambda m: True, timeout_s: float = 30.0) -> Any:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self.lock:
                m = self.msgs.get(key)
            if m is not None and cond(m):
                return m
            time.sleep(0.05)
        raise AssertionError(f"no message on {key} met the condition within {timeout_s} s (last: {m})")


def test_serve_gripper_echo_and_commands(tmp_path: Path) -> None:
    with Rig(RIG_FILE, seed=11, speed=1.0, device_dir=tmp_path / "dev") as r:
        ports = r.write_ports_json(tmp_path / "ports.json")
        ep = free_endpoint()
        serve = subprocess.Popen([sys.executable, "-m", "touchstack.apps.cli", "serve", str(ports), "--listen", ep,
                                  "--no-multicast"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        session = None
        try:
            assert serve.stdout is not None
            banner = ""
            while not banner.endswith("Ctrl-C to stop\n"):
                line = serve.stdout.readline()
                assert line, f"serve exited: {serve.stderr.read() if serve.stderr else ''}"
                banner += line
            for stream in ("joint_states", "tactile", "tactile_raw", "health"):
                assert f"stream  {BASE}/{stream}" in banner
            for cmd in ("position", "velocity", "effort", "close", "open", "stop", "tare"):
                assert f"command {BASE}/cmd/{cmd}" in banner

            echo = touchstack("echo", f"{BASE}/joint_states", "--count", "3", "--json", "--timeout", "30",
                              "--connect", ep, "--no-multicast")
            assert echo.returncode == 0, echo.stderr
            rows = [json.loads(line) for line in echo.stdout.splitlines()]
            assert [row["seq"] for row in rows] == list(range(rows[0]["seq"], rows[0]["seq"] + 3))
            js = rows[0]["msg"]
            assert js["name"] == ["gripper_opening"] and js["position"][0] == pytest.approx(0.110, abs=0.002)
            assert rows[0]["device_time_ns"] < rows[2]["device_time_ns"]

            session = bus.open_session(bus.BusConfig(connect=(ep,), multicast_scouting=False))
            latest = Latest(session, f"{BASE}/*")
            ((_, info),) = bus.query_json(session, f"{BASE}/info", 10.0)
            assert info["family"] == "gripper" and info["info"]["model"] == "TG2x7"
            pads = info["geometry"]["pads"]
            assert [(p["rows"], p["cols"]) for p in pads] == [(7, 1), (7, 1)] and info["geometry"]["units"] == "N"
            tactile = latest.wait(f"{BASE}/tactile")
            assert [s.name for s in tactile.sensors] == [p["channel"] for p in pads]
            assert [len(s.values) for s in tactile.sensors] == [7, 7]

            def cmd(name: str, typename: str, **fields: Any) -> str:
                payload = messages.encode(messages.make(typename, **fields), typename)
                return bus.call_command(session, f"{BASE}/cmd/{name}", payload, typename, timeout_s=20.0)

            with pytest.raises(bus.ProtocolError, match="SafetyLimitError.*outside"):
                cmd("position", "std_msgs/msg/Float64", data=0.5)
            assert cmd("position", "std_msgs/msg/Float64", data=0.06) == "moving"
            moved = latest.wait(f"{BASE}/joint_states", lambda m: m.position[0] < 0.07, timeout_s=30)
            assert moved.position[0] == pytest.approx(0.06, abs=0.01)
            assert cmd("tare", "std_msgs/msg/Empty") == "tared"
            with pytest.raises(bus.ProtocolError, match="unknown command 'fly'"):
                cmd("fly", "std_msgs/msg/Empty")
            # fire-and-forget put: executed, nobody answers; it shows in the node's counters
            bus.put_command(session, f"{BASE}/cmd/stop", messages.encode(messages.make("std_msgs/msg/Empty"),
                                                                          "std_msgs/msg/Empty"), "std_msgs/msg/Empty")
            health = latest.wait(f"{BASE}/health", lambda m: dict(
                (kv.key, kv.value) for kv in m.status[0].values)["commands"] == "4", timeout_s=20)
            values = {kv.key: int(kv.value) for kv in health.status[0].values}
            assert values["command_errors"] == 2 and values["published"] > 0
            latest.sub.undeclare()
        finally:
            if session is not None:
                session.close()
            if serve.poll() is None:
                serve.send_signal(signal.SIGTERM)
            try:
                code = serve.wait(timeout=20)
            except subprocess.TimeoutExpired:
                serve.kill()
                code = serve.wait()
        assert code == 0
