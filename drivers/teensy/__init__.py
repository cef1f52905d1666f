"""Seed 002's Teensy two-finger tactile gripper: the TSG/1 protocol codec (``codec``, pure, shared with the emulator)
and the driver (``driver.TeensyGripper``, device type ``teensy-gripper``). Specification: docs/teensy-protocol.md.

The driver module is not imported here, so the emulator can use the codec without loading driver code."""
