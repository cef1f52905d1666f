"""Port strings: how a config says where a device is.

A driver opens hardware the way the OS presents it, and an emulator presents itself the same way, so the port string
is the only thing that changes between real and emulated devices.

=========================================  =====================================================================
``/dev/ttyUSB0``, ``/tmp/ts/gripper``       a serial device or an emulator's pty symlink (pyserial)
``socket://host:port``, ``rfc2217://…``     any pyserial URL
``can://INTERFACE/CHANNEL[?k=v&…]``        a python-can bus, e.g. ``can://socketcan/can0``,
                                            ``can://udp_multicast/239.74.163.2``, ``can://pcan/PCAN_USBBUS1?bitrate=1000000``
``i2c:N`` / ``i2c+tcp://host:port``         Linux I2C bus N (smbus2) / an emulator's I2C transaction link
``spidev:B.D`` / ``cheetah:N`` /            Linux spidev bus B device D / Total Phase Cheetah N /
``spi+tcp://host:port``                     an emulator's SPI transaction link
``realsense:SERIAL`` / ``file:PATH`` /      a RealSense by serial number / a recorded .bag or .db3 /
``realsense+tcp://host:port``               the rig's emulated camera
=========================================  =====================================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from urllib.parse import parse_qsl, urlsplit

from .errors import ConfigError


@dataclass(frozen=True)
class PortSpec:
    scheme: str  # "serial", "can", "i2c", "i2c+tcp", "spidev", "cheetah", "spi+tcp", "realsense", "realsense+tcp", "file"
    target: str  # path, host:port, channel or serial number
    interface: str = ""  # python-can interface for can://
    params: dict[str, str] = field(default_factory=dict)

    @property
    def host_port(self) -> tuple[str, int]:
        host, _, port = self.target.rpartition(":")
        return host or "127.0.0.1", int(port)


_SERIAL_URL_SCHEMES = ("socket", "rfc2217", "loop", "spy", "hwgrep", "alt")


def parse_port(port: str) -> PortSpec:
    if not port:
        raise ConfigError("empty port", key="port", allowed="a device path or URL (see touchstack devices)")
    if port.startswith("/") or port.startswith("./") or port.startswith("COM"):
        return PortSpec("serial", port)
    scheme, sep, rest = port.partition(":")
    if not sep:
        raise ConfigError("unrecognised port", key="port", value=port,
                          allowed="/dev/... path, socket://, can://, i2c:, spidev:, cheetah:, realsense:, file:")
    if scheme in _SERIAL_URL_SCHEMES:
        return PortSpec("serial", port)
    if scheme == "can":
        u = urlsplit(port)
        if not u.netloc:
            raise ConfigError("CAN ports are can://INTERFACE/CHANNEL", key="port", value=port)
        return PortSpec("can", u.path.lstrip("/"), interface=u.netloc, params=dict(parse_qsl(u.query)))
    if scheme.endswith("+tcp"):
        u = urlsplit(port)
        return PortSpec(scheme, u.netloc, params=dict(parse_qsl(u.query)))
    if scheme in ("i2c", "spidev", "cheetah", "realsense", "file"):
        return PortSpec(scheme, rest.lstrip("/") if scheme != "file" else rest)
    raise ConfigError("unknown port scheme", key="port", value=port,
                      allowed="serial path, socket://, can://, i2c:, i2c+tcp://, spidev:, cheetah:, spi+tcp://, "
                              "realsense:, realsense+tcp://, file:")
