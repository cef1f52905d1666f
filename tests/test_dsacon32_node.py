"""The DSACON32m as a device node: `touchstack serve` on the rig's ports JSON publishes TactileState frames with the
pad geometry in its info queryable; `touchstack echo` decodes them. Hermetic (explicit endpoint, no multicast)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

from bus_peer import free_endpoint
from rig_emulators import rig_dict

from touchstack.emulators.rig import Rig


def touchstack(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "touchstack.apps.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_serve_echo_tactile_frames_with_geometry(tmp_path: Path) -> None:
    press = {"matrix": 1, "period_s": 0.0, "peak_pa": 60_000.0}
    rig = rig_dict(dsa={"emulator": "dsacon32", "boot_s": 0.2, "ready_s": 0.3, "contact": press})
    with Rig(rig, seed=1, speed=1.0, device_dir=tmp_path / "dev") as r:
        ports = r.write_ports_json(tmp_path / "ports.json")
        ep = free_endpoint()
        serve = subprocess.Popen([sys.executable, "-m", "touchstack.apps.cli", "serve", str(ports), "--rig", "bench",
                                  "--listen", ep, "--no-multicast"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True)
        try:
            assert serve.stdout is not None
            banner = []
            while True:
                line = serve.stdout.readline()
                assert line, f"serve exited early: {serve.stderr.read() if serve.stderr else ''}"
                banner.append(line)
                if line.startswith("serving "):
                    break
            assert any("stream  touchstack/bench/dsa/tactile  [tactile_msgs/msg/TactileState]" in b for b in banner)
            out = touchstack("echo", "touchstack/bench/dsa/tactile", "--count", "2", "--json", "--timeout", "20",
                             "--connect", ep, "--no-multicast")
            assert out.returncode == 0, out.stderr
            msgs = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
            assert len(msgs) == 2 and msgs[1]["device_time_ns"] > msgs[0]["device_time_ns"]
            sensors = msgs[0]["msg"]["sensors"]
            assert [s["name"] for s in sensors] == ["dsa_finger1_distal", "dsa_finger2_distal", "dsa_finger3_distal"]
            assert max(sensors[1]["values"]) > 40_000 and max(sensors[0]["values"]) == 0.0  # Pa, pressed matrix 1
            info = touchstack("info", "--connect", ep, "--no-multicast", "--json")
            node = json.loads(info.stdout)["touchstack/bench/dsa"]
            assert node["family"] == "tactile_array" and node["info"]["firmware"] == "R288"
            pads = node["geometry"]["pads"]
            assert [(p["rows"], p["cols"]) for p in pads] == [(8, 5)] * 3
            assert pads[0]["pitch_m"] == [0.0023, 0.0023] and node["geometry"]["units"] == "Pa"
        finally:
            serve.send_signal(signal.SIGTERM)
            try:
                serve.wait(timeout=15)
            except subprocess.TimeoutExpired:
                serve.kill()
                serve.wait()
