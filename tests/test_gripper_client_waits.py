"""GripperClient's waits give up on a node that went silent (a lab that died) after ``silence_s``, whatever the
condition's own timeout, and end at once when the app cancels them: a terminated `touchstack run` whose lab had
died used to wait out the liquid roll's 120 s condition timeout before it could stop."""

from __future__ import annotations

import threading
from typing import Any

import pytest

from bus_peer import free_endpoint
from touchstack.apps import bus
from touchstack.apps.gripper_client import ForceSource, GripperClient


def _in_thread(fn: Any) -> BaseException | None:
    """Run ``fn`` and return what it raised; a guard join so a regression fails instead of hanging the suite."""
    out: list[BaseException | None] = [None]

    def body() -> None:
        try:
            fn()
        except BaseException as e:  # KeyboardInterrupt: what a cancel raises
            out[0] = e

    t = threading.Thread(target=body, daemon=True)
    t.start()
    t.join(60.0)
    assert not t.is_alive(), "the wait did not end"
    return out[0]


@pytest.fixture()
def client() -> Any:
    session = bus.open_session(bus.BusConfig(listen=(free_endpoint(),), multicast_scouting=False))
    cancel = threading.Event()
    c = GripperClient(session, "nolab", "gripper", ForceSource(kind="effort"), silence_s=0.5, cancel=cancel)
    yield c
    c.close()
    session.close()


def test_a_silent_node_ends_a_long_condition_wait(client: GripperClient) -> None:
    err = _in_thread(lambda: client.wait_until(lambda s: True, timeout_s=3600.0))
    assert isinstance(err, TimeoutError) and "within 0.5 s" in str(err)


def test_cancel_ends_a_wait(client: GripperClient) -> None:
    client.silence_s = 3600.0
    assert client.cancel is not None
    threading.Timer(0.3, client.cancel.set).start()
    err = _in_thread(lambda: client.wait_until(lambda s: True, timeout_s=3600.0))
    assert isinstance(err, KeyboardInterrupt)
