"""LTC2499 codec and HSC transfer function, pinned by shared/protocols/ltc2499_hsc.md."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from touchstack.drivers.errors import ConfigError
from touchstack.drivers.ltc2499 import codec as c


def test_sheet_select_and_config_bytes() -> None:
    assert [c.select_single(i) for i in (0, 1, 2)] == [0xB0, 0xB8, 0xB1]
    assert c.select_differential(0, 1) == 0xA0 and c.select_differential(1, 0) == 0xA8
    assert c.config_byte() == 0x80 and c.config_byte(2) == 0x88 and c.config_byte(temperature=True) == 0xC0
    with pytest.raises(ConfigError):
        c.config_byte(2, c.Rejection.HZ_50)


def test_sheet_addresses() -> None:
    assert c.ADDRESSES["FFF"] == 0x45 == c.DEFAULT_ADDRESS
    assert c.ADDRESSES["LHH"] == 0x34  # the datasheet's, not the board library's 0x28
    assert c.ADDRESSES["LLL"] == 0x14 and c.ADDRESSES["HHH"] == 0x76
    assert len(set(c.ADDRESSES.values())) == 27


def test_sheet_word_vectors() -> None:
    vref = 4.096
    for volts, word in [(0.0, 0x80000000), (1.0, 0x9F400000), (-1.0, 0x60C00000), (-2.048, 0x40000000)]:
        assert c.encode_word(volts, vref) == word.to_bytes(4, "big")
        v, _, flag = c.decode_word(word.to_bytes(4, "big"), vref)
        assert v == pytest.approx(volts, abs=1e-9) and flag == ""
    assert c.encode_word(2.048, vref) == (0xC0000000).to_bytes(4, "big")
    assert c.decode_word((0xC0000000).to_bytes(4, "big"), vref)[2] == "over"
    assert c.encode_word(-2.1, vref) == (0x3FFFFFFF).to_bytes(4, "big")
    assert c.decode_word((0x3FFFFFFF).to_bytes(4, "big"), vref)[2] == "under"


@given(st.floats(-2.047, 2.047))
def test_word_round_trip_within_a_sub_lsb(volts: float) -> None:
    v, _, flag = c.decode_word(c.encode_word(volts, 4.096), 4.096)
    assert flag == "" and abs(v - volts) <= 2.048 / 2**24  # the 24-bit LSB (sub-LSBs dropped by decode)


@given(st.integers(0, 15), st.sampled_from([1, 2]))
def test_parse_write_inverts_select(channel: int, speed: int) -> None:
    sel = c.parse_write(bytes((c.select_single(channel), c.config_byte(speed))))
    assert (sel.channel, sel.differential, sel.speed, sel.temperature) == (channel, False, speed, False)
    d = c.parse_write(bytes((c.select_differential(channel, channel ^ 1),)))
    assert d.differential and d.channel == channel and d.speed is None


def test_conversion_times() -> None:
    assert c.CONVERSION_S[(1, c.Rejection.HZ_50_60)][1] == pytest.approx(0.1469)
    assert c.CONVERSION_S[(2, c.Rejection.HZ_50_60)][1] == pytest.approx(0.0736)


def test_hsc_transfer_function() -> None:
    s = c.load_sensor("HSCDRRN160MDAA5")
    assert s.volts(-16000) == pytest.approx(0.5) and s.volts(0) == pytest.approx(2.5)
    assert s.volts(16000) == pytest.approx(4.5)
    assert s.pressure_pa(s.volts(1234.5)) == pytest.approx(1234.5)
    # through the board's ×0.4 divider the sensor's range fits the ADC's ±2.048 V
    d = c.board_defaults()["divider"]
    assert s.volts(16000) * d < 2.048 and s.volts(-16000) * d > 0
    with pytest.raises(ConfigError):
        c.load_sensor("HSCXXX")


def test_temperature_formula_round_trips() -> None:
    code = c.temperature_code(300.0, 4.096)
    assert c.temperature_k(code, 4.096) == pytest.approx(300.0, abs=0.01)
