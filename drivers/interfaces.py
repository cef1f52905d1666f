"""One typed interface per device family. Apps and device nodes program against these, never against a driver.

Every family streams one kind of frame through :meth:`Streaming.read_frame`; commands are methods. Safety limits
(position, velocity, effort) are checked here, in the driver layer, before anything is sent.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from .base import Device
from .errors import SafetyLimitError
from .frames import (
    CameraIntrinsics,
    FingertipFrame,
    Frame,
    FloatArray,
    GripperLimits,
    GripperState,
    PressureFrame,
    RgbdFrame,
    ServoState,
    TactileFrame,
    TactileGeometry,
)

O = TypeVar("O")
F = TypeVar("F", bound=Frame)


class Streaming(Device[O], Generic[O, F]):
    """A device that delivers frames. ``read_frame`` returns the next frame, oldest undelivered first unless the
    driver documents newest-wins; it raises :class:`~touchstack.drivers.errors.DeviceTimeout` after ``timeout_s``."""

    family: ClassVar[str] = ""

    @abc.abstractmethod
    def read_frame(self, timeout_s: float = 1.0) -> F: ...


class ServoBus(Streaming[O, ServoState]):
    """Many servos on one port, addressed by id; registers by control-table name or by raw address."""

    family = "servo_bus"

    @abc.abstractmethod
    def ping(self, servo_id: int) -> int:
        """Model number of the servo, or raise DeviceTimeout when nobody answers."""

    def scan(self, ids: Sequence[int] = range(0, 253)) -> dict[int, int]:
        """{id: model number} of every servo that answers a ping."""
        from .errors import DeviceTimeout

        found: dict[int, int] = {}
        for i in ids:
            try:
                found[i] = self.ping(i)
            except DeviceTimeout:
                continue
        return found

    @abc.abstractmethod
    def read(self, servo_id: int, item: str) -> int: ...

    @abc.abstractmethod
    def write(self, servo_id: int, item: str, value: int) -> None: ...

    @abc.abstractmethod
    def sync_read(self, item: str, ids: Sequence[int]) -> dict[int, int]: ...

    @abc.abstractmethod
    def sync_write(self, item: str, values: Mapping[int, int]) -> None: ...


class Gripper(Streaming[O, GripperState]):
    """A gripper with one opening degree of freedom (distance between fingers)."""

    family = "gripper"

    @property
    @abc.abstractmethod
    def limits(self) -> GripperLimits: ...

    def check_position(self, position_m: float) -> None:
        lim = self.limits
        if not lim.min_position_m <= position_m <= lim.max_position_m:
            raise SafetyLimitError(f"{self.name}: position {position_m:.4f} m outside "
                                   f"[{lim.min_position_m:.4f}, {lim.max_position_m:.4f}] m; nothing sent")

    def check_velocity(self, velocity_m_s: float) -> None:
        if abs(velocity_m_s) > self.limits.max_velocity_m_s:
            raise SafetyLimitError(f"{self.name}: velocity {velocity_m_s:.4f} m/s exceeds the limit "
                                   f"{self.limits.max_velocity_m_s:.4f} m/s; nothing sent")

    def check_effort(self, effort_n: float) -> None:
        if not 0.0 <= effort_n <= self.limits.max_effort_n:
            raise SafetyLimitError(f"{self.name}: effort {effort_n:.2f} N outside [0, "
                                   f"{self.limits.max_effort_n:.2f}] N; nothing sent")

    @abc.abstractmethod
    def command_position(self, position_m: float) -> None: ...

    @abc.abstractmethod
    def command_velocity(self, velocity_m_s: float) -> None:
        """Move the fingers at this opening rate (negative closes) until stopped, a limit, or the effort limit."""

    @abc.abstractmethod
    def command_effort(self, effort_n: float) -> None:
        """Squeeze with this grip force (closing until it is reached)."""

    @abc.abstractmethod
    def stop_motion(self) -> None: ...

    def set_effort_limit(self, effort_n: float) -> None:
        """Cap the grip force every following motion may use, velocity and position moves included (a velocity
        approach that must not push harder than a probing force). Drivers whose device has such a limit override
        this; the rest cannot make that promise and say so."""
        raise NotImplementedError(f"{self.type_name}: this gripper has no settable effort limit")

    def open_jaws(self) -> None:
        self.command_position(self.limits.max_position_m)

    def close_jaws(self, effort_n: float | None = None) -> None:
        self.command_effort(self.limits.max_effort_n if effort_n is None else effort_n)


class TactileArray(Streaming[O, TactileFrame]):
    family = "tactile_array"

    @property
    @abc.abstractmethod
    def geometry(self) -> TactileGeometry: ...

    def tare(self) -> None:
        """Zero the taxels at the present reading (drivers without tare raise NotImplementedError)."""
        raise NotImplementedError(f"{self.type_name} has no tare")


class MultimodalFingertip(Streaming[O, FingertipFrame]):
    """BioTac-style fingertips: DC and AC pressure, DC and AC temperature, electrode impedances, per sensor."""

    family = "fingertip"
    channels: ClassVar[tuple[str, ...]] = ("pdc", "pac", "tdc", "tac", "electrodes")

    @property
    @abc.abstractmethod
    def sensors(self) -> tuple[int, ...]:
        """Indices of the sensors that answered."""


class RgbdCamera(Streaming[O, RgbdFrame]):
    family = "rgbd_camera"

    @property
    @abc.abstractmethod
    def intrinsics(self) -> CameraIntrinsics: ...

    @property
    @abc.abstractmethod
    def depth_scale_m(self) -> float: ...

    def deproject(self, u: float, v: float, depth_m: float) -> FloatArray:
        """Pixel (u, v) at depth → 3-D point (m) in the color camera frame (pinhole, distortion-free)."""
        k = self.intrinsics
        return np.array([(u - k.ppx) / k.fx * depth_m, (v - k.ppy) / k.fy * depth_m, depth_m])


class PressureChannels(Streaming[O, PressureFrame]):
    """Analog pressure transducers behind an ADC: volts → Pa through each channel's transfer function."""

    family = "pressure"

    @property
    @abc.abstractmethod
    def channel_count(self) -> int: ...

    @abc.abstractmethod
    def tare(self) -> None:
        """Take the present pressures as each channel's zero offset."""


FAMILIES: dict[str, type[Device[Any]]] = {
    c.family: c for c in (ServoBus, Gripper, TactileArray, MultimodalFingertip, RgbdCamera, PressureChannels)
}
