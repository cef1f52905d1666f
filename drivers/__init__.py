"""touchstack.drivers: typed device interfaces, one driver per device, and the pure protocol codecs they share with
the emulators. Importing this package loads no hardware library; those load when a driver opens its port."""

from .base import Device, DeviceInfo, NoOptions, State
from .config import DeviceConfig, StackConfig, load_config, parse_config
from .errors import (
    ChecksumError,
    ConfigError,
    DeviceReportedError,
    DeviceTimeout,
    DisconnectedError,
    LifecycleError,
    MissingDependencyError,
    ProtocolError,
    SafetyLimitError,
    TouchstackError,
)
from .frames import (
    CameraIntrinsics,
    FingertipFrame,
    Frame,
    GripperLimits,
    GripperState,
    PadGeometry,
    PressureFrame,
    RgbdFrame,
    ServoState,
    TactileFrame,
    TactileGeometry,
)
from .health import HealthCounters
from .interfaces import (
    FAMILIES,
    Gripper,
    MultimodalFingertip,
    PressureChannels,
    RgbdCamera,
    ServoBus,
    Streaming,
    TactileArray,
)
from .ports import PortSpec, parse_port
from .registry import device_class, device_types, open_device, register_device

__all__ = [
    "CameraIntrinsics", "ChecksumError", "ConfigError", "Device", "DeviceConfig", "DeviceInfo", "DeviceReportedError",
    "DeviceTimeout", "DisconnectedError", "FAMILIES", "FingertipFrame", "Frame", "Gripper", "GripperLimits",
    "GripperState", "HealthCounters", "LifecycleError", "MissingDependencyError", "MultimodalFingertip", "NoOptions",
    "PadGeometry", "PortSpec", "PressureChannels", "PressureFrame", "ProtocolError", "RgbdCamera", "RgbdFrame",
    "SafetyLimitError", "ServoBus", "ServoState", "StackConfig", "State", "Streaming", "TactileArray", "TactileFrame",
    "TactileGeometry", "TouchstackError", "device_class", "device_types", "load_config", "open_device", "parse_config",
    "parse_port", "register_device",
]
