"""The OS side of emulated devices: pseudo-terminals, TCP sockets, transaction links and CAN buses.

One I/O thread (:class:`IoLoop`, a selector loop) owns every pty and socket; a CAN bus gets a receive thread. These
threads only move bytes between the OS and thread-safe queues: they never call an emulator. The physics thread takes
what arrived at each step boundary and hands bytes back through :meth:`Endpoint.send`.
"""

from __future__ import annotations

import errno
import logging
import os
import selectors
import socket
import threading
import tty
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from touchstack.drivers import txlink_codec as tc

log = logging.getLogger(__name__)

PTY_OUT_CAP = 64 * 1024  # host-bound bytes held beyond the kernel pty buffer (~20 KiB): room for a reader that lags
# in --fast mode; beyond it the oldest are lost (counted as overrun). A host that opens late may see up to this much
# old data (pyserial flushes only the kernel's part): drivers resync and take time from device timestamps.
TCP_OUT_CAP = 256 * 1024 * 1024  # local sockets: generous, a camera pushes ~30 MB/s


class IoLoop:
    """A selector thread. Other threads schedule work on it with :meth:`call` (returns a Future)."""

    def __init__(self, name: str = "touchstack-io") -> None:
        self.sel = selectors.DefaultSelector()
        self._calls: deque[tuple[Callable[[], Any], Future[Any]]] = deque()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self.sel.register(self._wake_r, selectors.EVENT_READ, None)
        self._stop = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except BlockingIOError:
            pass  # already pending

    def call(self, fn: Callable[[], Any]) -> "Future[Any]":
        fut: Future[Any] = Future()
        if threading.current_thread() is self._thread:
            try:
                fut.set_result(fn())
            except BaseException as e:  # noqa: BLE001 - handed to the caller
                fut.set_exception(e)
            return fut
        self._calls.append((fn, fut))
        self.wake()
        return fut

    def _run(self) -> None:
        while not self._stop:
            for key, mask in self.sel.select(timeout=0.5):
                if key.data is None:
                    try:
                        os.read(self._wake_r, 4096)
                    except BlockingIOError:
                        pass
                    continue
                try:
                    key.data(mask)
                except Exception:  # an endpoint bug must not take the other devices down
                    log.exception("I/O handler failed")
            while self._calls:
                fn, fut = self._calls.popleft()
                try:
                    fut.set_result(fn())
                except BaseException as e:  # noqa: BLE001
                    fut.set_exception(e)

    def stop(self) -> None:
        self._stop = True
        self.wake()
        self._thread.join(timeout=2.0)
        self.sel.close()
        os.close(self._wake_r)
        os.close(self._wake_w)


class Endpoint:
    """One device's OS channel. ``inbound`` (filled by I/O threads) holds what the host sent, ``overrun`` counts
    host-bound bytes nobody took."""

    def __init__(self, loop: IoLoop) -> None:
        self.loop = loop
        self.inbound: deque[Any] = deque()
        self.overrun = 0
        self.clients = 0  # connections accepted so far (tcp, txlink)

    @property
    def port(self) -> str:
        raise NotImplementedError

    def open(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def send(self, data: Any) -> None:
        raise NotImplementedError


class _Writer:
    """A non-blocking fd writer with a capped buffer (runs in the I/O thread)."""

    def __init__(self, cap: int) -> None:
        self.cap = cap
        self.buf = bytearray()

    def push(self, data: bytes) -> int:
        self.buf += data
        over = len(self.buf) - self.cap
        if over > 0:
            del self.buf[:over]  # newest wins, as in a device's ring buffer
            return over
        return 0


def _write_some(fd: int, data: bytes | bytearray) -> int:
    """A non-blocking write: how much went (0 when the OS buffer is full or the other side hung up)."""
    try:
        return os.write(fd, data)
    except BlockingIOError:
        return 0
    except OSError as e:
        if e.errno != errno.EIO:
            raise
        return 0


class PtyEndpoint(Endpoint):
    """A pseudo-terminal in raw mode with a stable symlink. The rig keeps its own slave fd open, so a host can close
    and reopen the symlink any number of times; closing the master (unplug) hangs the host's fd up.

    The physics thread writes straight to the master (non-blocking: no thread hand-off per step); only a backlog,
    when the host does not read fast enough, is left to the I/O thread, which flushes it when the pty is writable."""

    def __init__(self, loop: IoLoop, link_path: Path) -> None:
        super().__init__(loop)
        self.link_path = link_path
        self.master = -1
        self.slave = -1
        self.slave_name = ""
        self._w = _Writer(PTY_OUT_CAP)
        self._lock = threading.Lock()  # master fd and backlog: physics thread (send) vs I/O thread
        self._watching = False  # a flush is scheduled or EVENT_WRITE is registered

    @property
    def port(self) -> str:
        return str(self.link_path)

    def open(self) -> None:
        self.loop.call(self._open).result(timeout=5)

    def _open(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        name = os.ttyname(slave)
        if self.link_path.is_symlink():
            self.link_path.unlink()  # a stale link from a rig that died
        elif self.link_path.exists():
            os.close(master)
            os.close(slave)
            raise FileExistsError(f"{self.link_path} exists and is not a symlink; choose another --device-dir")
        os.symlink(name, self.link_path)
        with self._lock:
            self.master, self.slave, self.slave_name = master, slave, name
            self._w.buf.clear()
            self._watching = False
        self.loop.sel.register(master, selectors.EVENT_READ, self._ready)

    def _ready(self, mask: int) -> None:
        if mask & selectors.EVENT_READ:
            try:
                data = os.read(self.master, 65536)
            except BlockingIOError:
                data = b""
            except OSError as e:
                if e.errno not in (errno.EIO, errno.EBADF):
                    raise
                data = b""
            if data:
                self.inbound.append(data)
        if mask & selectors.EVENT_WRITE:
            self._flush()

    def _flush(self) -> None:
        """I/O thread: push the backlog; watch for writability while some is left."""
        with self._lock:
            if self.master < 0:
                return
            while self._w.buf:
                n = _write_some(self.master, self._w.buf)
                if not n:
                    break
                del self._w.buf[:n]
            self._watching = bool(self._w.buf)
            events = selectors.EVENT_READ | (selectors.EVENT_WRITE if self._watching else 0)
            self.loop.sel.modify(self.master, events, self._ready)

    def send(self, data: bytes) -> None:
        with self._lock:
            if self.master < 0:
                return
            if not self._w.buf:
                n = _write_some(self.master, data)
                if n == len(data):
                    return
                data = data[n:]
            self.overrun += self._w.push(data)
            if self._watching:  # the I/O thread already waits for the pty to drain
                return
            self._watching = True
        self.loop.call(self._flush)

    def close(self) -> None:
        self.loop.call(self._close).result(timeout=5)

    def _close(self) -> None:
        with self._lock:
            if self.master >= 0:
                self.loop.sel.unregister(self.master)
                os.close(self.master)
                os.close(self.slave)
                self.master = self.slave = -1
        try:
            if self.link_path.is_symlink() and os.readlink(self.link_path) == self.slave_name:
                self.link_path.unlink()
        except FileNotFoundError:
            pass


class _Listener(Endpoint):
    """A TCP listener on 127.0.0.1 that keeps its port number across unplug/replug."""

    scheme = "socket"

    def __init__(self, loop: IoLoop, host: str = "127.0.0.1", port: int = 0) -> None:
        super().__init__(loop)
        self.host = host
        self.tcp_port = port
        self.lsock: socket.socket | None = None
        self.conns: dict[int, tuple[socket.socket, _Writer, bytearray]] = {}
        self.cap = TCP_OUT_CAP

    @property
    def port(self) -> str:
        return f"{self.scheme}://{self.host}:{self.tcp_port}"

    def open(self) -> None:
        self.loop.call(self._open).result(timeout=5)

    def _open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.tcp_port))
        s.listen(4)
        s.setblocking(False)
        self.tcp_port = s.getsockname()[1]
        self.lsock = s
        self.loop.sel.register(s, selectors.EVENT_READ, self._accept)

    def _accept(self, mask: int) -> None:
        assert self.lsock is not None
        try:
            c, _ = self.lsock.accept()
        except BlockingIOError:
            return
        c.setblocking(False)
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.clients += 1
        self._on_connect(c)

    def _on_connect(self, c: socket.socket) -> None:
        self.conns[c.fileno()] = (c, _Writer(self.cap), bytearray())
        fd = c.fileno()
        self.loop.sel.register(c, selectors.EVENT_READ, lambda m, fd=fd: self._conn_ready(fd, m))

    def _drop_conn(self, fd: int) -> None:
        entry = self.conns.pop(fd, None)
        if entry is not None:
            self.loop.sel.unregister(entry[0])
            entry[0].close()

    def _conn_ready(self, fd: int, mask: int) -> None:
        if fd not in self.conns:
            return
        c, _, rbuf = self.conns[fd]
        if mask & selectors.EVENT_READ:
            try:
                data = c.recv(65536)
            except (BlockingIOError, InterruptedError):
                data = None
            except OSError:
                data = b""
            if data == b"":
                self._drop_conn(fd)
                return
            if data:
                self._received(fd, data, rbuf)
        if mask & selectors.EVENT_WRITE:
            self._flush(fd)

    def _received(self, fd: int, data: bytes, rbuf: bytearray) -> None:
        self.inbound.append(data)

    def _flush(self, fd: int) -> None:
        if fd not in self.conns:
            return
        c, w, _ = self.conns[fd]
        while w.buf:
            try:
                n = c.send(w.buf)
            except BlockingIOError:
                break
            except OSError:
                self._drop_conn(fd)
                return
            del w.buf[:n]
        events = selectors.EVENT_READ | (selectors.EVENT_WRITE if w.buf else 0)
        self.loop.sel.modify(c, events, lambda m, fd=fd: self._conn_ready(fd, m))

    def _send_to(self, fd: int, data: bytes) -> None:
        if fd in self.conns:
            self.overrun += self.conns[fd][1].push(data)
            self._flush(fd)

    def close(self) -> None:
        self.loop.call(self._close).result(timeout=5)

    def _close(self) -> None:
        for fd in list(self.conns):
            self._drop_conn(fd)
        if self.lsock is not None:
            self.loop.sel.unregister(self.lsock)
            self.lsock.close()
            self.lsock = None


class TcpEndpoint(_Listener):
    """A byte stream on a TCP socket (pyserial ``socket://`` clients). One host at a time: a new connection replaces
    the previous one, as re-opening a serial port does."""

    def __init__(self, loop: IoLoop, scheme: str = "socket", port: int = 0) -> None:
        super().__init__(loop, port=port)
        self.scheme = scheme

    def _on_connect(self, c: socket.socket) -> None:
        for fd in list(self.conns):
            self._drop_conn(fd)
        super()._on_connect(c)

    def send(self, data: bytes) -> None:
        def push() -> None:
            if self.conns:
                self._send_to(next(iter(self.conns)), data)
            else:
                self.overrun += len(data)  # no host connected: lost, as on a serial line nobody listens to
        self.loop.call(push)


class TxLinkEndpoint(_Listener):
    """The I2C/SPI transaction link: ``inbound`` holds ``(connection, Request)``; replies go to that connection.
    Several hosts may connect (each sees only its own replies)."""

    def __init__(self, loop: IoLoop, protocol: str, port: int = 0) -> None:
        super().__init__(loop, port=port)
        self.scheme = f"{protocol}+tcp"

    def _received(self, fd: int, data: bytes, rbuf: bytearray) -> None:
        rbuf += data
        while True:
            try:
                req, used = tc.decode_request(rbuf)
            except tc.FrameError as e:
                self._send_to(fd, tc.Reply(tc.BAD_REQUEST, 0, str(e).encode()).encode())
                self._drop_conn(fd)
                return
            if req is None:
                return
            del rbuf[:used]
            self.inbound.append((fd, req))

    def send(self, data: tuple[int, bytes]) -> None:
        fd, payload = data
        self.loop.call(lambda: self._send_to(fd, payload))


class CanEndpoint(Endpoint):
    """A python-can bus. python-can's ``udp_multicast`` loops a sender's own frames back to it, so frames this
    endpoint sent are matched and skipped once when they come back."""

    def __init__(self, loop: IoLoop, interface: str, channel: str, bitrate: int) -> None:
        super().__init__(loop)
        self.interface = interface
        self.channel = channel
        self.bitrate = bitrate
        self.bus: Any = None
        self._own: deque[tuple[int, bytes, bool]] = deque(maxlen=256)
        self._own_lock = threading.Lock()
        self._rx: threading.Thread | None = None
        self._running = False

    @property
    def port(self) -> str:
        return f"can://{self.interface}/{self.channel}"

    def open(self) -> None:
        import can

        kwargs: dict[str, Any] = {}
        if self.interface not in ("udp_multicast", "virtual"):
            kwargs["bitrate"] = self.bitrate
        self.bus = can.Bus(interface=self.interface, channel=self.channel, **kwargs)
        self._running = True
        self._rx = threading.Thread(target=self._recv_loop, name=f"can-rx-{self.channel}", daemon=True)
        self._rx.start()

    def _recv_loop(self) -> None:
        while self._running:
            try:
                msg = self.bus.recv(timeout=0.1)
            except Exception:  # bus shut down under us
                if self._running:
                    log.exception("CAN receive failed on %s", self.port)
                return
            if msg is None or msg.is_error_frame or msg.is_remote_frame:
                continue
            key = (msg.arbitration_id, bytes(msg.data), bool(msg.is_extended_id))
            with self._own_lock:
                if key in self._own:
                    self._own.remove(key)
                    continue
            self.inbound.append(key)

    def send(self, data: tuple[int, bytes, bool]) -> None:
        import can

        aid, payload, ext = data
        if self.bus is None:
            return
        if self.interface == "udp_multicast":
            with self._own_lock:
                self._own.append((aid, payload, ext))
        msg = can.Message(arbitration_id=aid, data=payload, is_extended_id=ext)
        try:  # straight from the physics thread: python-can buses take send() beside a receiving thread
            self.bus.send(msg, timeout=0.01)
        except (can.CanError, OSError) as e:
            self.overrun += 1  # the bus did not take it (full buffer, interface down): lost, counted
            if self.overrun == 1:
                log.warning("CAN send on %s failed: %s (further failures are only counted)", self.port, e)

    def close(self) -> None:
        self._running = False
        if self._rx is not None:
            self._rx.join(timeout=1.0)
            self._rx = None
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None
