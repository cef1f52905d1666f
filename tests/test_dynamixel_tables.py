"""Control tables as data: the e-Manual facts the driver and emulator rely on."""

from __future__ import annotations

import pytest

from touchstack.drivers.dynamixel.tables import all_tables, load_table, table_for, table_for_model
from touchstack.drivers.errors import ConfigError


def test_models_and_numbers() -> None:
    assert table_for(1, 29) is load_table("mx28-p1")
    assert table_for(2, 30) is load_table("mx28-p2")
    assert table_for(2, 1020) is load_table("xm430-w350")
    assert table_for(2, 29) is None
    assert table_for_model("MX-28", 2).key == "mx28-p2"
    with pytest.raises(ConfigError, match="no control table"):
        table_for_model("AX-12", 1)


def test_sheet_addresses() -> None:
    p1, p2 = load_table("mx28-p1"), load_table("mx28-p2")
    for name, addr, size in [("torque_enable", 24, 1), ("goal_position", 30, 2), ("moving_speed", 32, 2),
                             ("torque_limit", 34, 2), ("present_position", 36, 2), ("present_speed", 38, 2),
                             ("present_load", 40, 2), ("present_voltage", 42, 1), ("present_temperature", 43, 1),
                             ("moving", 46, 1), ("max_torque", 14, 2), ("baud_rate", 4, 1)]:
        assert (p1.item(name).address, p1.item(name).size) == (addr, size), name
    for name, addr, size in [("torque_enable", 64, 1), ("goal_position", 116, 4), ("profile_velocity", 112, 4),
                             ("goal_velocity", 104, 4), ("goal_pwm", 100, 2), ("present_position", 132, 4),
                             ("present_velocity", 128, 4), ("present_load", 126, 2), ("present_input_voltage", 144, 2),
                             ("present_temperature", 146, 1), ("moving", 122, 1), ("moving_status", 123, 1),
                             ("realtime_tick", 120, 2), ("hardware_error_status", 70, 1), ("pwm_limit", 36, 2),
                             ("operating_mode", 11, 1), ("max_position_limit", 48, 4), ("min_position_limit", 52, 4)]:
        assert (p2.item(name).address, p2.item(name).size) == (addr, size), name


def test_items_do_not_overlap_and_areas_match_eeprom_end() -> None:
    for t in all_tables():
        spans = sorted((it.address, it.address + it.size, it.name) for it in t.items.values())
        for (a0, a1, n0), (b0, _, n1) in zip(spans, spans[1:]):
            assert a1 <= b0, f"{t.key}: {n0} overlaps {n1}"
        for it in t.items.values():
            assert (it.address < t.eeprom_end) == (it.area == "EEPROM"), f"{t.key}: {it.name}"
        mem = t.initial_memory()
        assert int.from_bytes(mem[0:2], "little") == t.model_number


def test_units_and_encodings() -> None:
    p1, p2 = load_table("mx28-p1"), load_table("mx28-p2")
    assert p1.item("present_load").decode(0x400 | 512) == -512  # bit 10 = CW
    assert p1.item("present_load").encode(-512) == 0x400 | 512
    assert p2.item("present_load").decode(0xFC18) == -1000
    assert p2.item("present_velocity").to_si(1) == pytest.approx(0.229 * 2 * 3.141592653589793 / 60)
    assert p1.item("moving_speed").to_si(1) == pytest.approx(0.114 * 2 * 3.141592653589793 / 60)
    assert p2.position_scale_rad * 4096 == pytest.approx(2 * 3.141592653589793)


def test_baud_rates() -> None:
    p1, p2 = load_table("mx28-p1"), load_table("mx28-p2")
    assert p1.baud_bps(1) == 1_000_000 and p1.baud_bps(34) == 57143 and p1.baud_value(57600) == 34
    assert p2.baud_bps(1) == 57600 and p2.baud_bps(3) == 1_000_000 and p2.baud_value(1_000_000) == 3


def test_dependent_bounds() -> None:
    p2 = load_table("mx28-p2")
    vals = {"min_position_limit": 1000, "max_position_limit": 3000, "pwm_limit": 500, "operating_mode": 3}
    assert p2.bounds("goal_position", vals) == (1000, 3000)
    assert p2.bounds("goal_pwm", vals) == (-500, 500)
    assert p2.bounds("goal_position", {**vals, "operating_mode": 4}) == (-1048575, 1048575)
