"""The rig builds the physics side's scene from the rig file's [scene] table and hands it to the emulators."""

from __future__ import annotations

import pytest
from rig_emulators import rig_dict

from touchstack.drivers.errors import ConfigError
from touchstack.emulators.rig import Rig


def test_scene_is_built_and_shared_with_emulators(tmp_path):
    rig = rig_dict(c={"emulator": "test-counter"})
    rig["scene"] = {"gripper": "pr2", "objects": [{"name": "water_bottle", "state": "full_closed"}]}
    with Rig(rig, seed=1, manual=True, device_dir=tmp_path) as r:
        assert r.scene is not None and r.world.scene is r.scene
        assert r.emulator("c").world.scene is r.scene
        assert r.scene.gripper is not None and r.scene.object.name == "water_bottle"
        r.advance(0.05)
        assert r.time_s == pytest.approx(0.05)


def test_bad_scene_is_a_config_error(tmp_path):
    rig = rig_dict(c={"emulator": "test-counter"})
    rig["scene"] = {"gripper": "no-such-gripper"}
    with pytest.raises(ConfigError, match="scene: cannot build the scene"):
        Rig(rig, device_dir=tmp_path / "d").start()
    assert not (tmp_path / "d").exists()
