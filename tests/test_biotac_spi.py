"""drivers/spi.py and spi_codec: batches (the Cheetah queue model), their link encoding, backend selection."""

from __future__ import annotations

import pytest

from touchstack.drivers.errors import ConfigError, MissingDependencyError
from touchstack.drivers.spi import SpidevTransport, open_spi
from touchstack.drivers.spi_codec import SpiBatch, decode_batch, encode_batch


def slot_batch() -> SpiBatch:
    b = SpiBatch()
    b.select(0x03)
    b.shift(b"\x83\x00")
    b.select(0)
    b.delay_ns(50_000)
    b.select(0x01)
    r1 = b.shift(b"\x00\x00")
    b.select(0x02)
    r2 = b.shift(b"\x00\x00")
    b.select(0)
    assert (r1, r2) == (slice(2, 4), slice(4, 6))
    return b


def test_batch_timeline() -> None:
    b = slot_batch()
    segs = b.segments(4_400_000)
    assert [(s.select, s.mosi, s.offset) for s in segs] == [(3, b"\x83\x00", 0), (1, b"\0\0", 2), (2, b"\0\0", 4)]
    byte_s = 8 / 4_400_000
    assert segs[0].start_s == pytest.approx(byte_s)  # one byte time for the chip-select change
    assert segs[1].start_s == pytest.approx(segs[0].start_s + 2 * byte_s + byte_s + 50e-6 + byte_s)
    assert b.duration_s(4_400_000) == pytest.approx(segs[2].start_s + 2 * byte_s + byte_s)
    assert len(b) == 6


def test_link_encoding_round_trips_and_pads_to_wire_time() -> None:
    b = slot_batch()
    payload = encode_batch(b, 4_400_000)
    assert len(payload) * 8 / 4_400_000 >= b.duration_s(4_400_000)
    back = decode_batch(payload)
    assert back.ops == b.ops
    with pytest.raises(ValueError, match="magic"):
        decode_batch(b"XX\x00")
    with pytest.raises(ValueError, match="past the payload"):
        decode_batch(b"CB\x02\x00\x09ab")
    with pytest.raises(ValueError, match="more than one transaction"):
        big = SpiBatch()
        big.shift(bytes(70_000))
        encode_batch(big, 4_400_000)


def test_frozen_batch_cannot_change() -> None:
    b = slot_batch().freeze()
    with pytest.raises(ValueError, match="frozen"):
        b.shift(b"\0")


def test_backends_name_what_is_missing() -> None:
    with pytest.raises(MissingDependencyError, match="Cheetah Software API") as e:
        open_spi("cheetah:0", bit_rate_hz=4_400_000)
    assert e.value.package == "cheetah_py" and "pip install" not in str(e.value)
    try:
        import spidev  # noqa: F401
    except ImportError:
        with pytest.raises(MissingDependencyError, match="pip install spidev"):
            SpidevTransport("spidev:0", 4_400_000)
    with pytest.raises(ConfigError, match="spidev:BUS"):
        SpidevTransport("spidev:x.y", 4_400_000)
    with pytest.raises(ConfigError, match="not an SPI port"):
        open_spi("/dev/ttyUSB0", bit_rate_hz=1_000_000)
