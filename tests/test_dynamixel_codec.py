"""Dynamixel codec: the protocol sheet's byte vectors, e-Manual examples, the official SDK's own packet builder as an
independent implementation, and round trips."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from touchstack.drivers.dynamixel import codec as c
from touchstack.drivers.errors import ProtocolError


def h(s: str) -> bytes:
    return bytes.fromhex(s)


# --- vectors from shared/protocols/dynamixel.md ----------------------------------------------------------------

def test_crc16_check_value() -> None:
    assert c.crc16(b"123456789") == 0xFEE8


def test_sheet_ping_vectors() -> None:
    assert c.encode_instruction(2, 1, c.Inst.PING) == h("FF FF FD 00 01 03 00 01 19 4E")
    assert c.encode_instruction(2, c.BROADCAST_ID, c.Inst.PING) == h("FF FF FD 00 FE 03 00 01 31 42")
    assert c.encode_instruction(1, 1, c.Inst.PING) == h("FF FF 01 02 01 FB")
    assert c.encode_status(1, 1, 0) == h("FF FF 01 02 00 FC")


# --- examples of the ROBOTIS e-Manual (protocol pages) -----------------------------------------------------------

def test_emanual_protocol2_examples() -> None:
    # read Present Position (132, 4 bytes) of id 1, and its status with value 166
    assert c.encode_instruction(2, 1, c.Inst.READ, c.read_params(2, 132, 4)) == \
        h("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")
    assert c.encode_status(2, 1, 0, c.int_to_bytes(166, 4)) == h("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")
    # write Goal Position 512 to id 1
    assert c.encode_instruction(2, 1, c.Inst.WRITE, c.write_params(2, 116, c.int_to_bytes(512, 4))) == \
        h("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")
    # sync read Present Position of ids 1 and 2
    assert c.encode_instruction(2, 0xFE, c.Inst.SYNC_READ, c.sync_read_params(132, 4, [1, 2])) == \
        h("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")


def test_emanual_protocol1_examples() -> None:
    # read Present Temperature (43, 1 byte) of id 1
    assert c.encode_instruction(1, 1, c.Inst.READ, c.read_params(1, 43, 1)) == h("FF FF 01 04 02 2B 01 CC")
    # sync write goal position + speed (30, 4 bytes) to ids 0 and 1
    p = c.sync_write_params(1, 30, 4, {0: h("10 00 50 01"), 1: h("20 02 60 03")})
    assert c.encode_instruction(1, 0xFE, c.Inst.SYNC_WRITE, p) == \
        h("FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67")


# --- byte stuffing -------------------------------------------------------------------------------------------------

def test_stuffing_inserts_fd_and_len_counts_it() -> None:
    # writing FF FF FD 01 at address 116: the data contains the header pattern
    pkt = c.encode_instruction(2, 1, c.Inst.WRITE, c.write_params(2, 116, h("FF FF FD 01")))
    assert h("FF FF FD FD 01") in pkt[7:]
    assert pkt[5] | (pkt[6] << 8) == len(pkt) - 7 == 1 + 2 + 5 + 2
    dec = c.StreamDecoder(2, status=False)
    (p,) = dec.feed(pkt)
    assert isinstance(p, c.Packet) and p.params == c.write_params(2, 116, h("FF FF FD 01"))


def test_unstuff_keeps_lone_fd() -> None:
    assert c.unstuff(b"", h("FF FF FD FD 00 FD 12")) == h("FF FF FD 00 FD 12")
    assert c.stuff(b"", h("FF FF FD 00 FD 12")) == h("FF FF FD FD 00 FD 12")


# --- the official SDK builds the same bytes -------------------------------------------------------------------------

class _CapturePort:
    """Enough of the SDK's PortHandler for its Tx-only calls: records what it would put on the wire."""

    def __init__(self) -> None:
        self.is_using = False
        self.sent: list[bytes] = []

    def clearPort(self) -> None:  # noqa: N802 (the SDK's names)
        pass

    def writePort(self, packet: Any) -> int:  # noqa: N802
        self.sent.append(bytes(packet))
        return len(packet)

    def setPacketTimeout(self, n: Any) -> None:  # noqa: N802
        pass

    def getBaudRate(self) -> int:  # noqa: N802
        return 57600


@settings(max_examples=150, deadline=None)
@given(sid=st.integers(0, 252), addr=st.integers(0, 0xFFFF), data=st.binary(min_size=1, max_size=12))
def test_protocol2_write_matches_sdk(sid: int, addr: int, data: bytes) -> None:
    from dynamixel_sdk import PacketHandler

    ours = c.encode_instruction(2, sid, c.Inst.WRITE, c.write_params(2, addr, data))
    if len(ours) != len(data) + 12:
        return  # needs stuffing: the SDK 4.1.0 does not stuff (see test_sdk_sends_unstuffed_and_servo_side_copes)
    port = _CapturePort()
    PacketHandler(2.0).writeTxOnly(port, sid, addr, len(data), list(data))
    assert port.sent[0] == c.encode_instruction(2, sid, c.Inst.WRITE, c.write_params(2, addr, data))


@settings(max_examples=100, deadline=None)
@given(sid=st.integers(0, 252), addr=st.integers(0, 255), data=st.binary(min_size=1, max_size=12))
def test_protocol1_write_matches_sdk(sid: int, addr: int, data: bytes) -> None:
    from dynamixel_sdk import PacketHandler

    port = _CapturePort()
    PacketHandler(1.0).writeTxOnly(port, sid, addr, len(data), list(data))
    assert port.sent[0] == c.encode_instruction(1, sid, c.Inst.WRITE, c.write_params(1, addr, data))


def test_sync_and_bulk_match_sdk() -> None:
    from dynamixel_sdk import PacketHandler

    ph, port = PacketHandler(2.0), _CapturePort()
    ph.syncReadTx(port, 132, 4, [1, 2, 3], 3, False)
    assert port.sent[-1] == c.encode_instruction(2, 0xFE, c.Inst.SYNC_READ, c.sync_read_params(132, 4, [1, 2, 3]))
    port.is_using = False
    ph.syncReadTx(port, 132, 4, [1, 2, 3], 3, True)
    assert port.sent[-1] == c.encode_instruction(2, 0xFE, c.Inst.FAST_SYNC_READ,
                                                 c.sync_read_params(132, 4, [1, 2, 3]))
    bulk = c.bulk_read_params(2, [(1, 132, 4), (2, 126, 2)])
    port.is_using = False
    ph.bulkReadTx(port, list(bulk), len(bulk), False)
    assert port.sent[-1] == c.encode_instruction(2, 0xFE, c.Inst.BULK_READ, bulk)
    bw = c.bulk_write_params([(1, 116, c.int_to_bytes(2048, 4)), (3, 64, b"\x01")])
    port.is_using = False
    ph.bulkWriteTxOnly(port, list(bw), len(bw))
    assert port.sent[-1] == c.encode_instruction(2, 0xFE, c.Inst.BULK_WRITE, bw)
    port.is_using = False
    ph.syncWriteTxOnly(port, 116, 4, [1, 0, 8, 0, 0, 2, 0xFF, 0x0F, 0x00, 0x00], 10)
    sw = c.sync_write_params(2, 116, 4, {1: h("00 08 00 00"), 2: h("FF 0F 00 00")})
    assert port.sent[-1] == c.encode_instruction(2, 0xFE, c.Inst.SYNC_WRITE, sw)

    ph1, port1 = PacketHandler(1.0), _CapturePort()
    b1 = c.bulk_read_params(1, [(1, 36, 2), (2, 40, 2)])
    ph1.bulkReadTx(port1, list(b1[1:]), len(b1) - 1)
    assert port1.sent[-1] == c.encode_instruction(1, 0xFE, c.Inst.BULK_READ, b1)


def test_reboot_clear_factory_reset_match_sdk() -> None:
    from dynamixel_sdk import PacketHandler

    class _Answering(_CapturePort):
        def readPort(self, n: int) -> list[int]:  # noqa: N802
            return []

        def isPacketTimeout(self) -> bool:  # noqa: N802
            return True

        def setPacketTimeoutMillis(self, n: Any) -> None:  # noqa: N802
            pass

    ph, port = PacketHandler(2.0), _Answering()
    ph.reboot(port, 5)
    assert port.sent[-1] == c.encode_instruction(2, 5, c.Inst.REBOOT)
    ph.clearMultiTurn(port, 5)
    assert port.sent[-1] == c.encode_instruction(2, 5, c.Inst.CLEAR, c.CLEAR_MULTI_TURN)
    ph.factoryReset(port, 5, c.RESET_EXCEPT_ID)
    assert port.sent[-1] == c.encode_instruction(2, 5, c.Inst.FACTORY_RESET, bytes((c.RESET_EXCEPT_ID,)))
    ph.action(port, 5)
    assert port.sent[-1] == c.encode_instruction(2, 5, c.Inst.ACTION)
    ph.regWriteTxOnly(port, 5, 116, 4, [0, 4, 0, 0])
    assert port.sent[-1] == c.encode_instruction(2, 5, c.Inst.REG_WRITE, c.write_params(2, 116, h("00 04 00 00")))


def test_sdk_sends_unstuffed_and_servo_side_copes() -> None:
    """SDK 4.1.0's txPacket drops addStuffing's result, so it sends FF FF FD inside the body as is. A servo unstuffs only
    FF FF FD FD, so a pattern followed by anything but FD arrives intact either way; we stuff as the protocol says."""
    from dynamixel_sdk import PacketHandler

    data = h("FF FF FD FF")  # e.g. Homing Offset -131073
    port = _CapturePort()
    PacketHandler(2.0).writeTxOnly(port, 1, 20, 4, list(data))
    ours = c.encode_instruction(2, 1, c.Inst.WRITE, c.write_params(2, 20, data))
    assert len(ours) == len(port.sent[0]) + 1
    for pkt in (port.sent[0], ours):
        (p,) = c.StreamDecoder(2, status=False).feed(pkt)
        assert isinstance(p, c.Packet) and c.parse_write(2, p.params) == (20, data)


def test_protocol1_refuses_protocol2_only_instructions() -> None:
    with pytest.raises(ProtocolError, match="Protocol 1.0"):
        c.encode_instruction(1, 1, c.Inst.REBOOT)
    with pytest.raises(ProtocolError):
        c.encode_instruction(1, 254 - 0 + 1, c.Inst.PING)  # 255 is no id


# --- decoder: round trips, resync, bad checks ------------------------------------------------------------------------

@settings(max_examples=200, deadline=None)
@given(proto=st.sampled_from([1, 2]), sid=st.integers(0, 252), err=st.integers(0, 0x7F),
       params=st.binary(max_size=40), garbage=st.binary(max_size=20), split=st.integers(1, 7))
def test_status_round_trip_through_garbage_and_fragmentation(proto: int, sid: int, err: int, params: bytes,
                                                           garbage: bytes, split: int) -> None:
    pkt = c.encode_status(proto, sid, err, params)
    stream = garbage + pkt + pkt
    dec = c.StreamDecoder(proto, status=True)
    items: list[c.Packet | c.BadPacket] = []
    for i in range(0, len(stream), split):
        items += dec.feed(stream[i:i + split])
    good = [i for i in items if isinstance(i, c.Packet)]
    # garbage may contain a false header that swallows part of the first copy, never the second
    assert good, items
    last = good[-1]
    assert (last.id, last.error, last.params) == (sid, err, params)
    assert dec.pending == 0 or dec.pending < len(pkt)


@settings(max_examples=200, deadline=None)
@given(sid=st.integers(0, 252), inst=st.sampled_from(list(c.Inst)), params=st.binary(max_size=60))
def test_protocol2_instruction_round_trip(sid: int, inst: c.Inst, params: bytes) -> None:
    if inst == c.Inst.STATUS:
        return
    pkt = c.encode_instruction(2, sid, inst, params)
    (p,) = c.StreamDecoder(2, status=False).feed(pkt)
    assert isinstance(p, c.Packet)
    assert (p.id, p.instruction, p.params, p.error) == (sid, inst, params, None)


def test_bad_checksum_is_reported_with_its_id_and_next_packet_decodes() -> None:
    good = c.encode_instruction(1, 3, c.Inst.PING)
    bad = bytearray(c.encode_instruction(1, 7, c.Inst.READ, c.read_params(1, 36, 2)))
    bad[-1] ^= 0x55
    dec = c.StreamDecoder(1, status=False)
    items = dec.feed(bytes(bad) + good)
    assert isinstance(items[0], c.BadPacket) and items[0].reason == "checksum" and items[0].id == 7
    assert isinstance(items[-1], c.Packet) and items[-1].id == 3
    assert dec.bad_checks == 1 and dec.packets == 1

    bad2 = bytearray(c.encode_status(2, 9, 0, b"\x01\x02"))
    bad2[9] ^= 0xFF
    items = c.StreamDecoder(2, status=True).feed(bytes(bad2) + c.encode_status(2, 4, 0))
    assert isinstance(items[0], c.BadPacket) and items[0].id == 9
    assert isinstance(items[-1], c.Packet) and items[-1].id == 4


def test_truncated_packet_waits_then_resyncs_on_next_header() -> None:
    dec = c.StreamDecoder(2, status=True)
    full = c.encode_status(2, 1, 0, b"\x10\x20")
    assert dec.feed(full[:6]) == []
    # the rest never comes; a new packet follows: the stale header makes one bad check, then the new one decodes
    items = dec.feed(c.encode_status(2, 2, 0, b"\x30"))
    assert any(isinstance(i, c.Packet) and i.id == 2 for i in items) or dec.pending > 0
    items += dec.feed(c.encode_status(2, 3, 0))
    assert any(isinstance(i, c.Packet) and i.id == 3 for i in items)


def test_params_parsers_invert_builders() -> None:
    assert c.parse_read(2, c.read_params(2, 132, 4)) == (132, 4)
    assert c.parse_read(1, c.read_params(1, 36, 2)) == (36, 2)
    assert c.parse_write(2, c.write_params(2, 116, b"\x01\x02")) == (116, b"\x01\x02")
    assert c.parse_sync_read(c.sync_read_params(132, 4, [1, 2, 3])) == (132, 4, [1, 2, 3])
    data = {1: b"\x01\x00", 2: b"\x02\x00"}
    assert c.parse_sync_write(1, c.sync_write_params(1, 30, 2, data)) == (30, 2, data)
    assert c.parse_sync_write(2, c.sync_write_params(2, 116, 2, data)) == (116, 2, data)
    entries = [(1, 36, 2), (3, 40, 2)]
    assert c.parse_bulk_read(1, c.bulk_read_params(1, entries)) == entries
    assert c.parse_bulk_read(2, c.bulk_read_params(2, entries)) == entries
    bw = [(1, 116, b"\x00\x08\x00\x00"), (2, 64, b"\x01")]
    assert c.parse_bulk_write(c.bulk_write_params(bw)) == bw
    with pytest.raises(ProtocolError):
        c.parse_sync_write(2, c.sync_write_params(2, 116, 2, data)[:-1])


def test_fast_status_round_trip_as_sdk_reads_it() -> None:
    entries = [(1, 0, c.int_to_bytes(100, 4)), (2, 0, c.int_to_bytes(200, 4)), (3, 0x80, c.int_to_bytes(300, 4))]
    pkt = c.encode_fast_status(entries)
    (p,) = c.StreamDecoder(2, status=True).feed(pkt)
    assert isinstance(p, c.Packet) and p.id == c.BROADCAST_ID
    assert c.parse_fast_status(p, [4, 4, 4]) == {1: (0, entries[0][2]), 2: (0, entries[1][2]), 3: (0x80, entries[2][2])}
    # the SDK slices (len + 4) * n bytes from the ERR slot on: our layout fills exactly that
    assert len(pkt) - 8 == (4 + 4) * 3


def test_error_texts() -> None:
    assert "checksum" in c.describe_error(1, c.Error1.CHECKSUM)
    assert "overload" in c.describe_error(1, c.Error1.OVERLOAD | c.Error1.OVERHEATING)
    assert "CRC" in c.describe_error(2, c.Error2.CRC)
    assert "alert" in c.describe_error(2, 0x80)
    assert c.is_command_error(2, 0x07) and not c.is_command_error(2, 0x80)
    assert c.is_command_error(1, c.Error1.RANGE) and not c.is_command_error(1, c.Error1.OVERLOAD)


def test_signed_values() -> None:
    assert c.int_to_bytes(-1, 4) == h("FF FF FF FF")
    assert c.bytes_to_int(h("FF FF FF FF"), signed=True) == -1
    assert c.bytes_to_int(h("18 FC"), signed=True) == -1000
