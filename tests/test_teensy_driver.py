"""The Teensy driver against the real firmware served by the rig on a pty and on CAN, with the spring plant
(tests/teensy_spring.py) as mechanics: link handling, retries, CRC rejection and counting, safety limits."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from teensy_spring import spring_rig
from touchstack.drivers import DeviceReportedError, SafetyLimitError, open_device
from touchstack.drivers.teensy.driver import TeensyGripper
from touchstack.emulators.rig import Rig

#: a rig in this process shares the GIL with the driver's reader thread: a bounded speed leaves it time to read
#: (as fast as possible, the physics thread can starve it past the driver's wall-clock reply deadline)
FAST = 5.0


def _driver(rig: Rig, **options: Any) -> TeensyGripper:
    entry = dict(rig.ports_json()["gripper"]) | options
    drv = open_device(entry, name="gripper")
    assert isinstance(drv, TeensyGripper)
    return drv


@pytest.mark.parametrize("link", ["serial", "can"])
def test_identity_stream_and_motion(tmp_path: Any, link: str) -> None:
    group = "239.74.163.41"
    # CAN at real time: in fast mode the in-process rig outruns the loopback UDP socket of python-can's
    # udp_multicast (7 datagrams per frame) and frames are lost (counted as drops); a real bus paces itself
    speed = 1.0 if link == "can" else FAST
    with Rig(spring_rig(link, can_channel=group), seed=1, speed=speed, device_dir=tmp_path) as rig:
        with _driver(rig, stream_rate_hz=200.0) as g:
            assert g.info().extra["protocol"] == "TSG/1.0"
            first = g.read_frame(timeout_s=5.0)
            tac = g.tactile.read_frame(timeout_s=5.0)
            assert tac.values[0].shape == (7, 1) and tac.geometry.cells == 14
            g.open_jaws()
            drops0 = g.health.drops
            frames = [g.read_frame(timeout_s=5.0) for _ in range(400)]
            assert frames[-1].position_m == pytest.approx(0.11, abs=2e-4)
            # 200 frames per second of device time; every lost frame is a counted drop and a 5 ms gap
            dt = np.diff([f.device_time_s for f in frames])
            k = np.rint(dt / 0.005)
            assert np.all(k >= 1) and np.allclose(dt, k * 0.005, atol=2e-6), dt
            assert int((k - 1).sum()) == g.health.drops - drops0
            # serial (pty) loses nothing; UDP datagrams on a loaded machine may be lost, but seldom
            assert g.health.drops - drops0 <= (0 if link == "serial" else 8)
            assert frames[0].device_time_s > first.device_time_s
            g.close_jaws(5.0)
            for _ in range(600):
                f = g.read_frame(timeout_s=5.0)
            assert f.effort_n == pytest.approx(5.0, rel=0.05)
            assert g.health.protocol_errors == 0


def test_safety_limits_are_enforced_before_sending(tmp_path: Any) -> None:
    with Rig(spring_rig(), speed=FAST, device_dir=tmp_path) as rig:
        with _driver(rig, max_force_n=8.0) as g:
            with pytest.raises(SafetyLimitError):
                g.command_effort(9.0)
            with pytest.raises(SafetyLimitError):
                g.command_position(0.2)
            with pytest.raises(SafetyLimitError):
                g.command_velocity(-0.5)
            with pytest.raises(SafetyLimitError):
                g.run_tactile_test(max_force_n=12.0)
            # the device's own limit was set to ours at configure: a direct request beyond it is refused there
            with pytest.raises(DeviceReportedError) as e:
                g.request("FORCE", "8.5")
            assert e.value.code == 7


def test_tactile_test_over_the_pty(tmp_path: Any) -> None:
    with Rig(spring_rig(width_m=0.05, stiffness_n_m=20000.0), speed=FAST, device_dir=tmp_path) as rig:
        with _driver(rig, stream_rate_hz=0.0) as g:
            r = g.run_tactile_test(force_n=4.0, max_force_n=10.0, max_deformation_m=0.004, rate_hz=100.0)
    assert r.result == "ACQUIRED"
    assert r.force_n == pytest.approx(4.0, rel=0.1)
    assert r.taxels_n.shape[1] == 14 and len(r.times_s) > 50
    assert np.all(np.diff(r.times_s) > 0)
    assert r.contact_opening_m == pytest.approx(0.05, abs=0.001)


def test_corrupted_lines_are_rejected_counted_and_survived(tmp_path: Any) -> None:
    with Rig(spring_rig(), seed=2, speed=FAST, device_dir=tmp_path) as rig:
        with _driver(rig, stream_rate_hz=500.0, timeout_s=0.5, retries=4) as g:
            for _ in range(50):
                g.read_frame(timeout_s=5.0)
            before = rig.slots["gripper"].faults.counts.corrupted
            rig.faults.corrupt("gripper", probability=0.002, count=40, direction="to_host")
            frames = [g.read_frame(timeout_s=5.0) for _ in range(1500)]
            hits = rig.slots["gripper"].faults.counts.corrupted - before
            assert hits == 40
            # every hit byte spoils its line: rejected and counted (two hits can share a line; a flip that makes a
            # '\n', e.g. '*' 0x2A → 0x0A, splits one line into two rejected pieces)
            assert 0 < g.rejected_lines <= 2 * hits
            assert g.health.protocol_errors == g.rejected_lines
            assert g.health.drops >= 1
            seqs = [f.extra["device_seq"] for f in frames]
            assert seqs == sorted(seqs)
            # no corrupted value got through: taxels stay within noise of zero (the spring is not touched)
            assert max(float(np.abs(g.tactile.read_frame(5.0).flat()).max()) for _ in range(100)) < 0.2
            assert all(0.0 <= f.position_m <= 0.11 for f in frames)
            # host → device corruption: the firmware answers ERR 4 (CHECKSUM), the driver resends. The stream is
            # stopped first and the reply deadline relaxed: under CI load a 2500-lines/s backlog in the reader (500 Hz
            # at 5x) delayed replies past 0.5 s of wall time, which is not what this part tests
            g.request("STREAM", "0")
            rig.faults.corrupt("gripper", probability=0.05, count=3, direction="to_device")
            for _ in range(40):  # ~600 bytes to the device: 3 hits all but certain (expected 30)
                assert g.request("VER", timeout_s=2.0).fields()["model"] == "TG2x7"
            assert rig.slots["gripper"].faults.counts.corrupted - before - hits == 3
            assert g.health.retries >= 1


def test_the_usb_link_carries_1000_frames_per_device_second(tmp_path: Any) -> None:
    """Above the 200 frames/s the protocol must carry: at the firmware's maximum rate over the modelled USB CDC
    link (1.2 MB/s, 1 ms poll) every frame arrives, 1 ms apart in device time."""
    with Rig(spring_rig(), seed=4, speed=1.0, device_dir=tmp_path) as rig:
        with _driver(rig, stream_rate_hz=1000.0) as g:
            frames = [g.read_frame(timeout_s=5.0) for _ in range(2000)]
            dt = np.diff([f.device_time_s for f in frames[1:]])
            assert np.allclose(dt, 0.001, atol=2e-6)
            assert g.health.drops == 0 and g.health.protocol_errors == 0
            assert rig.slots["gripper"].endpoint.overrun == 0


def test_unplug_is_a_disconnect_and_replug_a_fresh_device(tmp_path: Any) -> None:
    from touchstack.drivers import DisconnectedError

    with Rig(spring_rig(), seed=5, speed=FAST, device_dir=tmp_path) as rig:
        g = _driver(rig, stream_rate_hz=100.0)
        with g:
            g.read_frame(timeout_s=5.0)
            rig.faults.unplug("gripper")
            t_unplug = rig.time_s
            with pytest.raises(DisconnectedError):
                for _ in range(1000):
                    g.read_frame(timeout_s=5.0)
        rig.faults.replug("gripper")
        with _driver(rig, stream_rate_hz=100.0) as g2:
            f = g2.read_frame(timeout_s=5.0)
            # the Teensy's clock restarted with the power cycle: it counts no more than the sim time since the unplug
            assert f.device_time_s <= rig.time_s - t_unplug + 0.01
            assert g2.request("CRC").values == ("REQUIRE",)  # set by this driver; the reboot had cleared it
