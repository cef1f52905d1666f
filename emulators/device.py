"""The contract between the rig and a device emulator. Device issues implement :class:`DeviceEmulator`; the rig
(``rig.py``) owns the world, the clock and the channels, and calls the emulator from its one physics thread, so an
emulator never needs locks and the same seed plus the same commands give bit-identical signals.

An emulator declares its channel; the rig serves it on a real OS channel:

* ``StreamChannel``  — a byte stream: a pseudo-terminal with a stable symlink (``kind="pty"``) or a TCP socket
  (``kind="tcp"``). The rig models the wire: each byte takes ``10 / baud`` s (8N1), half-duplex links turn around,
  USB links add their latency. The emulator gets bytes with :meth:`DeviceEmulator.on_bytes` and answers through
  ``link.write(data)``; the rig releases them when the simulated wire would have delivered them.
* ``CanChannel``     — a python-can bus (``interface``, ``channel``); :meth:`on_can` gets each frame, ``link.send_can``
  answers.
* ``TransactionChannel`` — request/response transactions over a local TCP link (I2C, SPI): :meth:`on_transaction`
  takes the request bytes and returns the response bytes synchronously (the emulator may NACK by raising
  :class:`TransactionNack`).

Emulators import only the drivers' pure codecs (``touchstack.drivers.<device>.codec``), never driver classes.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Literal, Protocol

import numpy as np

from .faults import DeviceFaults

if TYPE_CHECKING:
    from .world import World


@dataclass(frozen=True)
class StreamChannel:
    kind: Literal["pty", "tcp"] = "pty"
    baud: int = 115200
    half_duplex: bool = False
    usb_latency_s: float = 0.0  # USB-serial adapters (FTDI latency timer) or USB CDC poll interval
    bits_per_byte: int = 10  # 8N1
    turnaround_s: float = 0.0  # half duplex: the bus driver switching direction before the device answers
    url_scheme: str = "socket"  # tcp: the port string is f"{url_scheme}://127.0.0.1:PORT"
    tcp_port: int = 0  # tcp: 0 = any free port (kept across unplug/replug)


@dataclass(frozen=True)
class CanChannel:
    interface: str = "udp_multicast"
    channel: str = "239.74.163.2"
    bitrate: int = 1_000_000


@dataclass(frozen=True)
class TransactionChannel:
    protocol: Literal["i2c", "spi"]
    bit_rate_hz: int = 400_000
    address: int | None = None  # I2C: the device's 7-bit address; other addresses NACK (None: answer any)
    tcp_port: int = 0


Channel = StreamChannel | CanChannel | TransactionChannel


class TransactionNack(Exception):
    """Raised by :meth:`DeviceEmulator.on_transaction` when the device does not acknowledge (e.g. still converting)."""


class Link(Protocol):
    """What the rig hands an emulator to answer through."""

    def write(self, data: bytes) -> None: ...  # stream channels
    def send_can(self, arbitration_id: int, data: bytes, is_extended_id: bool = False) -> None: ...


@dataclass
class EmulatorContext:
    world: "World"
    name: str  # the device's name in the rig (and in the ports JSON)
    options: dict[str, Any]
    rng: np.random.Generator  # seeded per device from the rig seed and the device name
    link: Link = field(default=None)  # type: ignore[assignment]  # set by the rig before start()
    faults: DeviceFaults = field(default_factory=DeviceFaults)  # read .drift.at(t_s) and .stalled (rig faults)


class DeviceEmulator(abc.ABC):
    """One emulated device attached to the world. Subclasses set ``driver_type`` (the config ``type`` a driver
    opens it with) and :meth:`channel`."""

    driver_type: ClassVar[str] = ""

    def __init__(self, ctx: EmulatorContext) -> None:
        self.ctx = ctx

    @property
    def world(self) -> "World":
        return self.ctx.world

    @abc.abstractmethod
    def channel(self) -> Channel: ...

    def port_options(self) -> dict[str, Any]:
        """Extra driver options the ports JSON should carry (e.g. the baud rate the emulator serves)."""
        return {}

    def start(self) -> None:
        """Called once the channel is up (e.g. send a power-up burst)."""

    def step(self, t_s: float) -> None:
        """Called after every physics step with the simulation time."""

    def on_bytes(self, data: bytes, t_s: float) -> None:
        """Bytes that arrived from the host (already delayed by the wire model)."""

    def on_can(self, arbitration_id: int, data: bytes, t_s: float) -> None:
        """One CAN frame from the host."""

    def on_transaction(self, request: bytes, t_s: float) -> bytes:
        """One I2C/SPI transaction; return the bytes read back."""
        raise NotImplementedError

    def on_i2c(self, address: int, write: bytes, read_len: int, t_s: float) -> bytes:
        """One I2C transaction (write ``write``, repeated START, read ``read_len`` bytes). Override when the device
        must tell a write-only from a read transaction; by default ``on_transaction(write, t_s)``. The rig pads a
        short answer with 0xFF (the bus pulled high) and cuts a long one to ``read_len``."""
        return self.on_transaction(write, t_s)

    def on_spi(self, mosi: bytes, chip_select: int, t_s: float) -> bytes:
        """One SPI shift with ``chip_select`` asserted; one MISO byte per MOSI byte (padded with 0xFF / cut by the
        rig). By default ``on_transaction(mosi, t_s)``."""
        return self.on_transaction(mosi, t_s)

    def unplugged(self) -> None:
        """The rig cut the channel (fault injection); state may reset like a power cycle."""

    def stop(self) -> None:
        """The rig is shutting down."""
