"""CDR of every message type touchstack publishes or accepts, checked against an independent implementation:
mcap_ros2's own CDR reader/writer (mcap-ros2-support), never rosbags, which is what we encode with.

Our own types (tactile_msgs, touchstack_msgs) are decoded with schema text composed here from the shipped .msg files
and the well-known ROS 2 definitions of their dependencies, so a bug in rosbags' definition generator cannot hide
behind itself. Standard types use the schema text `touchstack record` writes into MCAP files.
"""

from __future__ import annotations

import math
import re
from importlib import resources
from typing import Any

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from touchstack.apps import mapping as mp
from touchstack.apps import messages as m
from touchstack.drivers.frames import (
    CameraIntrinsics,
    FingertipFrame,
    GripperState,
    PadGeometry,
    PressureFrame,
    RgbdFrame,
    ServoState,
    TactileFrame,
    TactileGeometry,
)

# ROS 2 definitions of the standard types our own .msg files depend on (from the ROS 2 interface packages)
STANDARD_DEPS = {
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "sensor_msgs/ChannelFloat32": "string name\nfloat32[] values",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Wrench": "geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque",
}


def _shipped(short: str) -> str | None:
    pkg, name = short.split("/")
    f = resources.files("touchstack.apps.msg").joinpath(pkg, f"{name}.msg")
    return f.read_text() if f.is_file() else None


def composed_schema(typename: str) -> str:
    """ros2msg schema text for one of our types: its .msg file, then every dependency as a MSG: section."""
    pkg, _, name = typename.split("/")
    order: list[str] = []
    texts: dict[str, str] = {}

    def visit(short: str) -> None:
        if short in texts:
            return
        text = _shipped(short) or STANDARD_DEPS[short]
        texts[short] = text
        order.append(short)
        own_pkg = short.split("/")[0]
        for line in text.splitlines():
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            ftype = re.sub(r"\[.*\]$", "", line.split()[0])
            if ftype[0].isupper():  # a type of the same package
                ftype = f"{own_pkg}/{ftype}"
            if "/" in ftype:
                visit(ftype)

    visit(f"{pkg}/{name}")
    parts = [texts[order[0]]]
    for short in order[1:]:
        parts.append("=" * 80 + f"\nMSG: {short}\n{texts[short]}")
    return "\n".join(parts)


def schema_for(typename: str) -> str:
    return composed_schema(typename) if typename.split("/")[0] in ("tactile_msgs", "touchstack_msgs") \
        else m.message_definition(typename)


def plain_mcap(v: Any) -> Any:
    if hasattr(v, "__slots__") and hasattr(v, "_type"):
        return {k: plain_mcap(getattr(v, k)) for k in v.__slots__}
    if isinstance(v, (bytes, bytearray)):
        return list(v)
    if isinstance(v, (list, tuple)):
        return [plain_mcap(x) for x in v]
    return v


def same(a: Any, b: Any, path: str = "") -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), path
        for k in a:
            same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), path
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


# --- messages built from frames through the node's family mapping -------------------------------------------------

GEOM = TactileGeometry((PadGeometry("left", 7, 1, (0.0035, 0.0035), link="left_pad"),
                        PadGeometry("right", 2, 3, (0.0034, 0.0034))), "N")
K = CameraIntrinsics(4, 3, 615.2, 615.9, 2.1, 1.4, coeffs=(0.1, -0.2, 0.001, 0.002, 0.03))


def frame_cases() -> list[tuple[str, Any, Any]]:
    rng = np.random.default_rng(3)
    tactile = TactileFrame(12.345678901, 5, (rng.random((7, 1)) * 3, rng.random((2, 3))),
                           (rng.integers(0, 4096, (7, 1)), rng.integers(0, 4096, (2, 3))), GEOM)
    servo = ServoState(3.25, 1, (1, 2, 7), np.array([0.1, -1.2, 3.0]), np.array([0.0, 0.5, -0.25]),
                       np.array([0.1, -0.2, 0.0]), np.array([0.25, -0.5, 0.0]))
    pac_t = 7.0 + np.arange(22) * 1e-3
    finger = FingertipFrame(7.0, 3, 1, 1234.5, rng.normal(0, 50, 22), pac_t, 31.5, -0.02,
                            np.linspace(1e3, 2e3, 19), 2100, rng.integers(0, 4096, 22), 2900, 2048,
                            rng.integers(0, 4096, 19), missing=0)
    missing = FingertipFrame(7.5, 4, 0, float("nan"), np.array([np.nan, 1.0]), np.array([7.5, 7.501]), 30.0,
                             0.0, np.full(19, np.nan), -1, np.array([-1, 5]), 2900, 2048, np.full(19, -1),
                             missing=21)
    color = rng.integers(0, 256, (3, 4, 3), dtype=np.uint8)
    depth = rng.integers(0, 65535, (3, 4), dtype=np.uint16)
    return [
        ("gripper", GripperState(1.5, 0, 0.0421, -0.013, 4.5), None),
        ("servo_bus", servo, None),
        ("tactile_array", tactile, None),
        ("pressure", PressureFrame(2.0, 1, np.array([101325.0, -250.5]), np.array([2.5, 0.4]),
                                   np.array([8388607, -5]), np.array([2.0, 2.0125])), None),
        ("rgbd_camera", RgbdFrame(0.0333, 2, color, depth, 0.001, K), None),
        ("rgbd_camera", RgbdFrame(0.0666, 3, color, depth, 0.000125, K), None),
        ("fingertip", finger, None),
        ("fingertip", missing, None),
    ]


def other_cases() -> list[tuple[str, Any]]:
    contact = m.make("tactile_msgs/msg/TactileContact", header=m.header(1.0, "left_pad"), name="c0",
                     position=m.make("geometry_msgs/msg/Point", x=0.01, y=-0.002, z=0.0),
                     normal=m.make("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=1.0),
                     wrench=m.make("geometry_msgs/msg/Wrench", force=m.make("geometry_msgs/msg/Vector3", z=2.5)))
    return [
        ("tactile_msgs/msg/TactileContact", contact),
        ("tactile_msgs/msg/TactileContacts", m.make("tactile_msgs/msg/TactileContacts",
                                                    header=m.header(1.0, "left_pad"), contacts=[contact, contact])),
        ("touchstack_msgs/msg/Classification", m.make(
            "touchstack_msgs/msg/Classification", header=m.header(4.0, "biotac"), classifier="svm-mkl",
            labels=["hard", "soft", "squishy"], scores=m.array([0.9, -0.3, 0.1], "float64"),
            positive=m.array([True, False, True], "bool"), label="", confidence=0.9)),
        ("touchstack_msgs/msg/RegisterWrite", m.make("touchstack_msgs/msg/RegisterWrite", item="goal_position",
                                                     ids=m.array([1, 2], "uint8"), values=m.array([-5, 4095], "int64"))),
        ("geometry_msgs/msg/WrenchStamped", m.make(
            "geometry_msgs/msg/WrenchStamped", header=m.header(2.0, "wrist"),
            wrench=m.make("geometry_msgs/msg/Wrench", force=m.make("geometry_msgs/msg/Vector3", x=1.0, y=-2.0, z=3.0),
                          torque=m.make("geometry_msgs/msg/Vector3", x=0.1)))),
        ("std_msgs/msg/Float64", m.make("std_msgs/msg/Float64", data=-0.0125)),
        ("std_msgs/msg/Empty", m.make("std_msgs/msg/Empty")),
    ]


def all_messages() -> list[tuple[str, str, Any]]:
    out = []
    for family, frame, _ in frame_cases():
        for stream, typename, msg in mp.frame_messages(frame, family, mp.Context("dev", serial="BT-0042")):
            out.append((f"{family}.{stream}", typename, msg))
    out += [(t.rsplit("/", 1)[-1], t, msg) for t, msg in other_cases()]
    return out


CASES = all_messages()


def test_every_used_type_is_covered() -> None:
    covered = {t for _, t, _ in CASES} | {"diagnostic_msgs/msg/DiagnosticArray"}  # health: tested in test_bus_node
    assert set(mp.used_types()) <= covered


@pytest.mark.parametrize("label, typename, msg", CASES, ids=[c[0] for c in CASES])
def test_rosbags_encode_mcap_ros2_decode(label: str, typename: str, msg: Any) -> None:
    data = m.encode(msg, typename)
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation header
    theirs = generate_dynamic(typename, schema_for(typename))[typename](data)
    same(m.to_plain(msg), plain_mcap(theirs))


@pytest.mark.parametrize("label, typename, msg", CASES, ids=[c[0] for c in CASES])
def test_mcap_ros2_encode_rosbags_decode(label: str, typename: str, msg: Any) -> None:
    plain = m.to_plain(msg)
    data = serialize_dynamic(typename, schema_for(typename))[typename](plain)
    assert bytes(data) == m.encode(msg, typename)  # byte-identical, alignment and padding included
    same(plain, m.to_plain(m.decode(bytes(data), typename)))


def test_our_schema_text_agrees_with_the_msg_files() -> None:
    """What `record` writes into MCAP (rosbags-generated) decodes our types exactly like the .msg files do."""
    for label, typename, msg in CASES:
        if typename.split("/")[0] not in ("tactile_msgs", "touchstack_msgs"):
            continue
        data = m.encode(msg, typename)
        a = generate_dynamic(typename, m.message_definition(typename))[typename](data)
        b = generate_dynamic(typename, composed_schema(typename))[typename](data)
        same(plain_mcap(a), plain_mcap(b), label)


def test_mapping_values() -> None:
    """The family mapping puts the frame's values, units and device time where the ROS conventions expect them."""
    by: dict[str, Any] = {}
    for label, _, msg in CASES:
        by.setdefault(label, msg)
    js = by["gripper.joint_states"]
    assert (js.position[0], js.velocity[0], js.effort[0]) == (0.0421, -0.013, 4.5)
    assert (js.header.stamp.sec, js.header.stamp.nanosec) == (1, 500_000_000)
    ts = by["tactile_array.tactile"]
    assert [s.name for s in ts.sensors] == ["dev_left", "dev_right"]
    assert ts.header.frame_id == "left_pad" and len(ts.sensors[1].values) == 6
    assert m.time_s(ts.header.stamp) == pytest.approx(12.345678901, abs=1e-9)
    depth_mm = [msg for label, t, msg in CASES if label == "rgbd_camera.depth"]
    assert [d.encoding for d in depth_mm] == ["16UC1", "32FC1"]
    d32 = np.frombuffer(bytes(depth_mm[1].data), dtype="<f4").reshape(3, 4)
    f = frame_cases()[5][1]
    assert np.allclose(d32, f.depth_raw * 0.000125)
    info = by["rgbd_camera.camera_info"]
    assert info.distortion_model == "plumb_bob" and list(info.k) == [615.2, 0, 2.1, 0, 615.9, 1.4, 0, 0, 1]
    hand = by["fingertip.biotac"]
    assert hand.bt_data[0].bt_position == 1 and hand.bt_data[0].bt_serial == "BT-0042"
    assert list(hand.bt_data[0].pac_time_offset_ns[:3]) == [0, 1_000_000, 2_000_000]
    gone = [msg for label, _, msg in CASES if label == "fingertip.biotac"][1].bt_data[0]
    assert gone.pdc_data == -1 and math.isnan(gone.pdc_pa) and gone.missing == 21
    assert [label for label, _, _ in CASES if label.startswith("pressure.")] == ["pressure.pressure_0",
                                                                                 "pressure.pressure_1"]


def test_register_definition_from_schema_text() -> None:
    """A client without our .msg files learns a type from the ros2msg text a node serves (echo/record do this)."""
    text = ("labx_msgs/Inner[] items\nstd_msgs/Header header\n" + "=" * 80 + "\nMSG: labx_msgs/Inner\n"
            "string tag\nfloat64[3] xyz\n" + "=" * 80 + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\n"
            "string frame_id\n")
    assert not m.known("labx_msgs/msg/Probe")
    m.register_definition("labx_msgs/msg/Probe", text)
    assert m.known("labx_msgs/msg/Probe") and m.known("labx_msgs/msg/Inner")
    inner = m.make("labx_msgs/msg/Inner", tag="a", xyz=m.array([1.0, 2.0, 3.0], "float64"))
    msg = m.make("labx_msgs/msg/Probe", items=[inner], header=m.header(2.5, "f"))
    data = m.encode(msg, "labx_msgs/msg/Probe")
    theirs = generate_dynamic("labx_msgs/msg/Probe", text)["labx_msgs/msg/Probe"](data)
    assert theirs.items[0].xyz == [1.0, 2.0, 3.0] and theirs.header.stamp.sec == 2


def test_decode_rejects_garbage() -> None:
    with pytest.raises(m.ProtocolError, match="not valid CDR of sensor_msgs/msg/JointState"):
        m.decode(b"\x00\x01\x00\x00\xff\xff\xff\x7f", "sensor_msgs/msg/JointState")
    with pytest.raises(m.ProtocolError, match="unknown message type 'nope/msg/X'"):
        m.decode(b"", "nope/msg/X")


def test_every_shipped_msg_file_is_registered() -> None:
    assert set(m.shipped_types()) == {
        "tactile_msgs/msg/TactileState", "tactile_msgs/msg/TactileContact", "tactile_msgs/msg/TactileContacts",
        "touchstack_msgs/msg/BioTacData", "touchstack_msgs/msg/BioTacHand", "touchstack_msgs/msg/Classification",
        "touchstack_msgs/msg/RegisterWrite"}
    assert all(m.known(t) and m.type_hash(t).startswith("RIHS01_") for t in m.shipped_types())


def test_format_yaml_like_ros2_topic_echo() -> None:
    status = m.make("diagnostic_msgs/msg/DiagnosticStatus", level=1, name="touchstack/lab/g", values=[
        m.make("diagnostic_msgs/msg/KeyValue", key="drops", value="3")])
    arr = m.make("diagnostic_msgs/msg/DiagnosticArray", header=m.header(1.25, "g"), status=[status])
    assert m.format_yaml(arr) == "\n".join([
        "header:", "  stamp:", "    sec: 1", "    nanosec: 250000000", "  frame_id: g",
        "status:", "- level: 1", "  name: touchstack/lab/g", "  message: ''", "  hardware_id: ''", "  values:",
        "  - key: drops", "    value: '3'"])
    assert "OK" not in m.to_plain(status)  # constants are not fields
    ch = m.make("sensor_msgs/msg/ChannelFloat32", name="p", values=m.array(np.arange(40) * 0.1, "float32"))
    text = m.format_yaml(ch)
    assert text.startswith("name: p\nvalues: [0.0, 0.1, 0.2, 0.3") and text.endswith("3.1, ... (40 items)]")
    assert len(m.format_yaml(ch, max_items=None).split(",")) == 40
