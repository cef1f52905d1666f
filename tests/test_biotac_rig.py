"""BioTac end to end on the biotac-gripper rig (threaded, --fast clock) over its spi+tcp link: a full real trial
replayed value for value, and the rig's fault injection on the link."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from touchstack.drivers.biotac import codec as bt
from touchstack.drivers.biotac.driver import BioTac, BioTacOptions
from touchstack.drivers.errors import DisconnectedError
from touchstack.drivers.registry import open_device
from touchstack.emulators.rig import Rig

from biotac_helpers import replay_spec
from test_biotac_driver import assert_frame_matches, recording

OBJ, TRIAL = "metal_bar", "metal_bar_pdc200_1cm_04"  # the shortest full trial of the five objects (4128 frames)


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    # replay needs no objects in the scene: an empty one steps faster, so the --fast clock runs faster
    sets = [f"biotac.source={replay_spec(OBJ, TRIAL)}", "scene.objects=[]"]
    with Rig("biotac-gripper", speed=None, seed=1, sets=sets) as r:
        yield r


@pytest.fixture(scope="module")
def rec() -> dict[str, np.ndarray]:
    return recording(OBJ, TRIAL)


def test_full_trial_replays_exactly_through_the_rig(rig: Rig, rec: dict[str, np.ndarray]) -> None:
    n = len(rec["timestamps"])
    entry = {"type": "biotac", **rig.ports_json()["biotac"], "frames_per_batch": 5}
    dev = open_device(entry, name="biotac")  # what `touchstack serve` does with the ports JSON
    assert isinstance(dev, BioTac)
    with dev:
        assert dev.sensors == (0, 1)
        for k in range(n):
            assert_frame_matches(dev.read_frames(), rec, k)
        assert dev.stats.missing_samples == 0 and dev.stats.words == -(-n // 5) * 5 * 44 * 2
        assert dev.health.frames == 2 * -(-n // 5) * 5


def test_link_faults_are_counted_and_never_values(rig: Rig, rec: dict[str, np.ndarray]) -> None:
    """Corrupted replies and a dropped reply: every delivered value is the recorded one or marked missing."""
    emu = rig.emulator("biotac")
    n = len(rec["timestamps"])
    with BioTac(rig.port("biotac"), BioTacOptions()) as dev:
        start = emu.source.frame_of(emu.bus.slaves[0].slot)  # type: ignore[attr-defined]  # replay position
        rig.faults.corrupt("biotac", probability=1.0, direction="to_host")  # one flipped bit in every reply
        missing = sum(assert_frame_matches(dev.read_frames(), rec, (start + k) % n, allow_missing=True)
                      for k in range(300))
        rig.faults.clear("biotac")
        # most flips land in the reply's padding (the batch's idle wire time); those in words are all caught
        counted = dev.stats.parity_errors + sum((dev.stats.error_words or {}).values())
        assert dev.stats.parity_errors > 0 and counted == missing == dev.stats.missing_samples
        # one reply lost on the link: that frame is missing for both sensors, the stream goes on in step
        rig.faults.drop("biotac", count=1)
        for k in range(300, 320):
            assert_frame_matches(dev.read_frames(), rec, (start + k) % n, allow_missing=True)
        assert dev.stats.silent_words == 2 * 44
        assert dev._spi.lost_batches == 1  # type: ignore[union-attr]


def test_corrupted_commands_are_answered_with_error_words(rig: Rig, rec: dict[str, np.ndarray]) -> None:
    """Bit flips on the way to the sensors: a command with bad parity is answered 0xA545, which the driver names and
    counts; the stream goes on and no value leaves the recording's range."""
    with BioTac(rig.port("biotac"), BioTacOptions()) as dev:
        rig.faults.corrupt("biotac", probability=1.0, direction="to_device")
        frames = [dev.read_frames() for _ in range(400)]
        rig.faults.clear("biotac")
        assert [f[0].seq for f in frames] == list(range(400))
        # flips on command bytes give 0xA545, on the zero bytes of a read an unknown (or unasked-for) command
        words = dev.stats.error_words or {}
        assert sum(words.values()) > 0 and set(words) <= set(bt.ERROR_WORDS.values())
        pdc = np.array([f[0].raw_pdc for f in frames])
        ok = pdc[pdc >= 0]
        assert ok.size > 300 and ok.min() >= rec["finger_0__pdc"].min() and ok.max() <= rec["finger_0__pdc"].max()


def test_unplug_is_a_clear_error_and_replug_resumes(rig: Rig) -> None:
    with BioTac(rig.port("biotac"), BioTacOptions()) as dev:
        for _ in range(5):
            dev.read_frames()
        rig.faults.unplug("biotac")
        with pytest.raises(DisconnectedError, match="unplugged"):
            dev.read_frames()
        rig.faults.replug("biotac")
        frames = dev.read_frames()  # the link reconnects on the next batch
        assert frames[0].seq == 5 and frames[0].missing == 0
