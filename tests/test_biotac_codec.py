"""BioTac codec pinned by the byte vectors and tables of protocols/biotac.md."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.drivers.biotac import codec as bt


@pytest.mark.parametrize("value, wire", [(0, "0101"), (2048, "8001"), (2593, "a208"), (4095, "fef8")])
def test_word_vectors_from_the_sheet(value: int, wire: str) -> None:
    assert bt.encode_word(value).hex() == wire
    assert bt.decode_word(*bytes.fromhex(wire)) == value


def test_command_bytes_match_the_sheet() -> None:
    sheet = {bt.Channel.PAC: 0x80, bt.Channel.PDC: 0x83, bt.Channel.TAC: 0x85, bt.Channel.TDC: 0x86,
             bt.Channel.HAL: 0x9E, bt.Channel.STREAM: 0xA1}
    electrodes = "A2 A4 A7 A8 AB AD AE B0 B3 B5 B6 B9 BA BC BF C1 C2 C4 C7 C8 CB CD CE D0".split()
    for i, h in enumerate(electrodes):
        sheet[bt.electrode_channel(i)] = int(h, 16)
    for ch, cmd in sheet.items():
        assert bt.command_byte(ch) == cmd, ch.name
        assert bt.command_channel(cmd) == ch
        assert bin(cmd).count("1") % 2 == 1


def test_every_value_round_trips_with_odd_parity_bytes() -> None:
    values = np.arange(4096)
    raw = bt.encode_words(values)
    assert all(bin(b).count("1") % 2 == 1 for b in raw)
    d = bt.decode_words(raw)
    assert np.array_equal(d.values, values)
    assert not d.status.any()


def test_any_single_bit_flip_is_caught() -> None:
    raw = bytearray(bt.encode_words(np.arange(0, 4096, 7)))
    for bit in range(8):
        flipped = bytes(b ^ (1 << bit) for b in raw)
        d = bt.decode_words(flipped)
        assert (d.values == -1).all()
        assert (d.status != bt.WordStatus.OK).all()


def test_error_words_are_named_and_never_data() -> None:
    for word, name in bt.ERROR_WORDS.items():
        d = bt.decode_words(bt.error_word_bytes(word))
        assert d.values[0] == -1 and d.status[0] == bt.WordStatus.ERROR_WORD
        assert d.errors()[0][2] == name
    assert "insufficient sampling delay" in bt.error_word_name(0xA52D)
    assert "unrecognised" in bt.error_word_name(0xA501)
    assert bt.decode_words(b"\xa5\x79").status[0] == bt.WordStatus.PARITY  # 0xA5 + unknown code: corrupted
    with pytest.raises(ValueError, match="parity error"):
        bt.decode_word(0xA5, 0x45)


def test_idle_bus_is_silent_not_data() -> None:
    d = bt.decode_words(b"\x00\x00\xff\xff")
    assert list(d.status) == [bt.WordStatus.SILENT] * 2 and list(d.values) == [-1, -1]


def test_property_helpers() -> None:
    assert bt.property_command(bt.Property.SERIAL_NUMBER) == b"\x61\x15"
    assert bt.decode_property_text(b"BT1207A2J13B0041\x00junk") == "BT1207A2J13B0041"
    assert bt.decode_property_text(b"\xff\xff\xff") == ""
    assert bt.decode_property_u16(b"\x9c\x40") == 40000
    assert bt.serial_present("BT1207") and not bt.serial_present("") and not bt.serial_present("XX")
    assert bt.format_firmware("0211") == "2.11" and bt.format_flex("10") == "1.0"


def test_default_sequence_is_44_slots_at_100_frames() -> None:
    s = bt.sequence("default")
    assert len(s.channels) == 44 and s.frame_rate_hz == pytest.approx(100.0)
    assert len(s.slots(bt.Channel.PAC)) == 22
    assert s.commands[:4] == bytes((0xA2, 0x80, 0xA4, 0x80)) and s.commands[-6:] == bytes((0x83, 0x80, 0x85, 0x80,
                                                                                           0x86, 0x80))
    for i in range(19):
        assert len(s.slots(bt.electrode_channel(i))) == 1
    assert len(bt.sequence("sp_default").channels) == 54
    with pytest.raises(bt.ConfigError, match="default"):
        bt.sequence("nope")


def test_unit_conversion() -> None:
    assert bt.pac_pa(2048) == 0.0 and bt.pac_pa(4095) == pytest.approx(757.4, abs=0.1)
    assert bt.pdc_pa(100) == pytest.approx(3650.0)
    assert bt.electrode_ohm(3000) == pytest.approx((4095 / 3000 - 1) * 1e4)
    assert np.isnan(bt.pdc_pa(-1)) and np.isnan(bt.electrode_ohm(np.array([-1]))[0])
    for conv, inv, x in ((bt.pdc_pa, bt.pdc_counts, 1234), (bt.pac_pa, bt.pac_counts, 17),
                         (bt.tdc_c, bt.tdc_counts, 1900), (bt.tac_c_s, bt.tac_counts, 2100),
                         (bt.electrode_ohm, bt.electrode_counts, 3300)):
        assert int(inv(conv(x))) == x
    # cooling core (negative dT/dt) reads above mid-scale, as the Penn recordings show on metal
    assert int(bt.tac_counts(-0.01)) > bt.TAC_MID


def test_electrode_geometry() -> None:
    pos = bt.electrode_positions_m()
    assert pos.shape == (19, 3)
    assert np.all(np.abs(pos) < 0.02)
