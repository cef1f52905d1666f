"""The common device lifecycle: open → configure → start → stop → close, as in ros2_control.

A driver subclasses :class:`Device` (usually through one of the family interfaces in ``interfaces.py``) and fills in
the ``_do_*`` hooks. The public methods enforce the order, so a driver never sees a read before it was started. Each
driver declares its options as a frozen dataclass (``Options``); ``touchstack devices`` lists them and the config
loader checks them against it.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, ClassVar, Generic, TypeVar

from .errors import LifecycleError
from .health import HealthCounters


class State(enum.Enum):
    CLOSED = "closed"
    OPEN = "open"
    CONFIGURED = "configured"
    RUNNING = "running"


@dataclass(frozen=True)
class DeviceInfo:
    type: str
    port: str
    model: str = ""
    serial: str = ""
    firmware: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class NoOptions:
    """A driver without options."""


O = TypeVar("O")
D = TypeVar("D", bound="Device[Any]")


class Device(Generic[O]):
    """Base of every driver.

    ``type_name`` is the config ``type``; ``Options`` the dataclass of its config keys. ``with driver:`` opens,
    configures and starts; leaving the block stops and closes, even after an error.
    """

    type_name: ClassVar[str] = ""
    Options: ClassVar[type[Any]] = NoOptions
    #: the port forms this type accepts, for help texts and config errors
    port_help: ClassVar[str] = ""

    def __init__(self, port: str, options: O | None = None, *, name: str = "") -> None:
        self.port = port
        self.options: O = options if options is not None else self.Options()
        self.name = name or self.type_name
        self.health = HealthCounters()
        self._state = State.CLOSED

    # -- lifecycle -----------------------------------------------------------------------------------------------
    @property
    def state(self) -> State:
        return self._state

    def open(self) -> None:
        self._require(State.CLOSED, "open")
        self._do_open()
        self._state = State.OPEN

    def configure(self) -> None:
        self._require(State.OPEN, "configure")
        self._do_configure()
        self._state = State.CONFIGURED

    def start(self) -> None:
        self._require(State.CONFIGURED, "start")
        self._do_start()
        self._state = State.RUNNING

    def stop(self) -> None:
        if self._state is State.RUNNING:
            try:
                self._do_stop()
            finally:
                self._state = State.CONFIGURED

    def close(self) -> None:
        self.stop()
        if self._state is not State.CLOSED:
            try:
                self._do_close()
            finally:
                self._state = State.CLOSED

    def __enter__(self: D) -> D:
        self.open()
        try:
            self.configure()
            self.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _require(self, state: State, action: str) -> None:
        if self._state is not state:
            raise LifecycleError(f"{self.name}: cannot {action} while {self._state.value} (needs {state.value})")

    def require_running(self, action: str) -> None:
        if self._state is not State.RUNNING:
            raise LifecycleError(f"{self.name}: cannot {action} while {self._state.value}; call start() first "
                                 "or use the driver as a context manager")

    # -- to implement ----------------------------------------------------------------------------------------------
    def _do_open(self) -> None:
        """Open the port; nothing is sent that changes device state."""

    def _do_configure(self) -> None:
        """Query identity and geometry, apply options."""

    def _do_start(self) -> None:
        """Start streaming (or arm the device)."""

    def _do_stop(self) -> None:
        """Stop streaming; leave the device safe."""

    def _do_close(self) -> None:
        """Release the port."""

    def info(self) -> DeviceInfo:
        return DeviceInfo(type=self.type_name, port=self.port)

    def companions(self) -> tuple["Device[Any]", ...]:
        """Interfaces of other families this driver also delivers through the same device (the Teensy gripper's
        taxels as a TactileArray). Their lifecycle follows this driver's; device nodes serve them on its keys."""
        return ()


def option_fields(options_cls: type[Any]) -> list[dataclasses.Field[Any]]:
    return list(dataclasses.fields(options_cls)) if dataclasses.is_dataclass(options_cls) else []
