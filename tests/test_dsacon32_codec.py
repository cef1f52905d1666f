"""DSACON32m codec, pinned by every byte vector of shared/protocols/dsacon32.md and by property-based round trips."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from touchstack.drivers.dsacon32 import codec as c
from touchstack.drivers.errors import ProtocolError

H = bytes.fromhex


# --- the sheet's vectors ---------------------------------------------------------------------------------------

def test_crc_check_value_of_the_source_algorithm() -> None:
    assert c.crc16(b"123456789") == 0x6EB4


def test_crc_table_is_the_msb_first_ccitt_table() -> None:
    assert c.CRC_TABLE[:4] == (0x0000, 0x1021, 0x2042, 0x3063)
    assert c.CRC_TABLE[255] == 0x1EF0


SHEET_REQUESTS = [
    (c.query_controller_configuration(), "AA AA AA 01 00 00"),
    (c.query_matrix_configuration(0), "AA AA AA 0B 01 00 00 CB FB"),
    (c.query_matrix_configuration(1), "AA AA AA 0B 01 00 01 EA EB"),
    (c.configure_data_acquisition(0x01, 0), "AA AA AA 03 03 00 01 00 00 2F 6A"),
    (c.configure_data_acquisition(c.ACQ_ON | c.ACQ_RLE, 30), "AA AA AA 03 03 00 81 1E 00 2C 76"),
]


@pytest.mark.parametrize("req,wire", SHEET_REQUESTS, ids=[w for _, w in SHEET_REQUESTS])
def test_sheet_request_vectors_encode_and_decode(req: c.Request, wire: str) -> None:
    assert req.frame() == H(wire)
    out = c.PacketDecoder().feed(H(wire))
    assert out == [c.Packet(req.pid, req.payload)]
    # the device side unpacks the fields back
    fields = c.decode_request(out[0])  # type: ignore[arg-type]
    assert c.Request(req.pid, struct.pack(c.REQUEST_FORMATS[req.pid], *fields)) == req


def test_sheet_ack_vector() -> None:
    wire = H("AA AA AA 03 02 00 00 00 4B B9")
    assert c.encode_packet(c.PacketId.CONFIGURE_DATA_ACQUISITION, c.encode_error(c.ErrorCode.SUCCESS)) == wire
    (pkt,) = c.PacketDecoder().feed(wire)
    assert isinstance(pkt, c.Packet) and pkt.pid == 0x03 and c.decode_error(pkt.payload) == 0


def test_empty_payload_has_no_crc_and_crc_skips_the_preamble() -> None:
    assert c.encode_packet(0x0A) == H("AA AA AA 0A 00 00")
    wire = c.encode_packet(0x14, b"\x02")
    assert wire[-2:] == struct.pack("<H", c.crc16(wire[3:-2]))


def test_every_packet_id_of_the_sheet() -> None:
    assert {int(p) for p in c.PacketId} == {0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x0A, 0x0B, 0x0C, 0x0D, 0x0F,
                                              0x12, 0x13, 0x14}
    reqs = [c.read_matrix_mask(1, 2), c.read_descriptor_string(0, 0), c.loop(), c.query_controller_state(),
            c.set_properties_sample_rate(100), c.set_properties_control_vector(1, 0x1F),
            c.adjust_matrix_sensitivity(c.ADJ_PERSISTENT, 3, 0.25), c.get_sensitivity_adjustment_info(3),
            c.set_matrix_threshold(c.ADJ_ALL_MATRICES, 0, 4095), c.get_matrix_threshold(5),
            c.query_sensor_configuration()]
    for r in reqs:
        (pkt,) = c.PacketDecoder().feed(r.frame())
        assert isinstance(pkt, c.Packet)
        assert struct.pack(c.REQUEST_FORMATS[r.pid], *c.decode_request(pkt)) == r.payload
    assert c.decode_request(c.Packet(0x0F, reqs[6].payload)) == (0x80, 3, 0.25)
    with pytest.raises(ValueError):
        c.set_matrix_threshold(0, 0, 4096)
    with pytest.raises(ValueError):
        c.adjust_matrix_sensitivity(0, 0, 1.5)
    with pytest.raises(ProtocolError):
        c.decode_request(c.Packet(0x0B, b""))


def test_error_codes() -> None:
    assert len(c.ErrorCode) == 28 and c.ErrorCode.RANGE_ERROR == 27 and c.ErrorCode.CMD_UNKNOWN == 13
    assert c.error_name(11) == "E_CHECKSUM_ERROR"
    assert "unknown" in c.error_name(999)


# --- structs -------------------------------------------------------------------------------------------------------

def test_controller_info_layout() -> None:
    info = c.ControllerInfo(error=0, serial=0x12345678, hw_version=3, sw_version=288, status_flags=0x80,
                            feature_flags=0x70, senscon_type=1, active_interface=0, can_baudrate=1_000_000, can_id=0x42)
    b = info.encode()
    assert len(b) == 18
    assert b[2:6] == H("78 56 34 12") and b[6] == 3 and b[7:9] == H("20 01") and b[9] == 0x80 and b[10] == 0x70
    assert b[11] == 1 and b[12] == 0 and b[13:17] == struct.pack("<I", 1_000_000) and b[17] == 0x42
    assert c.ControllerInfo.decode(b) == info
    with pytest.raises(ProtocolError, match="expected 18"):
        c.ControllerInfo.decode(b + b"\x00")


def test_sensor_info_layout() -> None:
    info = c.SensorInfo(0, 6, 0x1234, 2, 0xCAFEBABE, 0x05)
    b = info.encode()
    assert len(b) == 12 and b[2:4] == H("06 00") and b[6] == 2 and b[7:11] == H("BE BA FE CA") and b[11] == 5
    assert c.SensorInfo.decode(b) == info


def test_matrix_info_layout() -> None:
    info = c.MatrixInfo(0, 3.4, 3.4, 6, 14, b"ABCDEF", b"\0\0", 7, (1.0, 2.0, 3.0), (0.5, 0.25, 0.125),
                        struct.pack("<I", 4095), 0x01)
    b = info.encode()
    assert len(b) == 52
    assert struct.unpack_from("<f", b, 2)[0] == pytest.approx(3.4)
    assert b[10:12] == H("06 00") and b[12:14] == H("0E 00") and b[14:20] == b"ABCDEF" and b[22] == 7
    assert struct.unpack_from("<fff", b, 23) == (1.0, 2.0, 3.0)
    assert struct.unpack_from("<fff", b, 35) == (0.5, 0.25, 0.125)
    assert struct.unpack_from("<I", b, 47)[0] == 4095 and b[51] == 1
    back = c.MatrixInfo.decode(b)
    assert back.cells == 84 and back.fullscale_value == 4095.0
    # the C++ client's float reading of fullscale is understood too
    as_float = c.MatrixInfo(fullscale_raw=struct.pack("<f", 4095.0))
    assert c.MatrixInfo.decode(as_float.encode()).fullscale_value == 4095.0


def test_sensitivity_threshold_mask_descriptor_replies() -> None:
    s = c.SensitivityInfo(0, c.SENS_USER_ADJUSTABLE, 0.75, 0.5)
    assert len(s.encode()) == 11 and c.SensitivityInfo.decode(s.encode()) == s and s.user_adjustable
    assert c.decode_threshold_reply(c.encode_threshold_reply(0, 1234)) == (0, 1234)
    mask = np.zeros((13, 6), bool)
    mask[0, 0] = mask[0, 1] = mask[12, 5] = True
    reply = c.encode_mask_reply(0, mask)
    assert len(reply) == 2 + 10 and reply[2] == 0b11  # LSB first, x fastest
    err, back = c.decode_mask_reply(reply, 6, 13)
    assert err == 0 and (back == mask).all()
    assert c.decode_descriptor_reply(b"\0\0DSA 9205\0junk") == (0, "DSA 9205")


# --- full frames ---------------------------------------------------------------------------------------------------

def test_full_frame_raw_layout() -> None:
    tex = np.array([1, 2, 4095, 0], np.uint16)
    p = c.encode_full_frame(0x01020304, tex, rle=False)
    assert p == H("04 03 02 01 00 01 00 02 00 FF 0F 00 00")
    f = c.decode_full_frame(p, 4)
    assert f.timestamp_ms == 0x01020304 and not f.rle and f.texels.tolist() == [1, 2, 4095, 0]


def test_full_frame_rle_layout() -> None:
    tex = np.array([0] * 20 + [7, 7, 4095], np.uint16)
    p = c.encode_full_frame(5, tex, rle=True)
    # 20 zeros → 15 + 5; then 2×7; then 1×4095
    assert p == H("05 00 00 00 01") + struct.pack("<4H", 0xF000, 0x5000, 0x2007, 0x1FFF)
    assert c.decode_full_frame(p, 23).texels.tolist() == tex.tolist()


def test_bad_full_frames_raise_protocol_errors() -> None:
    with pytest.raises(c.FrameFormatError, match="overflow"):
        c.decode_full_frame(H("00000000 01") + struct.pack("<H", 0xF000), 10)
    with pytest.raises(c.FrameFormatError, match="underflow"):
        c.decode_full_frame(H("00000000 01") + struct.pack("<H", 0x3000), 10)
    with pytest.raises(c.FrameFormatError, match="repeat 0"):
        c.decode_full_frame(H("00000000 01") + struct.pack("<2H", 0x0005, 0xA000), 10)
    with pytest.raises(c.FrameFormatError, match="need"):
        c.decode_full_frame(H("00000000 00") + bytes(18), 10)
    with pytest.raises(c.FrameFormatError, match="12 bit"):
        c.decode_full_frame(H("00000000 00") + struct.pack("<H", 0x1000), 1)
    with pytest.raises(c.FrameFormatError, match="header"):
        c.decode_full_frame(b"\0\0", 10)


texel_arrays = st.integers(1, 600).flatmap(
    lambda n: st.one_of(
        st.lists(st.integers(0, 4095), min_size=n, max_size=n),  # dense noise
        st.lists(st.sampled_from([0, 0, 0, 0, 17, 4095]), min_size=n, max_size=n),  # sparse, long runs
    ))


@settings(max_examples=300, deadline=None)
@given(texel_arrays, st.integers(0, 2**32 - 1), st.booleans())
def test_round_trip_random_matrices(values: list[int], ts: int, rle: bool) -> None:
    tex = np.array(values, np.uint16)
    payload = c.encode_full_frame(ts, tex, rle=rle)
    wire = c.encode_packet(c.PacketId.FULL_FRAME, payload)
    (pkt,) = c.PacketDecoder().feed(wire)
    assert isinstance(pkt, c.Packet)
    f = c.decode_full_frame(pkt.payload, tex.size)
    assert f.timestamp_ms == ts and f.rle == rle and np.array_equal(f.texels, tex)
    assert len(payload) <= c.full_frame_max_payload(tex.size)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 120), st.integers(0, 4095)), min_size=1, max_size=40))
def test_rle_unit_count_is_minimal(runs: list[tuple[int, int]]) -> None:
    tex = np.concatenate([np.full(n, v, np.uint16) for n, v in runs])
    units = len(c.rle_encode(tex)) // 2
    # merge adjacent equal runs, then each run needs ceil(n / 15) units
    merged: list[list[int]] = []
    for n, v in runs:
        if merged and merged[-1][1] == v:
            merged[-1][0] += n
        else:
            merged.append([n, v])
    assert units == sum(-(-n // 15) for n, _ in merged)


# --- the stream decoder: bad input is counted and skipped ----------------------------------------------------------

def _frames(n: int, cells: int = 40) -> list[bytes]:
    rng = np.random.default_rng(1)
    return [c.encode_packet(0, c.encode_full_frame(i, rng.integers(0, 4096, cells), rle=bool(i % 2)))
            for i in range(n)]


def _packets(out: list[c.Packet | c.Rejected]) -> list[c.Packet]:
    return [p for p in out if isinstance(p, c.Packet)]


def test_decoder_handles_byte_by_byte_and_garbage() -> None:
    frames = _frames(5)
    stream = b"\x1b[5n" * 3 + frames[0] + b"\x00\xaa\x13" + b"".join(frames[1:])
    dec = c.PacketDecoder()
    out: list[c.Packet | c.Rejected] = []
    for b in stream:
        out += dec.feed(bytes([b]))
    assert [c.decode_full_frame(p.payload, 40).timestamp_ms for p in _packets(out)] == [0, 1, 2, 3, 4]
    assert {r.kind for r in out if isinstance(r, c.Rejected)} == {"garbage"}


def test_decoder_wrong_crc_costs_only_that_frame() -> None:
    frames = _frames(6)
    bad = bytearray(frames[2])
    bad[20] ^= 0x40
    out = c.PacketDecoder().feed(b"".join(frames[:2]) + bytes(bad) + b"".join(frames[3:]))
    got = [c.decode_full_frame(p.payload, 40).timestamp_ms for p in _packets(out)]
    assert got == [0, 1, 3, 4, 5]
    assert any(r.kind == "crc" for r in out if isinstance(r, c.Rejected))


def test_decoder_truncated_frame_costs_only_that_frame() -> None:
    frames = _frames(4)
    out = c.PacketDecoder().feed(frames[0] + frames[1][:30] + frames[2] + frames[3])
    assert [c.decode_full_frame(p.payload, 40).timestamp_ms for p in _packets(out)] == [0, 2, 3]


def test_decoder_a_corrupted_id_and_size_do_not_hold_frames_back() -> None:
    """Found by the property test below: id byte → 0x15 (no such response) and size high byte → 4 made the decoder
    wait for ~1 KiB before it could see the CRC fail, so the frames behind it stayed pending."""
    frames = _frames(10)
    stream = bytearray(b"".join(frames))
    stream[3], stream[5] = 0x15, 4
    out = c.PacketDecoder(size_limits=c.response_size_limits(40)).feed(bytes(stream))
    assert [c.decode_full_frame(p.payload, 40).timestamp_ms for p in _packets(out)] == list(range(1, 10))


def test_decoder_unknown_id_and_implausible_size() -> None:
    frames = _frames(3)
    unknown = c.encode_packet(0x42, b"hello")
    huge = H("AA AA AA 00 FF FF")  # a corrupted size field
    dec = c.PacketDecoder(size_limits=c.response_size_limits(40))
    out = dec.feed(frames[0] + unknown + huge + frames[1] + frames[2])
    assert [c.decode_full_frame(p.payload, 40).timestamp_ms for p in _packets(out)] == [0, 1, 2]
    kinds = [r.kind for r in out if isinstance(r, c.Rejected)]
    assert "unknown_id" in kinds and "size" in kinds
    assert dec.pending == 0


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=8), st.binary(max_size=40))
def test_decoder_never_crashes_and_recovers(flips: list[tuple[int, int]], junk: bytes) -> None:
    frames = _frames(8)
    stream = bytearray(junk + b"".join(frames))
    for pos, val in flips:
        stream[pos % len(stream)] = val
    # a corrupted size field holds the decoder until that many bytes have come (then its CRC fails and it resyncs):
    # the good frames that follow must cover the largest size it accepts
    limits = c.response_size_limits(40)
    longest = c.HEADER_SIZE + max(hi for _, hi in limits.values()) + 2
    tail = _frames(2 + -(-longest // min(len(f) for f in _frames(2))))
    out = c.PacketDecoder(size_limits=limits).feed(bytes(stream) + b"".join(tail))
    good = []
    for p in _packets(out):
        if p.pid == 0:
            try:
                good.append(c.decode_full_frame(p.payload, 40))
            except c.FrameFormatError:
                pass
    # at most the flipped frames are lost (each flip can hit one frame), and the trailing good frames always come
    assert len(good) >= 8 + len(tail) - len(flips) - (1 if junk else 0) - 1
    assert [f.timestamp_ms for f in good[-2:]] == [len(tail) - 2, len(tail) - 1]
