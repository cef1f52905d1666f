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

if TYPE_CHECKING:
    from .world import World


@dataclass(frozen=True)
class StreamChannel:
    kind: Literal["pty", "tcp"] = "pty"
    baud: int = 115200
    half_duplex: bool = False
    usb_latency_s: float = 0.0  # USB-serial adapters (FTDI latency timer) or USB CDC poll interval
    bits_per_byte: int = 10  # 8N1


@dataclass(frozen=True)
class CanChannel:
    interface: str = "udp_multicast"
    channel: str = "239.74.163.2"
    bitrate: int = 1_000_000


@dataclass(frozen=True)
class TransactionChannel:
    protocol: Literal["i2c", "spi"]
    bit_rate_hz: int = 400_000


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

    def unplugged(self) -> None:
        """The rig cut the channel (fault injection); state may reset like a power cycle."""

    def stop(self) -> None:
        """The rig is shutting down."""
