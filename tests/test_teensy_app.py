"""``touchstack run tactile-test``: the built-in rig in-process (JSON and plot), and a running rig via --ports-json."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from touchstack.perception.tactile_test import clean_tactile_test

CLI = [sys.executable, "-m", "touchstack.apps.cli"]


def test_json_and_plot_from_the_built_in_rig(tmp_path: Path) -> None:
    png = tmp_path / "tomato.png"
    out = subprocess.run(CLI + ["run", "tactile-test", "--object", "tomato", "--state", "unripe", "--json",
                                "--plot", str(png), "--seed", "1"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    assert (doc["object"], doc["state"], doc["result"]) == ("tomato", "unripe", "ACQUIRED")
    forces = np.array([f["taxels_n"] for f in doc["frames"]])
    assert forces.shape[1] == 14 and len(forces) > 100
    np.testing.assert_allclose(doc["cleaned"], clean_tactile_test(forces), atol=1e-4)
    assert doc["cleaned"] == doc["frames"][doc["peak_index"]]["taxels_n"]
    times = [f["t_s"] for f in doc["frames"]]
    assert all(b > a for a, b in zip(times, times[1:]))
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_connects_to_a_running_rig_and_prints_a_table(tmp_path: Path) -> None:
    ports = tmp_path / "ports.json"
    rig = subprocess.Popen(CLI + ["emulate", "teensy-gripper", "--fast", "--ports-json", str(ports),
                                  "--device-dir", str(tmp_path / "dev"), "--status-every", "0",
                                  "--set", 'scene.objects=[{ name = "soda_can", state = "empty" }]'],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not ports.exists():
            assert rig.poll() is None and time.monotonic() < deadline, "rig did not come up"
            time.sleep(0.05)
        out = subprocess.run(CLI + ["run", "tactile-test", "--ports-json", str(ports)], capture_output=True,
                             text=True, timeout=120)
    finally:
        rig.terminate()
        rig.wait(timeout=20)
    assert out.returncode == 0, out.stderr
    assert "ACQUIRED" in out.stdout and "<- peak" in out.stdout
    cleaned = [float(x) for x in out.stdout.split("cleaned (N):")[1].splitlines()[0].split()]
    assert len(cleaned) == 14 and max(cleaned) > 0.3


def test_errors_name_what_to_do() -> None:
    out = subprocess.run(CLI + ["run", "tactile-test"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--object is required" in out.stderr
    out = subprocess.run(CLI + ["run", "tactile-test", "--object", "banana"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode != 0 and "banana" in out.stderr
