"""Host side of the I2C/SPI transaction link: what a driver uses for ``i2c+tcp://HOST:PORT`` and ``spi+tcp://HOST:PORT``
ports (an emulated rig serves them; the framing is in :mod:`touchstack.drivers.txlink_codec`).

The calls mirror what a real bus master does, so a driver written against this works on ``smbus2``/``spidev`` with the
same sequence of transactions::

    with TxLink("i2c+tcp://127.0.0.1:40123") as bus:
        bus.i2c_write(0x45, b"\\xB0\\x80")      # select CH0, 1x speed
        raw = bus.i2c_read(0x45, 4)             # raises NackError while the ADC converts

Errors are typed: :class:`NackError` (the device did not acknowledge), :class:`~touchstack.drivers.errors.DeviceTimeout`
(no reply within ``timeout_s``: stalled or unplugged), :class:`~touchstack.drivers.errors.DisconnectedError` (the link
closed), :class:`~touchstack.drivers.errors.ProtocolError` (malformed reply or an error the device side reported).
"""

from __future__ import annotations

import socket
import time
from types import TracebackType

from . import txlink_codec as tc
from .errors import DeviceTimeout, DisconnectedError, ProtocolError, TouchstackError
from .ports import PortSpec, parse_port


class NackError(TouchstackError):
    """The addressed device did not acknowledge (absent, or busy such as an ADC mid-conversion). Retrying later is
    what real hosts do."""

    def __init__(self, port: str, addr: int) -> None:
        super().__init__(f"{port}: no ACK from address 0x{addr:02X} (device absent or busy); retry in a few ms")
        self.port = port
        self.addr = addr


class TxLink:
    """One connection to a transaction link. Not thread-safe: one bus master per link, as on a real bus."""

    def __init__(self, port: str, *, timeout_s: float = 0.5) -> None:
        spec: PortSpec = parse_port(port)
        if spec.scheme not in ("i2c+tcp", "spi+tcp"):
            raise ProtocolError(f"{port}: not a transaction-link port; expected i2c+tcp://HOST:PORT or "
                                "spi+tcp://HOST:PORT")
        self.port = port
        self.protocol = spec.scheme.split("+")[0]
        self.timeout_s = timeout_s
        self._address = spec.host_port
        self._sock: socket.socket | None = None
        self._buf = bytearray()
        self._seq = 0

    # -- lifecycle -------------------------------------------------------------------------------------------
    def open(self) -> "TxLink":
        if self._sock is not None:
            return self
        try:
            s = socket.create_connection(self._address, timeout=self.timeout_s)
        except OSError as e:
            raise DisconnectedError(f"cannot connect to transaction link {self.port}: {e}. Is the rig running and "
                                    "the device plugged in?") from e
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = s
        self._buf.clear()
        return self

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> "TxLink":
        return self.open()

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    # -- transactions ----------------------------------------------------------------------------------------
    def i2c(self, addr: int, write: bytes = b"", read_len: int = 0) -> bytes:
        """One I2C transaction: write ``write`` then (repeated START) read ``read_len`` bytes."""
        if self.protocol != "i2c":
            raise ProtocolError(f"{self.port} is an SPI link; use spi()")
        if not 0 <= addr <= 0x7F:
            raise ValueError(f"I2C address must be 7-bit (0..0x7F), got 0x{addr:X}")
        return self._transact(tc.OP_I2C, addr, bytes(write), read_len)

    def i2c_write(self, addr: int, data: bytes) -> None:
        self.i2c(addr, data, 0)

    def i2c_read(self, addr: int, n: int) -> bytes:
        return self.i2c(addr, b"", n)

    def spi(self, mosi: bytes, chip_select: int = 1) -> bytes:
        """One full-duplex SPI shift with ``chip_select`` asserted; returns one MISO byte per MOSI byte."""
        if self.protocol != "spi":
            raise ProtocolError(f"{self.port} is an I2C link; use i2c()")
        return self._transact(tc.OP_SPI, chip_select, bytes(mosi), len(mosi))

    def _transact(self, op: int, addr: int, write: bytes, read_len: int) -> bytes:
        sock = self._sock if self._sock is not None else self.open()._sock
        assert sock is not None
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        seq = self._seq
        try:
            sock.sendall(tc.Request(op, addr, seq, write, read_len).encode())
        except OSError as e:
            self.close()
            raise DisconnectedError(f"transaction link {self.port} closed while sending: {e}") from e
        deadline = time.monotonic() + self.timeout_s
        while True:
            try:
                reply, used = tc.decode_reply(self._buf)
            except tc.FrameError as e:
                self.close()
                raise ProtocolError(f"{self.port}: {e}") from e
            if reply is not None:
                del self._buf[:used]
                if reply.seq != seq:  # a late reply to a request that already timed out
                    continue
                return self._check(reply, addr, read_len)
            left = deadline - time.monotonic()
            if left <= 0:
                raise DeviceTimeout(f"{self.port}: no reply from 0x{addr:02X} within {self.timeout_s:.3f} s "
                                    "(device stalled or unplugged?)")
            sock.settimeout(left)
            try:
                chunk = sock.recv(65536)
            except socket.timeout:
                continue
            except OSError as e:
                self.close()
                raise DisconnectedError(f"transaction link {self.port} failed: {e}") from e
            if not chunk:
                self.close()
                raise DisconnectedError(f"transaction link {self.port} closed by the device side (unplugged or rig "
                                        "stopped)")
            self._buf += chunk

    def _check(self, reply: tc.Reply, addr: int, read_len: int) -> bytes:
        if reply.status == tc.OK:
            if len(reply.data) != read_len:
                raise ProtocolError(f"{self.port}: asked for {read_len} bytes, got {len(reply.data)}")
            return reply.data
        if reply.status == tc.NACK:
            raise NackError(self.port, addr)
        text = reply.data.decode("utf-8", "replace")
        raise ProtocolError(f"{self.port}: device side answered {tc.STATUS_NAMES.get(reply.status, reply.status)}: "
                            f"{text}")
