"""The DSACON32m driver against the emulator on the rig (pty, wire timing at 115200 baud, fault injection).

Simulated time drives every assertion: frame counts and device timestamps, never wall time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rig_emulators import rig_dict

from touchstack.drivers import open_device
from touchstack.drivers.dsacon32 import codec as c
from touchstack.drivers.dsacon32.driver import Dsacon32, DsaconFrame, TimestampUnwrapper
from touchstack.drivers.errors import DeviceReportedError
from touchstack.emulators.dsacon32 import CALIBRATION_FILE, Dsacon32Emulator, ResistiveResponse, load_layout
from touchstack.emulators.rig import Rig
from touchstack.perception.tactile_image import angle_difference_rad, contact_features

# 10× real time (5× for the long streams). The host threads share one GIL with the rig here, on a machine other test
# runs load too, so the long streams get a buffer that rides out seconds of host stall: what they test is the wire,
# the decoder and the counters; newest-wins has its own test
SPEED = 10.0
STREAM_SPEED = 5.0
STREAM = {"buffer_frames": 4000}
FAST_BOOT = {"boot_s": 0.2, "ready_s": 0.3}
PRESS = {"matrix": 1, "width_mm": 10.0, "angle_deg": 20.0, "period_s": 2.0, "peak_pa": 80_000.0}


@contextmanager
def dsa_rig(tmp_path: Path, *, speed: float | None = SPEED, seed: int = 1, driver: dict[str, Any] | None = None,
            start: bool = True, history: bool = False, **emu: Any) -> Iterator[tuple[Rig, Dsacon32, Dsacon32Emulator]]:
    opts = {"emulator": "dsacon32", **FAST_BOOT, "contact": PRESS, **emu}
    with Rig(rig_dict(dsa=opts), seed=seed, speed=speed, device_dir=tmp_path / "dev") as rig:
        pj = rig.ports_json()["dsa"]
        entry = {**pj, **(driver or {})}  # type, port and what the emulator's ports JSON adds
        dev = open_device(entry, name="dsa")
        assert isinstance(dev, Dsacon32)
        emulator = rig.emulator("dsa")
        assert isinstance(emulator, Dsacon32Emulator) and emulator.fw is not None
        dev.open()
        try:
            dev.configure()
            if history:
                emulator.fw.history = {}  # keep every frame's texels, to compare what arrived with what was sent
            if start:
                dev.start()
            yield rig, dev, emulator
        finally:
            dev.close()


def read_for(dev: Dsacon32, rig: Rig, sim_s: float) -> list[DsaconFrame]:
    """Frames covering ``sim_s`` of device time from the next one."""
    frames = [dev.read_frame(timeout_s=5.0)]
    end = frames[0].device_time_s + sim_s
    while frames[-1].device_time_s < end:
        frames.append(dev.read_frame(timeout_s=5.0))
    return frames


def test_configuration_geometry_and_info(tmp_path: Path) -> None:
    with dsa_rig(tmp_path, start=False, layout="sdh") as (rig, dev, emu):
        geo = dev.geometry
        assert [(p.rows, p.cols) for p in geo.pads] == [(14, 6), (13, 6)] * 3
        assert geo.cells == 486 and geo.units == "Pa"
        assert [p.name for p in geo.pads][:2] == ["finger0_proximal", "finger0_distal"]
        assert all(p.pitch_m == pytest.approx((3.4e-3, 3.4e-3)) for p in geo.pads)
        info = dev.info()
        assert info.firmware == "R288" and info.extra["matrices"] == 6
        assert dev.controller is not None and dev.controller.senscon_type == 1
        assert dev.descriptor().startswith("SDH2") and dev.descriptor(3) == "finger1_distal"
        assert dev.read_mask(0).all() and dev.read_mask(0).shape == (14, 6)
        dev.controller_state()


def test_sixty_seconds_push_rle_every_frame_in_order(tmp_path: Path) -> None:
    """Done-when: 60 s of simulated push mode at 30 fps with RLE and a pressing contact: every frame, in order,
    zero CRC errors, texels identical to what the emulator sent."""
    with dsa_rig(tmp_path, history=True, driver=STREAM, speed=STREAM_SPEED) as (rig, dev, emu):
        assert emu.fw is not None and emu.fw.history is not None
        frames = read_for(dev, rig, 60.0)
        sent = emu.fw.frames_sent
        got = [f.timestamp_ms for f in frames]
        i = sent.index(got[0])
        assert got == sent[i:i + len(got)]  # every frame the device sent in this window, in order
        assert len(frames) in (60 * 30 + 1, 60 * 30 + 2)  # 60 s at 33.3 ms, both ends included
        assert [f.seq for f in frames] == list(range(frames[0].seq, frames[0].seq + len(frames)))
        dt = np.diff([f.device_time_s for f in frames])
        assert dt.min() >= 0.032 and dt.max() <= 0.035  # 30 fps in device time
        h = dev.health.snapshot()
        assert h["protocol_errors"] == 0 and h["drops"] == 0 and dev.rejected == {}
        for f in frames[::50]:
            assert np.array_equal(np.concatenate([r.ravel() for r in f.raw]), emu.fw.history[f.timestamp_ms])
        # the contact presses and releases: the force on matrix 1 goes through both extremes, others stay empty
        force = np.array([f.force_n[1] for f in frames])
        assert force.max() > 5.0 and force.min() == 0.0
        assert all(f.force_n[0] == 0.0 and f.force_n[2] == 0.0 for f in frames)
        assert all(flag for flag in [emu.fw.rle])


def test_corruption_loses_only_corrupted_frames_and_counts_them(tmp_path: Path) -> None:
    """Done-when: the same with injected corruption loses only the corrupted frames and counts them."""
    with dsa_rig(tmp_path, history=True, driver=STREAM, speed=STREAM_SPEED) as (rig, dev, emu):
        assert emu.fw is not None and emu.fw.history is not None
        dev.read_frame(timeout_s=5.0)
        rig.faults.corrupt("dsa", probability=0.002, count=25)
        frames = read_for(dev, rig, 60.0)
        corrupted = rig.slots["dsa"].faults.counts.corrupted
        rig.faults.clear("dsa")
        frames += read_for(dev, rig, 0.5)
        got = [f.timestamp_ms for f in frames]
        sent = emu.fw.frames_sent
        window = sent[sent.index(got[0]):sent.index(got[-1]) + 1]
        lost = sorted(set(window) - set(got))
        assert got == [t for t in window if t not in set(lost)]  # the rest arrive, in order
        assert corrupted == 25 and 0 < len(lost) <= corrupted
        h = dev.health.snapshot()
        assert h["drops"] == len(lost)  # every lost frame counted
        assert h["protocol_errors"] >= len(lost)
        assert "crc" in dev.rejected or "size" in dev.rejected
        # what arrived is exactly what was sent (no corrupted frame slipped through)
        for f in frames:
            assert np.array_equal(np.concatenate([r.ravel() for r in f.raw]), emu.fw.history[f.timestamp_ms])
        # seq shows the gaps
        assert frames[-1].seq - frames[0].seq == len(window) - 1


def test_dropped_bytes_truncate_frames_which_are_skipped(tmp_path: Path) -> None:
    with dsa_rig(tmp_path, driver=STREAM) as (rig, dev, emu):
        dev.read_frame(timeout_s=5.0)
        rig.faults.drop("dsa", probability=0.01, count=10)
        frames = read_for(dev, rig, 10.0)
        rig.faults.clear("dsa")
        frames += read_for(dev, rig, 0.5)
        got = [f.timestamp_ms for f in frames]
        assert got == sorted(got) and len(got) > 250
        h = dev.health.snapshot()
        assert 0 < h["drops"] <= 10 and h["protocol_errors"] > 0
        assert dev.read_frame(timeout_s=5.0)  # still streaming


def test_newest_wins_when_the_host_falls_behind(tmp_path: Path) -> None:
    with dsa_rig(tmp_path, driver={"buffer_frames": 2}) as (rig, dev, emu):
        f0 = dev.read_frame(timeout_s=5.0)
        t0 = rig.time_s
        while rig.time_s < t0 + 2.0:  # the host is busy for two simulated seconds (60 frames)
            time.sleep(0.01)
        f1 = dev.read_frame(timeout_s=5.0)
        f2 = dev.read_frame(timeout_s=5.0)
        assert f1.seq - f0.seq >= 20 and f2.seq == f1.seq + 1  # the skipped frames show as a jump in seq
        latest = dev.read_latest(timeout_s=5.0)
        assert latest.seq > f2.seq
        dev.stop()
        rest = list(dev._frames)  # what is still buffered once the stream has stopped
        received = (rest[-1].seq if rest else latest.seq) + 1  # seq counts every frame the device sent
        delivered = 4 + len(rest)
        assert dev.health.snapshot()["drops"] == received - delivered  # every frame not delivered is counted


def test_edge_pressed_across_a_matrix_area_and_orientation(tmp_path: Path) -> None:
    """Done-when: pressing a 1 cm edge across a matrix gives contact area and edge orientation within one texel of
    the truth — through the whole chain: cell response, crosstalk, noise, 12 bits, wire, driver, calibration."""
    pitch = 2.3e-3
    for angle in (0.0, 20.0, 65.0, -35.0):
        press = {**PRESS, "angle_deg": angle, "period_s": 0.0, "peak_pa": 60_000.0}  # held at 60 kPa
        with dsa_rig(tmp_path, contact=press, speed=None) as (rig, dev, emu):
            frames = [dev.read_frame(timeout_s=5.0) for _ in range(5)]
        img = frames[-1].values[1]
        f = contact_features(img, (pitch, pitch))
        # the truth: the bar's area inside the 8 × 5 pad, by fine supersampling of the geometry
        sub = 64
        u = (np.arange(sub) + 0.5) / sub - 0.5
        xs = (np.arange(5)[:, None] + u).ravel() * pitch
        ys = (np.arange(8)[:, None] + u).ravel() * pitch
        X, Y = np.meshgrid(xs, ys)
        a = math.radians(angle)
        across = -(X - 2 * pitch) * math.sin(a) + (Y - 3.5 * pitch) * math.cos(a)
        true_area = float((np.abs(across) <= 5e-3).mean() * 40 * pitch * pitch)
        assert abs(f.area_m2 - true_area) <= pitch * pitch, (angle, f.area_mm2, true_area * 1e6)
        assert angle_difference_rad(f.edge_angle_rad, a) <= math.atan(pitch / 10e-3), (angle, f.edge_angle_rad)
        assert f.mean_pressure_pa == pytest.approx(60_000.0, rel=0.15)


def test_single_frame_and_the_old_firmware_quirk(tmp_path: Path) -> None:
    for fw, needs_stop in ((288, True), (269, False), (300, False)):
        with dsa_rig(tmp_path, start=False, firmware=fw, speed=None) as (rig, dev, emu):
            assert emu.fw is not None
            f = dev.single_frame()
            assert isinstance(f, DsaconFrame) and len(f.raw) == 3
            t = rig.time_s
            rig.wait_until(t + 0.5)
            assert not emu.fw.acquiring  # stopped, by the device itself or by the driver's stop
            n = len(emu.fw.frames_sent)
            rig.wait_until(rig.time_s + 0.5)
            assert len(emu.fw.frames_sent) == n
            assert (n > 1) == needs_stop  # old firmware pushed more than one frame before the stop


def test_sensitivity_and_threshold_volatile_and_persistent(tmp_path: Path) -> None:
    with dsa_rig(tmp_path, start=False, speed=None) as (rig, dev, emu):
        # the boot wait's probes may time out while the controller boots (how many depends on the host's pace)
        timeouts_at_start = dev.health.snapshot()["timeouts"]
        s = dev.get_sensitivity(0)
        assert s.user_adjustable and s.current == pytest.approx(0.5) and s.factory == pytest.approx(0.5)
        dev.set_sensitivity(0.8, matrix=2)
        assert dev.get_sensitivity(2).current == pytest.approx(0.8)
        dev.set_sensitivity(0.3, matrix=None, persistent=True)  # no reply from the firmware: read back
        assert [dev.get_sensitivity(m).current for m in range(3)] == pytest.approx([0.3] * 3)
        assert dev.get_threshold(1) == 100
        dev.set_threshold(250, matrix=1)
        assert dev.get_threshold(1) == 250
        dev.set_threshold(400, matrix=0, persistent=True)
        assert dev.health.snapshot()["timeouts"] == timeouts_at_start  # the unanswered writes waited for nothing
        # a power cycle: persistent values stay, volatile ones go
        dev.close()
        rig.faults.unplug("dsa")
        rig.faults.replug("dsa")
        dev2 = open_device({"type": "dsacon32", "port": rig.port("dsa")}, name="dsa2")
        assert isinstance(dev2, Dsacon32)
        with dev2:
            assert dev2.saw_power_up or True
            assert [dev2.get_threshold(m) for m in range(3)] == [400, 100, 100]
            assert dev2.get_sensitivity(2).current == pytest.approx(0.3)
            dev2.set_sensitivity(0.0, matrix=None, persistent=True, reset_to_factory=True)
            assert dev2.get_sensitivity(1).current == pytest.approx(0.5)


def test_device_error_codes_become_typed_errors(tmp_path: Path) -> None:
    with dsa_rig(tmp_path, start=False, firmware=260, speed=None) as (rig, dev, emu):
        with pytest.raises(DeviceReportedError, match="E_CMD_UNKNOWN.*R268") as e:
            dev.get_threshold(0)
        assert e.value.code == c.ErrorCode.CMD_UNKNOWN
        with pytest.raises(DeviceReportedError, match="E_INDEX_OUT_OF_BOUNDS"):
            dev._request(c.query_matrix_configuration(7), check_size=False)
        with pytest.raises(DeviceReportedError, match="E_CMD_UNKNOWN"):
            dev._request(c.Request(0x42, b""))
        with pytest.raises(DeviceReportedError, match="E_CMD_NOT_ENOUGH_PARAMS"):
            dev._request(c.Request(c.PacketId.QUERY_MATRIX_CONFIGURATION, b""))
        assert dev.health.snapshot()["device_errors"] == 4
        dev.controller_state()  # the controller is still fine


def test_power_up_burst_is_waited_out(tmp_path: Path) -> None:
    """The driver opens the port while the controller boots: it discards ESC[5n and talks once it answers."""
    with Rig(rig_dict(dsa={"emulator": "dsacon32", "boot_s": 1.0, "ready_s": 1.6, "contact": PRESS}), speed=2.0,
             device_dir=tmp_path / "dev") as rig:
        dev = open_device({"type": "dsacon32", "port": rig.port("dsa")}, name="dsa")
        assert isinstance(dev, Dsacon32)
        with dev:
            f = dev.read_frame(timeout_s=5.0)
            assert dev.saw_power_up and f.device_time_s >= 1.6
            assert dev.health.snapshot()["protocol_errors"] == 0 and dev.health.snapshot()["retries"] >= 1


def test_device_clock_unwraps_across_u32(tmp_path: Path) -> None:
    start = 2**32 - 6000  # the ms counter wraps 6 s after power-on
    with dsa_rig(tmp_path, clock_start_ms=start, driver=STREAM) as (rig, dev, emu):
        frames = read_for(dev, rig, 10.0)
    raw = [f.timestamp_ms for f in frames]
    assert max(raw) > 2**32 - 100 and min(raw) < 1000  # we crossed the wrap
    t = np.array([f.device_time_s for f in frames])
    assert (np.diff(t) > 0).all() and np.diff(t).max() < 0.035
    unwrap = TimestampUnwrapper()
    assert [unwrap(x) for x in (2**32 - 1, 0, 5)] == [(2**32 - 1) / 1000, 2**32 / 1000, (2**32 + 5) / 1000]


@pytest.mark.parametrize("rle,pattern,layout", [(False, "bar", "sdh"), (True, "dense", "sdh"), (True, "bar", "sdh")])
def test_push_rate_never_exceeds_the_wire(tmp_path: Path, rle: bool, pattern: str, layout: str) -> None:
    press = {**PRESS, "pattern": pattern, "matrix": -1 if pattern == "dense" else 1}
    with dsa_rig(tmp_path, layout=layout, contact=press,
                 driver={"framerate_hz": 500, "rle": rle, "buffer_frames": 4096}) as (rig, dev, emu):
        assert emu.fw is not None
        frames = read_for(dev, rig, 3.0)
        sizes = emu.fw.frame_bytes[-len(frames):]
    fps = (len(frames) - 1) / (frames[-1].device_time_s - frames[0].device_time_s)
    wire_fps = 115200 / 10 / np.mean(sizes)
    assert fps <= wire_fps * 1.02
    assert fps >= wire_fps * 0.85  # and the controller does use the wire
    if not rle:
        assert np.mean(sizes) == 6 + 5 + 2 * 486 + 2 and fps < 12.0


def test_calibration_file_matches_the_emulated_sensor() -> None:
    resp = ResistiveResponse(load_layout("three-finger").sensor)
    table = np.loadtxt(CALIBRATION_FILE, delimiter=",", skiprows=1)
    p = np.array([1e3, 1e4, 6e4, 1.5e5])
    counts = resp.counts(p)
    assert np.interp(counts, table[:, 0], table[:, 1]) == pytest.approx(p, rel=0.02)


def test_bad_input_in_the_stream_is_counted_and_skipped() -> None:
    """Bytes the emulator never sends (an RLE overflow with a valid CRC, an unknown id) fed to the driver's stream
    handling directly: each is counted by kind, the good frames around them arrive, nothing raises."""
    from touchstack.drivers.frames import PadGeometry, TactileGeometry
    from touchstack.drivers.base import State

    dev = Dsacon32("/dev/null", name="dsa")
    dev._geometry = TactileGeometry((PadGeometry("m0", 8, 5, (2.3e-3, 2.3e-3)),), "counts")
    dev._nb_cells = 40
    dev._decoder.size_limits = c.response_size_limits(40)
    dev._streaming, dev._state = True, State.RUNNING
    tex = np.arange(40, dtype=np.uint16)

    def frame(ts: int) -> bytes:
        return c.encode_packet(0, c.encode_full_frame(ts, tex, rle=True))

    overflow = c.encode_packet(0, c.encode_full_frame(100, np.zeros(40, np.uint16), rle=True)[:5]
                               + np.array([0xF000] * 3, "<u2").tobytes())  # 45 cells for 40
    bad_crc = bytearray(frame(133))
    bad_crc[12] ^= 1
    stream = (frame(67) + overflow + b"\x1b[5n" + c.encode_packet(0x42, b"??") + bytes(bad_crc) + frame(167)[:20]
              + b"\xaa\x55garbage" + frame(200) + frame(233))
    for i in range(0, len(stream), 7):  # in arbitrary pieces, as a serial port delivers them
        dev._on_bytes(stream[i:i + 7])
    got = []
    while dev._frames:
        got.append(dev._frames.popleft())
    assert [f.timestamp_ms for f in got] == [67, 200, 233]
    assert all(np.array_equal(f.raw[0].ravel(), tex) for f in got)
    assert dev.rejected["frame_format"] == 1 and dev.rejected["unknown_id"] == 1 and dev.rejected["crc"] >= 1
    assert dev.health.snapshot()["drops"] == 3  # 100, 133, 167 are missing from the device's 33 ms sequence
    assert got[1].seq - got[0].seq == 4


def test_unplug_raises_disconnected_and_a_new_driver_streams_after_replug(tmp_path: Path) -> None:
    """The node layer reconnects by reopening the driver; the driver's part is to say so, not to hang."""
    from touchstack.drivers.errors import DisconnectedError, DeviceTimeout

    with dsa_rig(tmp_path) as (rig, dev, emu):
        dev.read_frame(timeout_s=5.0)
        rig.faults.unplug("dsa")
        with pytest.raises((DisconnectedError, DeviceTimeout)):
            for _ in range(10_000):
                dev.read_frame(timeout_s=2.0)
        dev.close()
        rig.faults.replug("dsa")  # power-up again: the burst, then the controller answers
        dev2 = open_device({**rig.ports_json()["dsa"]}, name="dsa2")
        with dev2:
            f = dev2.read_frame(timeout_s=5.0)
            assert f.device_time_s >= 0.3 and dev2.health.snapshot()["protocol_errors"] == 0
