"""Typed exceptions every driver raises.

Each names what failed and, where there is one, what to do about it. Callers catch the family they can handle:
a timeout may be retried, a protocol error means bytes were lost or corrupted, a device error is the device's own
complaint, a disconnect means the port is gone.
"""

from __future__ import annotations


class TouchstackError(Exception):
    """Base of every error raised by touchstack."""


class DeviceTimeout(TouchstackError, TimeoutError):
    """The device did not answer within the transaction's deadline."""


class ProtocolError(TouchstackError):
    """Bytes from the device do not form a valid message (framing, length, unknown id)."""


class ChecksumError(ProtocolError):
    """A message arrived whole but its checksum/CRC/parity does not match."""


class DeviceReportedError(TouchstackError):
    """The device answered, and its answer is an error code."""

    def __init__(self, device: str, code: int, text: str) -> None:
        super().__init__(f"{device} reported error {code}: {text}")
        self.device = device
        self.code = code
        self.text = text


class DisconnectedError(TouchstackError, ConnectionError):
    """The port went away (unplugged, emulator stopped, socket closed)."""


class LifecycleError(TouchstackError, RuntimeError):
    """A call was made in a lifecycle state that does not allow it (e.g. read before start)."""


class SafetyLimitError(TouchstackError, ValueError):
    """A request exceeds a configured safety limit; nothing was sent to the device."""


class ConfigError(TouchstackError, ValueError):
    """A device or bus configuration is invalid. The message names the file, key, value and what is allowed."""

    def __init__(self, message: str, *, source: str = "", key: str = "", value: object = None,
                 allowed: str = "") -> None:
        parts = [p for p in (source, key) if p]
        where = ": ".join(parts)
        text = f"{where}: {message}" if where else message
        if value is not None:
            text += f" (got {value!r})"
        if allowed:
            text += f"; allowed: {allowed}"
        super().__init__(text)
        self.source = source
        self.key = key
        self.value = value
        self.allowed = allowed


class MissingDependencyError(TouchstackError, ImportError):
    """An optional, hardware-only library is needed and not installed."""

    def __init__(self, package: str, purpose: str) -> None:
        super().__init__(f"{purpose} needs the Python package {package!r}: pip install {package}")
        self.package = package
