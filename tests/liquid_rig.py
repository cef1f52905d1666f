"""Test helper: seed 000 §III's grasp and lift on the ``liquid-teensy`` rig in lockstep, by the Teensy's wire
commands (the liquid tests then roll the wrist and look at the pads; so does benchmarks/bench_liquid_sigma.py)."""

from __future__ import annotations

from typing import Any

from touchstack.emulators.rig import Rig


def grasp_and_lift(rig: Rig, obj: str, *, grip_s: float, yaw_rad: float = 0.0, state: str | None = None,
                   instance: int = 0) -> Any:
    """Place ``obj`` (instance ``instance``, in ``state`` for a container, None for a stateless object), open, close
    with the switching grasp's slow approach and then its 20 N probe held for ``grip_s``, lift 8 cm over 1 s and wait
    1.5 s. Returns the gripper's emulator."""
    rig.advance(0.05)
    rig.scene_command("place", object=obj, state=state, instance=instance, yaw_rad=yaw_rad)
    emu = rig.emulator("gripper")
    for line in ("ILIM 600", "FLIM 30", "VLIM 50", "POS 100"):
        emu.on_bytes((line + "\n").encode(), rig.time_s)
    rig.advance(1.5)
    for line in ("VLIM 10", "FLIM 20", "FORCE 20"):  # the switching grasp's approach, then its probe
        emu.on_bytes((line + "\n").encode(), rig.time_s)
    rig.advance(grip_s)
    rig.scene_command("lift", height_m=0.08, duration_s=1.0)
    rig.advance(1.5)
    return emu
