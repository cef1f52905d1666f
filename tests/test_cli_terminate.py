"""A `touchstack run ...` terminated with SIGTERM (a CI job cancelled, `kill`) tears its emulated lab down: the rig
and node processes run in their own sessions and would otherwise outlive it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_sigterm_stops_the_lab_it_started(tmp_path: Path) -> None:
    app = subprocess.Popen([sys.executable, "-m", "touchstack.apps.cli", "run", "container-state", "--no-liquid",
                            "--out", str(tmp_path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        lab: list[int] = []
        while len(lab) < 2:  # the rig process, then the serve process
            assert app.poll() is None, "the app ended before its lab started"
            assert time.monotonic() < deadline, "no lab processes within 120 s"
            lab = _children(app.pid)
            time.sleep(0.2)
        app.send_signal(signal.SIGTERM)
        app.wait(timeout=60)
        deadline = time.monotonic() + 30
        while any(_alive(p) for p in lab) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [p for p in lab if _alive(p)], "lab processes outlived the terminated app"
    finally:
        if app.poll() is None:
            app.kill()
        for p in _children(app.pid):
            os.killpg(p, signal.SIGKILL)
