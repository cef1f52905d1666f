"""The embedded emulated lab an app runs on: the rig in one process, ``touchstack serve`` of its devices in another,
and the app's zenoh session in the caller — three processes that only meet on the bus and on the rig's OS channels,
exactly as with hardware (where the first process is the real rig and the second a ``touchstack serve`` of its
config).

The zenoh sessions are hermetic: the serve process listens on a free loopback port, the app connects to it, multicast
scouting is off, so two labs on one machine never hear each other.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import zenoh

from touchstack.drivers.errors import TouchstackError

from .bus import BusConfig, open_session


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LabError(TouchstackError):
    """The rig or the device nodes did not come up; the message carries their output."""


class EmulatedLab:
    def __init__(self, rig: str, *, seed: int = 0, fast: bool = True, speed: float = 1.0,
                 sets: list[str] | None = None, serve_only: list[str] | None = None,
                 device_options: dict[str, dict[str, Any]] | None = None, workdir: str | Path | None = None, startup_timeout_s: float = 60.0) -> None:
        self.rig_name = rig
        self.seed = seed
        self.fast = fast
        self.speed = speed
        self.sets = list(sets or [])
        self.serve_only = serve_only
        self.device_options = device_options or {}
        self._tmp = tempfile.TemporaryDirectory(prefix="touchstack-lab-") if workdir is None else None
        self.workdir = Path(workdir) if workdir is not None else Path(self._tmp.name)  # type: ignore[union-attr]
        self.startup_timeout_s = startup_timeout_s
        self.ports_path = self.workdir / "ports.json"
        self.endpoint = f"tcp/127.0.0.1:{_free_port()}"
        self.procs: list[subprocess.Popen[str]] = []
        self.session: zenoh.Session | None = None
        self.ports: dict[str, Any] = {}

    def _spawn(self, args: list[str], log: str) -> subprocess.Popen[str]:
        f = open(self.workdir / log, "w")
        p = subprocess.Popen([sys.executable, "-m", "touchstack.apps.cli", *args], stdout=f, stderr=subprocess.STDOUT,
                             text=True, start_new_session=True)
        self.procs.append(p)
        return p

    def _log(self, name: str) -> str:
        try:
            return (self.workdir / name).read_text()[-4000:]
        except OSError:
            return ""

    def start(self) -> "EmulatedLab":
        clock = ["--fast"] if self.fast else ["--speed", str(self.speed)]
        sets = [a for s in self.sets for a in ("--set", s)]
        rig = self._spawn(["emulate", self.rig_name, *clock, "--seed", str(self.seed), *sets,
                           "--device-dir", str(self.workdir / "dev"), "--ports-json", str(self.ports_path)], "rig.log")
        deadline = time.monotonic() + self.startup_timeout_s
        while not self.ports_path.exists():
            if rig.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise LabError(f"rig {self.rig_name!r} did not start:\n{self._log('rig.log')}")
            time.sleep(0.05)
        self.ports = json.loads(self.ports_path.read_text())
        # the device config the nodes serve: the rig's ports, with the app's driver options on top
        config = {k: (dict(v, **self.device_options.get(k, {})) if isinstance(v, dict) else v)
                  for k, v in self.ports.items()}
        config_path = self.workdir / "devices.json"
        config_path.write_text(json.dumps(config, indent=2))
        only = [a for d in (self.serve_only or []) for a in ("--only", d)]
        serve = self._spawn(["serve", str(config_path), "--rig", "lab", *only, "--listen", self.endpoint,
                             "--no-multicast", "--health-period", "1"], "serve.log")
        while "serving" not in self._log("serve.log"):
            if serve.poll() is not None or time.monotonic() > deadline:
                log = self._log("serve.log")
                self.stop()
                raise LabError(f"device nodes did not start:\n{log}")
            time.sleep(0.05)
        self.session = open_session(BusConfig(connect=(self.endpoint,), multicast_scouting=False))
        return self

    @property
    def rig(self) -> str:
        """The <rig> part of the bus keys."""
        return "lab"

    @property
    def control_socket(self) -> str:
        return str(self.ports["_control"]["socket"])

    def control(self, request: dict[str, Any]) -> Any:
        from touchstack.emulators.control import send_control

        return send_control(self.control_socket, request)

    def scene(self, action: str, **params: Any) -> Any:
        """Act on the rig's scene at its next step boundary (place, swap, rotate objects; arm trajectories)."""
        return self.control({"op": "scene", "action": action, **params})

    def stop(self) -> None:
        if self.session is not None:
            self.session.close()
            self.session = None
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        self.procs.clear()
        if self._tmp is not None:
            self._tmp.cleanup()

    def __enter__(self) -> "EmulatedLab":
        try:
            return self.start()
        except BaseException:  # Ctrl-C / SIGTERM while starting: __exit__ will not run, so stop what started
            self.stop()
            raise

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()
