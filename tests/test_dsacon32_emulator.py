"""The emulated DSACON32m's firmware core and sensing chain, without the rig: bytes in, bytes out, sim time given."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.drivers.dsacon32 import codec as c
from touchstack.emulators.dsacon32 import (Dsacon32Firmware, MatrixChannel, ResistiveResponse, ScriptedPress,
                                           load_layout)

DT = 1e-3


class Host:
    """Collects what the firmware writes and decodes it as a host would."""

    def __init__(self) -> None:
        self.raw = bytearray()
        self.dec = c.PacketDecoder(size_limits=c.response_size_limits(486), known_ids=frozenset(range(256)))
        self.packets: list[c.Packet] = []

    def write(self, data: bytes) -> None:
        self.raw += data
        self.packets += [p for p in self.dec.feed(data) if isinstance(p, c.Packet)]

    def replies(self, pid: int) -> list[bytes]:
        return [p.payload for p in self.packets if p.pid == pid]


def firmware(layout: str = "three-finger", *, press: ScriptedPress | None = None,
             **kw: object) -> tuple[Dsacon32Firmware, Host]:
    host = Host()
    lay = load_layout(layout)
    src = press or ScriptedPress(period_s=0.0, peak_pa=0.0)
    rng = np.random.default_rng(0)
    fw = Dsacon32Firmware(lay, lambda t: src.images(t, lay.matrices, rng), host.write, rng,
                          boot_s=0.2, ready_s=0.3, **kw)  # type: ignore[arg-type]
    return fw, host


def run(fw: Dsacon32Firmware, t0: float, t1: float) -> float:
    t = t0
    while t < t1 - 1e-9:
        t += DT
        fw.step(t)
    return t


def test_layouts_as_data() -> None:
    sdh = load_layout("sdh")
    assert [(m.cells_y, m.cells_x) for m in sdh.matrices] == [(14, 6), (13, 6)] * 3
    assert sum(m.cells_x * m.cells_y for m in sdh.matrices) == 486
    tf = load_layout("three-finger")
    assert [(m.cells_y, m.cells_x, m.texel_mm, m.pad) for m in tf.matrices] == [
        (8, 5, 2.3, f"finger{k}") for k in (1, 2, 3)]
    with pytest.raises(ValueError, match="unknown DSACON32 layout"):
        load_layout("nope")


def test_resistive_chain_nonlinear_saturating_thresholded() -> None:
    params = load_layout("three-finger").sensor
    resp = ResistiveResponse(params)
    p = np.array([0.0, 5e3, 20e3, 60e3, 120e3, 240e3])
    k = resp.counts(p)
    assert k[0] == 0 and (np.diff(k) > 0).all()
    assert k[3] == pytest.approx(4095 * 1.15 / 2)  # half scale at p_half
    assert np.diff(k)[-1] / 120e3 < np.diff(k)[1] / 15e3  # saturating: the slope falls
    assert resp.pressure_pa(resp.counts(p)) == pytest.approx(p, rel=1e-6, abs=1e-6)
    ch = MatrixChannel(load_layout("three-finger").matrices[0], {**params, "noise_counts": 0.0, "crosstalk": 0.0,
                                                                 "hysteresis": 0.0}, np.random.default_rng(0))
    img = np.zeros((8, 5))
    img[0, 0], img[1, 1], img[2, 2] = 1e6, 60e3, 500.0
    out = ch.sample(img, 1.0, threshold=100)
    assert out[0, 0] == 4095  # 12-bit saturation
    assert out[1, 1] == round(4095 * 1.15 / 2)
    assert out[2, 2] == 0  # below the threshold
    assert ch.sample(img, 2.0, threshold=100)[1, 1] > out[1, 1]  # sensitivity is a gain
    with pytest.raises(ValueError, match="does not match"):
        ch.sample(np.zeros((5, 8)), 1.0, 100)


def test_hysteresis_unloading_reads_above_loading() -> None:
    params = {**load_layout("three-finger").sensor, "noise_counts": 0.0, "crosstalk": 0.0}
    ch = MatrixChannel(load_layout("three-finger").matrices[0], params, np.random.default_rng(0))
    up = [int(ch.sample(np.full((8, 5), v), 1.0, 0)[0, 0]) for v in (20e3, 40e3, 80e3)]
    down = [int(ch.sample(np.full((8, 5), v), 1.0, 0)[0, 0]) for v in (40e3, 20e3)]
    assert down[0] > up[1] and down[1] > up[0]
    assert ch.sample(np.zeros((8, 5)), 1.0, 0).max() == 0  # recovered when unloaded
    assert int(ch.sample(np.full((8, 5), 20e3), 1.0, 0)[0, 0]) == up[0]  # back on the loading curve


def test_crosstalk_spreads_to_neighbours_and_loses_off_the_pad() -> None:
    params = {**load_layout("three-finger").sensor, "noise_counts": 0.0, "hysteresis": 0.0}
    ch = MatrixChannel(load_layout("three-finger").matrices[0], params, np.random.default_rng(0))
    img = np.zeros((8, 5))
    img[4, 2] = 100e3
    out = ch.sample(img, 1.0, 0)
    assert out[3, 2] > 0 and out[4, 1] > 0 and out[3, 1] == 0


def test_power_up_burst_and_deaf_while_booting() -> None:
    fw, host = firmware()
    fw.on_bytes(c.query_controller_configuration().frame(), 0.1)  # still booting
    t = run(fw, 0.0, 1.2)
    assert host.raw == b"\x1b[5n" * 3
    fw.on_bytes(c.query_controller_configuration().frame(), t)
    (info,) = host.replies(c.PacketId.QUERY_CONTROLLER_CONFIGURATION)
    assert len(info) == 18  # the firmware sends 18 bytes
    ci = c.ControllerInfo.decode(info)
    assert ci.sw_version == 288 and ci.status_flags & ci.STATUS_OPERABLE and ci.senscon_type == 1


def test_bad_requests_are_answered_or_skipped_never_fatal() -> None:
    fw, host = firmware()
    t = run(fw, 0.0, 0.5)
    good = c.query_sensor_configuration().frame()
    bad_crc = bytearray(c.query_matrix_configuration(0).frame())
    bad_crc[-1] ^= 0xFF
    fw.on_bytes(b"\x00\x13garbage" + bytes(bad_crc) + good, t)
    assert len(host.replies(c.PacketId.QUERY_SENSOR_CONFIGURATION)) == 1
    assert host.replies(c.PacketId.QUERY_MATRIX_CONFIGURATION) == [] and fw.rejected_requests >= 1
    fw.on_bytes(c.encode_packet(0x42, b"x"), t)
    fw.on_bytes(c.encode_packet(c.PacketId.QUERY_MATRIX_CONFIGURATION), t)
    fw.on_bytes(c.encode_packet(c.PacketId.QUERY_MATRIX_CONFIGURATION, b"\x00\x00"), t)
    fw.on_bytes(c.query_matrix_configuration(3).frame(), t)
    errs = [c.decode_error(p.payload) for p in host.packets if p.pid in (0x42, 0x0B)]
    assert errs == [c.ErrorCode.CMD_UNKNOWN, c.ErrorCode.CMD_NOT_ENOUGH_PARAMS, c.ErrorCode.CMD_FORMAT_ERROR,
                    c.ErrorCode.INDEX_OUT_OF_BOUNDS]
    fw.on_bytes(c.query_matrix_configuration(2).frame(), t)
    mi = c.MatrixInfo.decode(host.replies(c.PacketId.QUERY_MATRIX_CONFIGURATION)[-1])
    assert (mi.cells_x, mi.cells_y) == (5, 8) and mi.texel_width_mm == pytest.approx(2.3)


def test_persistent_writes_get_no_reply_and_survive_power_cycles() -> None:
    fw, host = firmware()
    t = run(fw, 0.0, 0.5)
    n = len(host.packets)
    fw.on_bytes(c.adjust_matrix_sensitivity(c.ADJ_PERSISTENT, 1, 0.9).frame(), t)
    fw.on_bytes(c.set_matrix_threshold(c.ADJ_PERSISTENT | c.ADJ_ALL_MATRICES, 0, 321).frame(), t)
    assert len(host.packets) == n  # the firmware bug: nothing comes back
    fw.on_bytes(c.adjust_matrix_sensitivity(0, 2, 0.7).frame(), t)  # volatile: acknowledged
    assert c.decode_error(host.packets[-1].payload) == 0
    fw.power_on(t)
    t = run(fw, t, t + 0.5)
    fw.on_bytes(c.get_sensitivity_adjustment_info(1).frame() + c.get_sensitivity_adjustment_info(2).frame()
                + c.get_matrix_threshold(2).frame(), t)
    s1, s2 = (c.SensitivityInfo.decode(x) for x in host.replies(c.PacketId.GET_SENSITIVITY_ADJUSTMENT_INFO))
    assert s1.current == pytest.approx(0.9) and s2.current == pytest.approx(0.5)  # volatile one is gone
    assert c.decode_threshold_reply(host.replies(c.PacketId.GET_MATRIX_THRESHOLD)[-1]) == (0, 321)


def test_push_rate_is_the_requested_one_under_the_wire_limit() -> None:
    fw, host = firmware(press=ScriptedPress(matrix=0, period_s=1.0))
    t = run(fw, 0.0, 0.5)
    fw.on_bytes(c.configure_data_acquisition(c.ACQ_ON | c.ACQ_RLE, 30).frame(), t)
    run(fw, t, t + 2.0)
    ts = np.array(fw.frames_sent)
    assert len(ts) in (60, 61) and set(np.diff(ts)) <= {33, 34}
    frames = [c.decode_full_frame(p.payload, 120) for p in host.packets if p.pid == 0]
    assert len(frames) == len(ts) and all(f.rle for f in frames)


def test_push_rate_is_capped_by_115200_baud() -> None:
    fw, host = firmware("sdh", press=ScriptedPress(matrix=-1, pattern="dense"))
    t = run(fw, 0.0, 0.5)
    fw.on_bytes(c.configure_data_acquisition(c.ACQ_ON, 1000).frame(), t)
    run(fw, t, t + 3.0)
    size = 6 + 5 + 2 * 486 + 2
    wire_fps = 115200 / 10 / size  # 11.7 frames/s
    assert set(fw.frame_bytes) == {size}
    fps = (len(fw.frames_sent) - 1) / ((fw.frames_sent[-1] - fw.frames_sent[0]) / 1000)
    assert wire_fps * 0.95 <= fps <= wire_fps


@pytest.mark.parametrize("version,frames", [(288, "many"), (269, 1), (300, 1)])
def test_single_frame_by_firmware_version(version: int, frames: object) -> None:
    fw, host = firmware(firmware=version)
    t = run(fw, 0.0, 0.5)
    fw.on_bytes(c.configure_data_acquisition(c.ACQ_ON, 0).frame(), t)
    run(fw, t, t + 0.3)
    n = len(fw.frames_sent)
    assert n == 1 if frames == 1 else n > 10  # old firmware pushes until told to stop
    assert fw.acquiring == (frames != 1)


def test_threshold_commands_need_r268() -> None:
    fw, host = firmware(firmware=260)
    t = run(fw, 0.0, 0.5)
    fw.on_bytes(c.get_matrix_threshold(0).frame(), t)
    assert c.decode_error(host.replies(c.PacketId.GET_MATRIX_THRESHOLD)[0]) == c.ErrorCode.CMD_UNKNOWN


def test_device_clock_wraps_at_u32() -> None:
    fw, _ = firmware(clock_start_ms=2**32 - 10)
    assert fw.timestamp_ms(0.005) == 2**32 - 5 and fw.timestamp_ms(0.012) == 2
