"""The rig's control channel: a Unix socket (``<device dir>/control.sock``, announced in the ports JSON under
``_control``) taking one JSON object per line and answering one per line.

Requests: ``{"op": "fault", "device": NAME, "kind": KIND, ...params}`` with the parameters of
:class:`touchstack.emulators.rig.FaultControl` (``probability``, ``count``, ``direction``, ``delay_s``, ``duration_s``,
``rate_per_s``, ``offset``, ``what`` for clear), ``{"op": "scene", "action": ACTION, ...params}`` (emulators/stage.py:
place an object, rotate it, lift it with the arm, run a wrist trajectory), or ``{"op": "status"}``.
Replies: ``{"ok": true, "result": {...}}`` or ``{"ok": false, "error": "..."}``.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .faults import FaultCommand

if TYPE_CHECKING:
    from .rig import Rig


class ControlServer:
    def __init__(self, rig: "Rig", path: Path) -> None:
        self.rig = rig
        if len(str(path)) > 100:  # AF_UNIX paths are limited to 108 bytes
            path = Path(tempfile.gettempdir()) / f"touchstack-{os.getpid()}-{id(rig):x}.sock"
        self.path = path
        if path.exists() or path.is_symlink():
            path.unlink()
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.bind(str(path))
        self.sock.listen(4)
        self.sock.settimeout(0.2)
        self._stop = False
        self._thread = threading.Thread(target=self._serve, name="touchstack-control", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop:
            try:
                conn, _ = self.sock.accept()
            except (socket.timeout, TimeoutError):
                continue
            except OSError:
                return
            threading.Thread(target=self._handle, args=(conn,), daemon=True).start()

    def _handle(self, conn: socket.socket) -> None:
        with conn, conn.makefile("rwb") as f:
            for line in f:
                try:
                    req = json.loads(line)
                    reply: dict[str, Any] = {"ok": True, "result": self._do(req)}
                except Exception as e:  # every error goes back to the client, named
                    reply = {"ok": False, "error": f"{type(e).__name__}: {e}"}
                f.write(json.dumps(reply).encode() + b"\n")
                f.flush()

    def _do(self, req: dict[str, Any]) -> Any:
        op = req.get("op")
        if op == "status":
            return self.rig.status()
        if op == "fault":
            params = {k: v for k, v in req.items() if k not in ("op", "device", "kind")}
            return self.rig.command(FaultCommand(str(req.get("device")), str(req.get("kind")), params))
        if op == "scene":
            params = {k: v for k, v in req.items() if k not in ("op", "action")}
            return self.rig.scene_command(str(req.get("action")), **params)
        raise ValueError(f"unknown op {op!r}; use 'fault', 'scene' or 'status'")

    def close(self) -> None:
        self._stop = True
        try:
            self.sock.close()
        finally:
            self._thread.join(timeout=1.0)
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass


def send_control(path: str | Path, request: dict[str, Any], timeout_s: float = 10.0) -> Any:
    """Send one request to a rig's control socket; returns the result or raises RuntimeError with the rig's error."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(timeout_s)
        try:
            s.connect(str(path))
        except OSError as e:
            raise ConnectionError(f"cannot reach the rig's control socket {path}: {e}. Is the rig running?") from e
        s.sendall(json.dumps(request).encode() + b"\n")
        buf = b""
        while not buf.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                raise ConnectionError(f"the rig closed the control socket {path} without answering")
            buf += chunk
    reply = json.loads(buf)
    if not reply.get("ok"):
        raise RuntimeError(reply.get("error", "unknown error"))
    return reply.get("result")
