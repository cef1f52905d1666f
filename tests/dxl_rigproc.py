"""A rig in its own process, for host-side clients that busy-poll a port (the Dynamixel SDK reads with timeout=0):
in one process such a loop starves the rig's I/O and physics threads of the GIL, which a real bus never suffers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import tomllib  # noqa: F401  (the rig file is TOML)


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def write_rig(path: Path, name: str, devices: dict[str, dict[str, Any]], scene: dict[str, Any] | None = None,
              physics_hz: int = 1000) -> Path:
    lines = [f"name = {_toml(name)}", f"physics_hz = {physics_hz}"]
    if scene:
        lines.append("[scene]")
        lines += [f"{k} = {_toml(v)}" for k, v in scene.items()]
    for dev, opts in devices.items():
        lines.append(f"[devices.{dev}]")
        nested = {k: v for k, v in opts.items() if isinstance(v, dict)}
        lines += [f"{k} = {_toml(v)}" for k, v in opts.items() if not isinstance(v, dict)]
        for k, table in nested.items():
            for sub, vals in table.items():
                lines.append(f"[devices.{dev}.{k}.{sub}]")
                lines += [f"{kk} = {_toml(vv)}" for kk, vv in vals.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


class RigProcess:
    """``touchstack emulate run RIG`` in a child process; ``ports`` is its ports JSON once it is up."""

    def __init__(self, rig: str | Path, *, seed: int = 0, speed: float = 1.0, sets: list[str] | None = None) -> None:
        self.rig, self.seed, self.speed, self.sets = str(rig), seed, speed, sets or []
        self._dir = tempfile.TemporaryDirectory(prefix="ts-rigproc-")
        self.ports_json = Path(self._dir.name) / "ports.json"
        self.proc: subprocess.Popen[bytes] | None = None
        self.ports: dict[str, Any] = {}

    def __enter__(self) -> "RigProcess":
        cmd = [sys.executable, "-m", "touchstack.apps.cli", "emulate", "run", self.rig, "--seed", str(self.seed),
               "--speed", str(self.speed), "--ports-json", str(self.ports_json),
               "--device-dir", str(Path(self._dir.name) / "dev"), "--status-every", "3600"]
        for s in self.sets:
            cmd += ["--set", s]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                err = self.proc.stderr.read().decode() if self.proc.stderr else ""
                raise RuntimeError(f"rig process exited ({self.proc.returncode}): {err[-2000:]}")
            if self.ports_json.exists():
                try:
                    self.ports = json.loads(self.ports_json.read_text())
                    break
                except json.JSONDecodeError:
                    pass
            time.sleep(0.05)
        else:
            self.__exit__(None, None, None)
            raise RuntimeError("rig process did not write its ports JSON within 30 s")
        return self

    def port(self, device: str) -> str:
        return str(self.ports[device]["port"])

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc is not None and self.proc.stderr is not None:
            self.proc.stderr.close()
        self._dir.cleanup()
