"""Every device family through a DeviceNode with its real driver on the rig's emulator: each built-in rig below is
served from its own ports JSON, and every stream each node declares must deliver a message that decodes with
mcap_ros2's independent CDR reader using only the message definitions the node's info queryable serves.
(The Teensy gripper and the RealSense camera are covered end to end in test_cli_serve_gripper/test_cli_serve_node.)"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest
from mcap_ros2._dynamic import generate_dynamic

from bus_peer import free_endpoint
from touchstack.apps import bus
from touchstack.apps.node import DeviceNode
from touchstack.drivers import load_config, open_device
from touchstack.emulators.rig import Rig

RIGS = Path(__file__).resolve().parents[1] / "emulators" / "rigs"


@pytest.mark.parametrize("rig_name, families", [
    ("soft-gripper", {"servo_bus", "pressure"}),
    ("biotac-gripper", {"fingertip"}),
    ("sdh", {"tactile_array"}),
])
def test_every_stream_of_a_rig_decodes_from_served_definitions(tmp_path: Path, rig_name: str,
                                                               families: set[str]) -> None:
    with Rig(RIGS / f"{rig_name}.toml", seed=5, speed=1.0, device_dir=tmp_path) as r:
        cfg = load_config(r.write_ports_json(tmp_path / "ports.json"))
        session = bus.open_session(bus.BusConfig(listen=(free_endpoint(),), multicast_scouting=False))
        first: dict[str, tuple[str, bytes, int]] = {}
        lock = threading.Lock()

        def on_sample(s: Any) -> None:
            with lock:
                first.setdefault(str(s.key_expr), (str(s.encoding), s.payload.to_bytes(),
                                                   bus.unpack_attachment(s.attachment.to_bytes())[1]))

        sub = session.declare_subscriber(f"touchstack/{cfg.rig}/**", on_sample)
        nodes: list[DeviceNode] = []
        try:
            for name, dev in cfg.devices.items():
                node = DeviceNode(session, cfg.rig, name, open_device(dev.entry(), name=name, source=cfg.source),
                                  health_period_s=0.5)
                node.start()
                nodes.append(node)
            assert {n.family for n in nodes} == families
            infos = {n.key: n.describe() for n in nodes}
            wanted = {s["key"]: s["type"] for info in infos.values() for s in info["streams"]}
            end = time.monotonic() + 60
            while time.monotonic() < end:
                with lock:
                    if set(wanted) <= set(first):
                        break
                time.sleep(0.1)
            with lock:
                missing = sorted(set(wanted) - set(first))
            assert not missing, f"no message on {missing}; health: {[n.health() for n in nodes]}"
            for key, typename in wanted.items():
                encoding, payload, t_ns = first[key]
                assert encoding == f"application/cdr;{typename}"
                device_key = key.rsplit("/", 1)[0]
                schema = infos[device_key]["message_definitions"][typename]
                msg = generate_dynamic(typename, schema)[typename](payload)
                if not key.endswith("/health"):  # header.stamp is the device time the attachment carries
                    assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t_ns, key
            for n in nodes:
                h = n.health()
                assert h["node_errors"] == 0 and h["read_errors"] == 0 and h["published"] > 0, (n.name, h)
        finally:
            for n in nodes:
                n.stop()
            sub.undeclare()
            session.close()
