"""A `touchstack run ...` terminated with SIGTERM (a CI job cancelled, `kill`) tears its emulated lab down: the rig
and node processes run in their own sessions and would otherwise outlive it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _children(pid: int) -> list[int]:
    """Child processes of ``pid``, whichever of its threads started them."""
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("liquid", [False, True], ids=["one-lab", "with-the-liquid-lab-beside"])
def test_sigterm_stops_the_lab_it_started(tmp_path: Path, liquid: bool) -> None:
    app = subprocess.Popen([sys.executable, "-m", "touchstack.apps.cli", "run", "container-state",
                            *([] if liquid else ["--no-liquid"]), "--out", str(tmp_path)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    lab: list[int] = []
    try:
        deadline = time.monotonic() + 120
        # each lab: the rig process, then the serve process; with liquid, §III's lab starts beside §II's
        while len(lab) < (4 if liquid else 2):
            assert app.poll() is None, "the app ended before its lab started"
            assert time.monotonic() < deadline, "no lab processes within 120 s"
            lab = _children(app.pid)
            time.sleep(0.2)
        app.send_signal(signal.SIGTERM)
        app.wait(timeout=120)  # the liquid lab finishes the trial it runs (device-time bound), then stops
        deadline = time.monotonic() + 30
        while any(_alive(p) for p in lab) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [p for p in lab if _alive(p)], "lab processes outlived the terminated app"
    finally:  # whatever failed, leave no lab behind (they run in their own sessions: kill their groups)
        kids = set(lab) | set(_children(app.pid))
        if app.poll() is None:
            app.kill()
        for p in kids:
            try:
                os.killpg(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
