"""Shared by the BioTac tests: where the real recordings are, and an in-process SPI adapter for driver unit tests.

``EmulatedAdapter`` hands each batch to the real BioTac emulator exactly as the rig's SPI link does (one encoded batch
per shift, on a simulation-time cursor), minus the TCP socket; tests that need the socket start a rig.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from touchstack.drivers.spi import SpiBatch, SpiTransport
from touchstack.drivers.spi_codec import BATCH_SELECT, encode_batch
from touchstack.emulators.biotac import BioTacEmulator
from touchstack.emulators.device import EmulatorContext

DATA = Path("/work/shared/data/biotac_penn")
if not DATA.exists():  # CI lays shared/ beside the clone
    DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "biotac_penn"


def replay_spec(obj: str, trial: str) -> str:
    return f"replay:{DATA / (obj + '.npz')}:{trial}"


def make_emulator(world: Any = None, **options: Any) -> BioTacEmulator:
    return BioTacEmulator(EmulatorContext(world=world, name="biotac", options=dict(options),
                                          rng=np.random.default_rng(0)))


class EmulatedAdapter(SpiTransport):
    def __init__(self, emu: BioTacEmulator, bit_rate_hz: int = 4_400_000) -> None:
        super().__init__("emulated", bit_rate_hz)
        self.emu = emu
        self.t_s = 0.0
        self.closed = False

    def shift(self, batch: SpiBatch) -> bytes:
        payload = encode_batch(batch, self.bit_rate_hz)
        miso = self.emu.on_spi(payload, BATCH_SELECT, self.t_s)
        self.t_s += batch.duration_s(self.bit_rate_hz)
        return miso[:len(batch)]

    def close(self) -> None:
        self.closed = True


class LockstepRigAdapter(SpiTransport):
    """The BioTac emulator of a manual rig, shifted in lockstep: each batch runs at the rig's sim time, then the rig
    advances by the batch's duration (what the threaded rig does with the link's wire timing, without the socket)."""

    def __init__(self, rig: Any, device: str = "biotac", bit_rate_hz: int = 4_400_000) -> None:
        super().__init__("lockstep", bit_rate_hz)
        self.rig = rig
        self.emu = rig.emulator(device)

    def shift(self, batch: SpiBatch) -> bytes:
        payload = encode_batch(batch, self.bit_rate_hz)
        miso = self.emu.on_spi(payload, BATCH_SELECT, self.rig.time_s)
        self.rig.advance(max(batch.duration_s(self.bit_rate_hz), self.rig.world.dt_s))
        return miso[:len(batch)]
