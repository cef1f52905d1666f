"""Opening the OS channels drivers talk over. Hardware and emulators look the same from here."""

from __future__ import annotations

from typing import Any

from .errors import ConfigError, DisconnectedError
from .ports import PortSpec, parse_port


def open_serial(port: str, baudrate: int, *, timeout_s: float = 0.05, **kwargs: Any) -> Any:
    """A pyserial port for a device path or pyserial URL (``socket://``, ``rfc2217://``, ``loop://``)."""
    import serial

    spec = parse_port(port)
    if spec.scheme != "serial":
        raise ConfigError("not a serial port", key="port", value=port, allowed="a /dev path or a pyserial URL")
    try:
        return serial.serial_for_url(spec.target, baudrate=baudrate, timeout=timeout_s, **kwargs)
    except (serial.SerialException, OSError) as e:
        raise DisconnectedError(f"cannot open serial port {port}: {e}. Is the device plugged in (or the rig "
                                "running), and do you have permission (group dialout)?") from e


def open_can(spec: PortSpec, **kwargs: Any) -> Any:
    """A python-can bus for ``can://INTERFACE/CHANNEL?k=v``; query parameters are passed to ``can.Bus``."""
    import can

    params: dict[str, Any] = {}
    for k, v in spec.params.items():
        params[k] = int(v) if v.isdigit() else v
    params.update(kwargs)
    try:
        return can.Bus(interface=spec.interface, channel=spec.target, **params)
    except (can.CanError, OSError, ValueError, ImportError) as e:
        raise DisconnectedError(f"cannot open CAN {spec.interface}/{spec.target}: {e}") from e
