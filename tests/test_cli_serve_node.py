"""`touchstack serve` with a real driver against the rig's emulator: the RealSense D435 driver on the rig's emulated
camera. Then `touchstack info` finds the node by liveliness and its info queryable, `touchstack echo` decodes its
CameraInfo and depth Image, a command is refused with the node's error, and SIGTERM shuts everything down cleanly.
Hermetic: explicit tcp endpoint, multicast scouting off; the rig runs in this process with a fixed seed."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from rig_emulators import rig_dict

from bus_peer import free_endpoint
from touchstack.apps import bus
from touchstack.emulators.rig import Rig

W, H = 64, 48


def touchstack(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "touchstack.apps.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture()
def served_camera(tmp_path: Path):  # type: ignore[no-untyped-def]
    rig = rig_dict(camera={"emulator": "realsense", "width": W, "height": H, "fps": 15})
    with Rig(rig, seed=7, speed=1.0, device_dir=tmp_path / "dev") as r:
        port = r.port("camera")
        cfg = tmp_path / "bench.toml"
        cfg.write_text(f'rig = "bench"\n[devices.camera]\ntype = "realsense-d435"\nport = "{port}"\n'
                       f"width = {W}\nheight = {H}\nfps = 15\n")
        ep = free_endpoint()
        serve = subprocess.Popen([sys.executable, "-m", "touchstack.apps.cli", "serve", str(cfg), "--listen", ep,
                                  "--no-multicast", "--health-period", "0.2"], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        try:
            assert serve.stdout is not None
            lines = []
            while True:
                line = serve.stdout.readline()
                assert line, f"serve exited early: {serve.stderr.read() if serve.stderr else ''}"
                lines.append(line)
                if line.startswith("serving "):
                    break
            yield ep, "".join(lines), serve
        finally:
            if serve.poll() is None:
                serve.send_signal(signal.SIGTERM)
                try:
                    serve.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    serve.kill()
                    serve.wait()


def test_serve_info_echo_command_shutdown(served_camera) -> None:  # type: ignore[no-untyped-def]
    ep, banner, serve = served_camera
    assert "touchstack/bench/camera: realsense-d435" in banner
    for stream in ("color", "depth", "camera_info", "health"):
        assert f"stream  touchstack/bench/camera/{stream}" in banner

    info = touchstack("info", "--connect", ep, "--no-multicast", "--json")
    assert info.returncode == 0, info.stderr
    node = json.loads(info.stdout)["touchstack/bench/camera"]
    assert (node["family"], node["state"], node["info"]["model"]) == ("rgbd_camera", "running", "D435")
    assert {s["name"]: s["type"] for s in node["streams"]} == {
        "color": "sensor_msgs/msg/Image", "depth": "sensor_msgs/msg/Image",
        "camera_info": "sensor_msgs/msg/CameraInfo", "health": "diagnostic_msgs/msg/DiagnosticArray"}
    assert node["intrinsics"]["width"] == W
    text = touchstack("info", "--connect", ep, "--no-multicast")
    assert "touchstack/bench/camera: realsense-d435 (rgbd_camera)" in text.stdout

    ci = touchstack("echo", "touchstack/bench/camera/camera_info", "--count", "2", "--json", "--timeout", "20",
                    "--connect", ep, "--no-multicast")
    assert ci.returncode == 0, ci.stderr
    rows = [json.loads(line) for line in ci.stdout.splitlines()]
    assert len(rows) == 2 and rows[1]["seq"] == rows[0]["seq"] + 1
    msg = rows[0]["msg"]
    assert (msg["width"], msg["height"]) == (W, H)
    assert msg["k"][0] == pytest.approx(node["intrinsics"]["fx"]) and msg["k"][8] == 1.0
    # device time in the attachment and in the header agree, and it advances frame to frame
    stamps = [r["msg"]["header"]["stamp"]["sec"] * 10**9 + r["msg"]["header"]["stamp"]["nanosec"] for r in rows]
    assert stamps == [r["device_time_ns"] for r in rows] and stamps[1] > stamps[0]

    depth = touchstack("echo", "touchstack/bench/camera/depth", "--once", "--json", "--full", "--timeout", "20",
                       "--connect", ep, "--no-multicast")
    d = json.loads(depth.stdout)["msg"]
    assert (d["encoding"], d["step"], len(d["data"])) == ("16UC1", 2 * W, 2 * W * H)

    health = touchstack("echo", "touchstack/bench/camera/health", "--once", "--json", "--timeout", "20",
                        "--connect", ep, "--no-multicast")
    status = json.loads(health.stdout)["msg"]["status"][0]
    values = {kv["key"]: int(kv["value"]) for kv in status["values"]}
    assert status["name"] == "touchstack/bench/camera" and values["published"] > 0

    session = bus.open_session(bus.BusConfig(connect=(ep,), multicast_scouting=False))
    try:
        with pytest.raises(bus.ProtocolError, match="unknown command 'tare'"):
            bus.call_command(session, "touchstack/bench/camera/cmd/tare", b"", "std_msgs/msg/Empty")
    finally:
        session.close()

    serve.send_signal(signal.SIGTERM)
    assert serve.wait(timeout=15) == 0
    assert "stopped" in (serve.stderr.read() if serve.stderr else "")
    gone = touchstack("info", "--connect", ep, "--no-multicast", "--timeout", "0.5")
    assert gone.returncode == 1  # the node's token went with it (and nobody listens on ep any more)


def test_node_survives_unplug_and_replug(tmp_path: Path) -> None:
    """DeviceNode in-process on the real driver: the rig unplugs the camera, the driver reports the disconnect, the
    node reopens it once it is back; the stream resumes with the sequence numbers continuing (no restart)."""
    import threading
    import time

    from touchstack.apps.node import DeviceNode
    from touchstack.drivers import open_device

    rig = rig_dict(camera={"emulator": "realsense", "width": 32, "height": 24, "fps": 15})
    with Rig(rig, seed=3, speed=1.0, device_dir=tmp_path) as r:
        cam = open_device({"type": "realsense-d435", "width": 32, "height": 24, "fps": 15,
                           "port": r.port("camera")}, name="camera")
        session = bus.open_session(bus.BusConfig(listen=(free_endpoint(),), multicast_scouting=False))
        seqs: list[int] = []
        lock = threading.Lock()

        def on_sample(s: object) -> None:
            with lock:
                seqs.append(bus.unpack_attachment(s.attachment.to_bytes())[0])  # type: ignore[attr-defined]

        def wait_for(cond, timeout_s: float) -> None:  # type: ignore[no-untyped-def]
            end = time.monotonic() + timeout_s
            while not cond() and time.monotonic() < end:
                time.sleep(0.05)

        sub = session.declare_subscriber("touchstack/lab/camera/camera_info", on_sample)
        try:
            with DeviceNode(session, "lab", "camera", cam, reconnect_delay_s=0.2) as node:
                wait_for(lambda: len(seqs) >= 5, 20)
                assert len(seqs) >= 5
                r.faults.unplug("camera")
                wait_for(lambda: "disconnected" in node.last_error, 30)
                assert "disconnected" in node.last_error
                before = len(seqs)
                r.faults.replug("camera")
                wait_for(lambda: node.counters["reconnects"] == 1 and len(seqs) >= before + 5, 40)
                assert node.counters["reconnects"] == 1
                assert node.health_message().status[0].level in (0, 1)  # running again
        finally:
            sub.undeclare()
            session.close()
    with lock:
        assert len(seqs) >= before + 5
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)  # continuing, never restarting
    g = bus.GapCounter()
    for q in seqs:
        g.feed("k", q)
    assert g.restarts == 0
