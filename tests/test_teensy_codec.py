"""TSG/1 codec, pinned by the vectors written in docs/teensy-protocol.md §5 (read from the doc itself)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import given, strategies as st

from touchstack.drivers.teensy import codec as c

DOC = Path(__file__).resolve().parents[1] / "docs" / "teensy-protocol.md"


def _vectors() -> tuple[list[str], list[tuple[int, bytes]]]:
    text = DOC.read_text()
    block = re.search(r"<!-- vectors:begin -->(.*?)<!-- vectors:end -->", text, re.S)
    assert block, "docs/teensy-protocol.md lost its vectors block"
    lines, cans = [], []
    for row in block.group(1).splitlines():
        if row.startswith("line: "):
            lines.append(row[6:])
        elif row.startswith("can: "):
            f = row[5:].split()
            cans.append((int(f[0], 16), bytes(int(x, 16) for x in f[1:])))
    return lines, cans


LINES, CANS = _vectors()


def test_crc_check_value() -> None:
    assert c.crc16(b"123456789") == 0x29B1  # CRC-16/CCITT-FALSE catalogue check value
    assert "29B1" in DOC.read_text()


def test_the_doc_has_all_vectors() -> None:
    assert len(LINES) == 9 and len(CANS) == 10


@pytest.mark.parametrize("wire", LINES)
def test_line_vectors_round_trip(wire: str) -> None:
    line = c.unseal(wire.encode() + b"\r\n")
    assert line.has_crc
    assert c.seal(line.body) == wire.encode() + b"\r\n"


def test_line_vectors_mean_what_the_doc_says() -> None:
    cmds = [c.parse_command(c.unseal(w.encode()).body) for w in LINES[:5]]
    assert cmds[0] == c.Command("VER")
    assert cmds[1] == c.Command("OPEN", req_id=12)
    assert cmds[2] == c.Command("CLOSE", ("5",))
    assert cmds[3].kw() == {"force": "3", "dmax": "4"}
    assert cmds[4] == c.Command("STREAM", ("200",))
    ver = c.parse_device_line(LINES[5].encode())
    assert isinstance(ver, c.Reply) and ver.fields()["protocol"] == "TSG/1.0"
    err = c.parse_device_line(LINES[6].encode())
    assert isinstance(err, c.ErrorReply)
    assert (err.req_id, err.code, err.code_name, err.command) == (12, 7, "FORCE_LIMIT", "CLOSE")
    f = c.parse_device_line(LINES[7].encode())
    assert f == c.Sample(4711, 12345678, 61250, -15000, 312, 4020, 0x0B,
                         (0, 120, 560, 1830, 1790, 610, 40, 0, 95, 610, 1720, 1880, 530, 30))
    ev = c.parse_device_line(LINES[8].encode())
    assert isinstance(ev, c.Event) and ev.words == ("DONE",) and ev.get("result") == "ACQUIRED"
    assert ev.get("force_n") == "4.012"


def test_can_vectors() -> None:
    sample = c.parse_device_line(LINES[7].encode())
    assert isinstance(sample, c.Sample)
    parts = [(c.can_id(fn, 1), p) for fn, p in c.sample_to_can(sample)]
    assert parts == CANS[:7]
    asm = c.CanFrameAssembler()
    out = [asm.feed(c.split_can_id(i)[0], p) for i, p in CANS[:7]]  # type: ignore[index]
    got = out[-1]
    assert got is not None and got.taxels_mn == sample.taxels_mn and got.seq == 4711 & 0xFF
    assert got.velocity_um_s == -15000 and got.position_um == 61250 and got.t_us == 12345678
    cmd_id, cmd = CANS[7]
    assert cmd_id == 0x101 and c.CanCommand.unpack(cmd) == c.CanCommand(0x03, 9, 5000)
    assert c.can_to_command(c.CanCommand.unpack(cmd)) == c.Command("CLOSE", ("5",))
    assert c.command_to_can(c.Command("CLOSE", ("5",)), 9) == [c.CanCommand(0x03, 9, 5000)]
    rep = c.CanReply.unpack(CANS[8][1])
    assert CANS[8][0] == 0x111 and rep.value >> 24 == 1 and rep.code == 0
    ev = c.can_event_to_event(c.CanEvent.unpack(CANS[9][1]))
    assert ev.get("result") == "ACQUIRED" and ev.get("force_n") == "4.012" and ev.get("contact_mm") == "62.4"


def test_a_missing_can_part_drops_the_frame() -> None:
    asm = c.CanFrameAssembler()
    for i, p in CANS[:7]:
        if i != 0x161:
            assert asm.feed(c.split_can_id(i)[0], p) is None  # type: ignore[index]
    assert asm.incomplete == 1


@pytest.mark.parametrize("bad", [
    b"VER*A87D\r\n",  # one bit off in the CRC
    b"VES*A87C\r\n",  # one bit off in the body
    b"VER*A87\r\n",
    b"VER*A87CX\r\n",
    b"V\x00ER\r\n",
])
def test_corruption_is_caught(bad: bytes) -> None:
    with pytest.raises(c.CodecError) as e:
        c.unseal(bad)
    assert e.value.code == c.ErrorCode.CHECKSUM


@given(st.integers(0, 99), st.integers(0, 7))
def test_every_single_bit_flip_in_a_frame_is_caught(pos: int, bit: int) -> None:
    wire = bytearray(LINES[7].encode())
    pos %= len(wire)
    wire[pos] ^= 1 << bit
    with pytest.raises(c.CodecError):
        got = c.parse_device_line(bytes(wire))
        # a flip that turns '*' into another char leaves a line without a (valid) checksum; never a wrong frame
        assert got == c.parse_device_line(LINES[7].encode())


def test_device_lines_without_crc_are_refused() -> None:
    with pytest.raises(c.CodecError):
        c.parse_device_line(b"OK VER\r\n")


def test_unwrap() -> None:
    assert c.unwrap(65535, 65535, 0, 65536) == 65536
    assert c.unwrap(10, 10, 5, 65536) == 5
    assert c.unwrap(2**32 - 10, 2**32 - 10, 20, 2**32) == 2**32 + 20


def test_every_command_has_a_can_form_that_maps_back() -> None:
    cases = [c.Command("OPEN", ("20",)), c.Command("POS", ("42.5", "10")), c.Command("VEL", ("-5",)),
             c.Command("FORCE", ("3",)), c.Command("STOP"), c.Command("FLIM", ("12",)), c.Command("FLIM"),
             c.Command("STREAM", ("200",)), c.Command("TARE"), c.Command("CAL", ("3", "5.5")),
             c.Command("CAL", ("REF", "3", "1")), c.Command("CAL", ("RESET",)), c.Command("HOME"),
             c.Command("CRC", ("REQUIRE",)), c.Command("STATUS"), c.Command("GET"), c.Command("VER")]
    for cmd in cases:
        (cc,) = c.command_to_can(cmd, 1)
        back = c.can_to_command(c.CanCommand.unpack(cc.pack()))
        assert back.name == cmd.name
        assert [float(a) if a[0].isdigit() or a[0] == "-" else a for a in back.args] == \
               [float(a) if a[0].isdigit() or a[0] == "-" else a for a in cmd.args], cmd
    test = c.command_to_can(c.Command("TEST", kwargs=(("force", "3"), ("dmax", "4"))), 2)
    assert [t.op for t in test] == [c.OP_SET, c.OP_SET, 0x10]
    assert c.can_to_command(test[0]) == c.Command("TEST", ("SET",), (("force", "3"),))
