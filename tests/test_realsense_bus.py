"""The camera node's Image and CameraInfo, taken off the wire by a plain zenoh subscriber and decoded with mcap_ros2's
CDR reader (not rosbags, which the node encodes with): the pixels are the driver's pixels."""

from __future__ import annotations

import queue
import socket
from pathlib import Path

import numpy as np
from mcap_ros2._dynamic import generate_dynamic

from touchstack.apps import messages
from touchstack.apps.bus import BusConfig, open_session
from touchstack.apps.node import DeviceNode
from touchstack.drivers import open_device
from touchstack.emulators.rig import Rig


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_camera_node_images_decode_independently(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{_free_port()}"
    img_t, info_t = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"
    dec_img = generate_dynamic(img_t, messages.message_definition(img_t))[img_t]
    dec_info = generate_dynamic(info_t, messages.message_definition(info_t))[info_t]
    got: queue.Queue[tuple[str, bytes]] = queue.Queue()
    with Rig("camera-test", seed=2, speed=None, device_dir=tmp_path / "dev") as rig:
        cam = open_device(dict(rig.ports_json()["camera"], width=640, height=480), name="camera")
        pub = open_session(BusConfig(listen=(ep,), multicast_scouting=False))
        sub = open_session(BusConfig(connect=(ep,), multicast_scouting=False))
        try:
            subs = [sub.declare_subscriber(f"touchstack/bench/camera/{s}",
                                           lambda smp: got.put((str(smp.key_expr), bytes(smp.payload))))
                    for s in ("depth", "camera_info")]
            with DeviceNode(pub, "bench", "camera", cam):
                seen: dict[str, bytes] = {}
                while len(seen) < 2:
                    key, data = got.get(timeout=60)
                    seen[key.rsplit("/", 1)[1]] = data
            for s in subs:
                s.undeclare()
        finally:
            pub.close()
            sub.close()
    img = dec_img(seen["depth"])
    info = dec_info(seen["camera_info"])
    assert (img.width, img.height) == (640, 480) and img.encoding in ("16UC1", "mono16")
    depth = np.frombuffer(bytes(img.data), dtype="<u2" if not img.is_bigendian else ">u2").reshape(480, 640)
    floor = depth[10:100, 10:100]
    assert abs(float(np.median(floor)) - 500) <= 2  # 0.5 m in millimetres
    assert (info.width, info.height) == (640, 480)
    assert abs(info.k[0] - 612.0) < 1e-6 and abs(info.k[4] - 611.0) < 1e-6
