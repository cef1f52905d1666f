"""Small device emulators that exercise the rig framework itself (fixtures of the rig's tests, loaded through a
rig file's ``plugins``). Real devices live in touchstack.emulators.<device>."""

from __future__ import annotations

from typing import Any

from touchstack.emulators.device import (CanChannel, DeviceEmulator, EmulatorContext, StreamChannel,
                                         TransactionChannel, TransactionNack)
from touchstack.emulators.registry import register_emulator


@register_emulator("test-counter")
class CounterEmulator(DeviceEmulator):
    """Streams ``seq,value,drift\\n`` lines at ``rate_hz``: a counter plus seeded Gaussian noise, so determinism
    tests can compare bytes. Answers ``?`` with ``seq\\n``."""

    driver_type = "test-counter"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        self.rate_hz = float(ctx.options.get("rate_hz", 100.0))
        self.kind = str(ctx.options.get("kind", "pty"))
        self.baud = int(ctx.options.get("baud", 115200))
        self.seq = 0
        self.next_s = 0.0
        self.starts = 0

    def channel(self) -> StreamChannel:
        return StreamChannel(kind=self.kind, baud=self.baud)  # type: ignore[arg-type]

    def port_options(self) -> dict[str, Any]:
        return {"baudrate": self.baud}

    def start(self) -> None:
        self.starts += 1
        self.ctx.link.write(b"hello\n")

    def on_bytes(self, data: bytes, t_s: float) -> None:
        for _ in range(data.count(b"?")):
            self.ctx.link.write(f"{self.seq}\n".encode())

    def step(self, t_s: float) -> None:
        if self.rate_hz > 0 and t_s + 1e-12 >= self.next_s:
            self.next_s += 1.0 / self.rate_hz
            value = self.seq + self.ctx.rng.normal(0.0, 0.1)
            drift = self.ctx.faults.drift.at(t_s)
            self.ctx.link.write(f"{self.seq},{value:.6f},{drift:.6f}\n".encode())
            self.seq += 1


@register_emulator("test-echo")
class EchoEmulator(DeviceEmulator):
    """Echoes every byte; records when (simulation time) each chunk arrived."""

    driver_type = "test-echo"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        o = ctx.options
        self.ch = StreamChannel(kind=o.get("kind", "pty"), baud=int(o.get("baud", 115200)),
                                half_duplex=bool(o.get("half_duplex", False)),
                                usb_latency_s=float(o.get("usb_latency_s", 0.0)),
                                turnaround_s=float(o.get("turnaround_s", 0.0)))
        self.received: list[tuple[float, bytes]] = []
        self.burst = int(o.get("burst_at_start", 0))

    def channel(self) -> StreamChannel:
        return self.ch

    def start(self) -> None:
        if self.burst:
            self.ctx.link.write(bytes(i & 0xFF for i in range(self.burst)))

    def on_bytes(self, data: bytes, t_s: float) -> None:
        self.received.append((t_s, data))
        self.ctx.link.write(data)


@register_emulator("test-can")
class CanEchoEmulator(DeviceEmulator):
    """Answers each CAN frame with id + 1 and the data reversed."""

    driver_type = "test-can"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        self.ch = CanChannel(interface=ctx.options.get("interface", "udp_multicast"),
                             channel=ctx.options.get("channel", "239.74.163.9"))
        self.received: list[tuple[float, int, bytes]] = []

    def channel(self) -> CanChannel:
        return self.ch

    def on_can(self, arbitration_id: int, data: bytes, t_s: float) -> None:
        self.received.append((t_s, arbitration_id, data))
        self.ctx.link.send_can(arbitration_id + 1, data[::-1])


@register_emulator("test-adc")
class AdcEmulator(DeviceEmulator):
    """An I2C ADC shaped like the LTC2499's handshake: a write starts a conversion of ``conversion_s`` during which
    the address NACKs; a read returns 4 bytes (the conversion count, big-endian)."""

    driver_type = "test-adc"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        self.address = int(ctx.options.get("address", 0x45))
        self.conversion_s = float(ctx.options.get("conversion_s", 0.01))
        self.busy_until_s = 0.0
        self.conversions = 0
        self.last_write = b""

    def channel(self) -> TransactionChannel:
        return TransactionChannel("i2c", 400_000, address=self.address)

    def on_i2c(self, address: int, write: bytes, read_len: int, t_s: float) -> bytes:
        if t_s < self.busy_until_s:
            raise TransactionNack()
        if write:
            self.last_write = write
        if write and not read_len:
            self.busy_until_s = t_s + self.conversion_s
            self.conversions += 1
            return b""
        return self.conversions.to_bytes(4, "big")


@register_emulator("test-spi")
class SpiEmulator(DeviceEmulator):
    """SPI: answers each MOSI byte with its bitwise complement (short answers are padded by the rig)."""

    driver_type = "test-spi"

    def channel(self) -> TransactionChannel:
        return TransactionChannel("spi", 4_400_000)

    def on_spi(self, mosi: bytes, chip_select: int, t_s: float) -> bytes:
        if chip_select != 1:
            return b""
        return bytes(b ^ 0xFF for b in mosi)


def rig_dict(name: str = "t", **devices: dict[str, Any]) -> dict[str, Any]:
    """A rig (as a parsed dict) with these test devices; the plugin module is this one."""
    return {"name": name, "plugins": ["rig_emulators"], "devices": devices}


def wait_inbound(rig: Any, device: str, timeout_s: float = 5.0) -> None:
    """Manual rigs: wait until the I/O thread has queued what a host sent (so the pick-up step is known)."""
    import time

    deadline = time.monotonic() + timeout_s
    while not rig.slots[device].endpoint.inbound:
        if time.monotonic() > deadline:
            raise TimeoutError(f"nothing from the host reached {device} within {timeout_s} s")
        time.sleep(0.001)
