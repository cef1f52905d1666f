"""The emulated BioTac's SPI slave, driven through DeviceEmulator.on_spi as the rig drives it."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.drivers import spi_codec
from touchstack.drivers.biotac import codec as bt
from touchstack.emulators.biotac import BioTacEmulator, parse_source
from touchstack.emulators.device import EmulatorContext
from touchstack.emulators.registry import emulator_class

from biotac_helpers import DATA
TRIAL = "cork_pdc100_1cm_01"
BYTE_S = 8 / bt.BIT_RATE_HZ


def replay_emulator(**options: object) -> BioTacEmulator:
    opts = {"source": f"replay:{DATA / 'cork.npz'}:{TRIAL}", **options}
    return BioTacEmulator(EmulatorContext(world=None, name="biotac", options=opts,  # type: ignore[arg-type]
                                          rng=np.random.default_rng(0)))


@pytest.fixture(scope="module")
def cork() -> dict[str, np.ndarray]:
    with np.load(DATA / "cork.npz") as z:
        return {k: z[k] for k in z.files if k.startswith(TRIAL)}


def sample(emu: BioTacEmulator, cmd: int, t: float, sensors: tuple[int, ...] = (0, 1),
           read_after_s: float = 60e-6) -> list[bytes]:
    """Broadcast a command word, then read one word from each sensor."""
    emu.on_spi(bytes((cmd, 0)), bt.CS_ALL, t)
    return [emu.on_spi(b"\0\0", bt.chip_select(k), t + read_after_s + k * 4 * BYTE_S) for k in sensors]


def test_registered_and_source_parsing() -> None:
    assert emulator_class("biotac") is BioTacEmulator
    assert parse_source("replay:/a/b:c.npz:trial_1") == ("replay", "/a/b:c.npz", "trial_1")
    with pytest.raises(ValueError, match="replay:<npz file>:<trial>"):
        parse_source("replay:nofile")


def test_sample_then_read_gives_the_recorded_value(cork: dict[str, np.ndarray]) -> None:
    """Commands of the default sequence, one slot at a time: slot n plays the recording at n / 4400 s."""
    emu = replay_emulator()
    seq = bt.sequence("default")
    for frame in range(2):
        got = [sample(emu, cmd, (frame * 44 + i) * 1e-3) for i, cmd in enumerate(seq.commands)]
        for k in (0, 1):
            words = [bt.decode_word(*g[k]) for g in got]
            pre = f"{TRIAL}__finger_{k}__"
            assert words[1::2] == list(cork[pre + "pac"][frame])
            assert words[0:38:2] == list(cork[pre + "electrodes"][frame])
            assert words[38::2] == [cork[pre + c][frame] for c in ("pdc", "tac", "tdc")]
    assert emu.bus.slaves[0].slot == 88  # type: ignore[union-attr]


def test_read_sooner_than_50us_is_an_error_word() -> None:
    emu = replay_emulator()
    w0, _ = sample(emu, 0x83, 0.0, read_after_s=20e-6)
    assert w0 == bt.error_word_bytes(bt.ERR_INSUFFICIENT_SAMPLING_DELAY)


def test_command_errors() -> None:
    emu = replay_emulator()
    assert sample(emu, 0x82, 0.0)[0] == bt.error_word_bytes(bt.ERR_PARITY)  # PDC with its parity bit cleared
    assert sample(emu, 0x42, 1e-3)[0] == bt.error_word_bytes(bt.ERR_UNKNOWN_COMMAND)
    assert sample(emu, bt.command_byte(bt.Channel.E20), 2e-3)[0] == bt.error_word_bytes(
        bt.ERR_CHANNEL_NOT_RECOGNISED)  # E20 exists on the SP only
    # a command right after the previous word (< 10 µs): insufficient delay
    emu.on_spi(b"\0\0", 0x01, 3e-3)
    emu.on_spi(bytes((0x83, 0)), 0x01, 3e-3 + 5 * BYTE_S)
    assert emu.on_spi(b"\0\0", 0x01, 3.1e-3) == bt.error_word_bytes(bt.ERR_INSUFFICIENT_DELAY)
    # resend repeats the last data word
    w = sample(emu, 0x83, 4e-3)[0]
    emu.on_spi(bytes((bt.RESEND_COMMAND, 0)), 0x01, 5e-3)
    assert emu.on_spi(b"\0\0", 0x01, 5.1e-3) == w
    counts = emu.bus.slaves[0].counts  # type: ignore[union-attr]
    assert counts.parity_errors == 1 and counts.error_words >= 4


def read_property(emu: BioTacEmulator, sensor: int, prop: int, n: int, t: float) -> bytes:
    cs = bt.chip_select(sensor)
    emu.on_spi(bt.property_command(prop), cs, t)
    return b"".join(emu.on_spi(b"\0", cs, t + 1e-4 + i * 1e-5) for i in range(n))


def test_property_answers_and_absent_sensor() -> None:
    emu = replay_emulator(sensors=2, serials=["BT0001", "BT0002"], cpu_khz=40000)
    assert bt.decode_property_text(read_property(emu, 0, bt.Property.SERIAL_NUMBER, 10, 0.0)) == "BT0001"
    assert bt.decode_property_text(read_property(emu, 1, bt.Property.SERIAL_NUMBER, 10, 0.01)) == "BT0002"
    assert bt.decode_property_text(read_property(emu, 0, bt.Property.FIRMWARE_VERSION, 6, 0.02)) == "0211"
    assert bt.decode_property_u16(read_property(emu, 0, bt.Property.CPU_SPEED, 2, 0.03)) == 40000
    pattern = read_property(emu, 0, bt.Property.SAMPLING_PATTERN, 45, 0.04)
    assert pattern[:44] == bt.sequence("default").commands
    # chip select 0x04 has no sensor: MISO floats high, the serial reads empty → absent
    assert read_property(emu, 2, bt.Property.SERIAL_NUMBER, 4, 0.05) == b"\xff" * 4
    # after a property answer the sensor samples again
    assert bt.decode_word(*sample(emu, 0x83, 0.06)[0]) > 0


def test_batch_payload_runs_on_the_sim_clock(cork: dict[str, np.ndarray]) -> None:
    """A whole batch in one link shift (spi_codec), delays included, as the driver sends it."""
    emu = replay_emulator()
    b = spi_codec.SpiBatch()
    reads = []
    for cmd in bt.sequence("default").commands:
        b.select(0x03)
        b.shift(bytes((cmd, 0)))
        b.select(0)
        b.delay_ns(50_000)
        for k in (0, 1):
            b.select(1 << k)
            reads.append(b.shift(b"\0\0"))
        b.select(0)
        b.delay_ns(170_000)
    payload = spi_codec.encode_batch(b, bt.BIT_RATE_HZ)
    assert len(payload) >= b.duration_s(bt.BIT_RATE_HZ) * bt.BIT_RATE_HZ / 8  # padded to the batch's wire time
    miso = emu.on_spi(payload, spi_codec.BATCH_SELECT, 0.0)
    assert len(miso) == len(payload)
    words = [bt.decode_word(*miso[r]) for r in reads]
    el = cork[f"{TRIAL}__finger_1__electrodes"][0]
    assert words[1::2][0:38:2] == list(el)  # finger 1's E1..E19 in slots 0, 2, ..., 36
    assert words[0::2][1::2] == list(cork[f"{TRIAL}__finger_0__pac"][0])


def test_injected_faults_make_bad_words() -> None:
    emu = replay_emulator(parity_fault_rate=0.5)
    bad = 0
    for i in range(200):
        w = sample(emu, 0x83, i * 1e-3)[0]
        bad += bt.decode_words(w).status[0] != bt.WordStatus.OK
    assert 60 < bad < 140
    emu = replay_emulator(silent_sensor=1, silent_after_s=0.05)
    assert sample(emu, 0x83, 0.0)[1] != b"\xff\xff"
    assert sample(emu, 0x83, 0.06)[1] == b"\xff\xff"
