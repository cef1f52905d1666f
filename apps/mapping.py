"""Frames → ROS 2 messages and bus commands → driver calls, per device family. The one place that says what a device
node publishes and accepts; docs/bus.md restates it as a table.

==================  =====================================================  =================================
family              streams (``touchstack/<rig>/<device>/<stream>``)        commands (``.../cmd/<name>``)
==================  =====================================================  =================================
gripper             joint_states  sensor_msgs/JointState (m, m/s, N)       position, velocity, effort, close,
                                                                           effort_limit (std_msgs/Float64); open, stop
                                                                           (std_msgs/Empty)
servo_bus           joint_states  sensor_msgs/JointState (rad, rad/s, Nm)  write (touchstack_msgs/RegisterWrite)
tactile_array       tactile, tactile_raw  tactile_msgs/TactileState        tare (std_msgs/Empty)
pressure            pressure_<i>  sensor_msgs/FluidPressure (Pa), one      tare (std_msgs/Empty)
                    stream per channel
rgbd_camera         color, depth  sensor_msgs/Image; camera_info           —
                    sensor_msgs/CameraInfo
fingertip           biotac  touchstack_msgs/BioTacHand                      —
==================  =====================================================  =================================

Every header.stamp is the frame's *device* time (builtin_interfaces/Time since the device's epoch), never host time;
header.frame_id is the device name (tactile: the pad's link when the driver names one).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from touchstack.drivers.base import Device
from touchstack.drivers.frames import (
    FingertipFrame,
    Frame,
    GripperState,
    PressureFrame,
    RgbdFrame,
    ServoState,
    TactileFrame,
    TactileGeometry,
)
from touchstack.drivers.interfaces import Gripper, PressureChannels, RgbdCamera, ServoBus

from . import messages as m

JOINT_STATE = "sensor_msgs/msg/JointState"
TACTILE_STATE = "tactile_msgs/msg/TactileState"
FLUID_PRESSURE = "sensor_msgs/msg/FluidPressure"
IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
BIOTAC_HAND = "touchstack_msgs/msg/BioTacHand"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"
FLOAT64 = "std_msgs/msg/Float64"
EMPTY = "std_msgs/msg/Empty"
REGISTER_WRITE = "touchstack_msgs/msg/RegisterWrite"


@dataclass(frozen=True)
class StreamSpec:
    name: str
    typename: str
    doc: str


@dataclass(frozen=True)
class CommandSpec:
    name: str
    typename: str
    doc: str
    run: Callable[[Any, Any], str]  # (driver, decoded message) -> reply text


@dataclass(frozen=True)
class Context:
    """What a conversion needs beyond the frame: the device's name and its (fixed) description."""

    device: str
    serial: str = ""


#: (stream name, type name, message) triples produced from one frame
Messages = list[tuple[str, str, Any]]


@dataclass(frozen=True)
class FamilyMapping:
    streams: Callable[[Any, str], tuple[StreamSpec, ...]]  # (driver, device name) -> streams it publishes
    convert: Callable[[Any, Context], Messages]  # (frame, context) -> messages
    commands: tuple[CommandSpec, ...] = ()
    #: (driver, device name) -> extra info for the queryable (e.g. pad geometry)
    describe: Callable[[Any, str], dict[str, Any]] = lambda dev, name: {}


# --- gripper ------------------------------------------------------------------------------------------------------

def gripper_messages(f: GripperState, ctx: Context) -> Messages:
    js = m.make(JOINT_STATE, header=m.header(f.device_time_s, ctx.device), name=[f"{ctx.device}_opening"],
                position=m.array([f.position_m], "float64"), velocity=m.array([f.velocity_m_s], "float64"),
                effort=m.array([f.effort_n], "float64"))
    return [("joint_states", JOINT_STATE, js)]


def _close(g: Gripper[Any], msg: Any) -> str:
    effort = float(msg.data)
    g.close_jaws(None if math.isnan(effort) else effort)
    return "closing"


def _describe_gripper(g: Gripper[Any], name: str) -> dict[str, Any]:
    lim = g.limits
    return {"limits": {"min_position_m": lim.min_position_m, "max_position_m": lim.max_position_m,
                       "max_velocity_m_s": lim.max_velocity_m_s, "max_effort_n": lim.max_effort_n}}


GRIPPER_COMMANDS = (
    CommandSpec("position", FLOAT64, "move to this opening (m)",
                lambda g, msg: (g.command_position(float(msg.data)), "moving")[1]),
    CommandSpec("velocity", FLOAT64, "move at this opening rate (m/s, negative closes)",
                lambda g, msg: (g.command_velocity(float(msg.data)), "moving")[1]),
    CommandSpec("effort", FLOAT64, "squeeze with this grip force (N)",
                lambda g, msg: (g.command_effort(float(msg.data)), "squeezing")[1]),
    CommandSpec("close", FLOAT64, "close with this grip force (N); NaN means the gripper's max_effort_n", _close),
    CommandSpec("effort_limit", FLOAT64, "cap the grip force of every following motion (N)",
                lambda g, msg: (g.set_effort_limit(float(msg.data)), "limited")[1]),
    CommandSpec("open", EMPTY, "open fully", lambda g, msg: (g.open_jaws(), "opening")[1]),
    CommandSpec("stop", EMPTY, "stop moving", lambda g, msg: (g.stop_motion(), "stopped")[1]),
)


# --- servo bus ------------------------------------------------------------------------------------------------------

def servo_messages(f: ServoState, ctx: Context) -> Messages:
    js = m.make(JOINT_STATE, header=m.header(f.device_time_s, ctx.device),
                name=[f"{ctx.device}_id{i}" for i in f.ids], position=m.array(f.position_rad, "float64"),
                velocity=m.array(f.velocity_rad_s, "float64"), effort=m.array(f.effort_nm, "float64"))
    return [("joint_states", JOINT_STATE, js)]


def _register_write(bus: ServoBus[Any], msg: Any) -> str:
    ids = [int(i) for i in msg.ids]
    values = [int(v) for v in msg.values]
    if not ids or len(ids) != len(values):
        raise ValueError(f"RegisterWrite needs one value per id (got {len(ids)} ids, {len(values)} values)")
    if len(ids) == 1:
        bus.write(ids[0], str(msg.item), values[0])
    else:
        bus.sync_write(str(msg.item), dict(zip(ids, values)))
    return f"wrote {msg.item} to {len(ids)} servo(s)"


# --- tactile arrays -------------------------------------------------------------------------------------------------

def tactile_messages(f: TactileFrame, ctx: Context) -> Messages:
    names = [f"{ctx.device}_{p.name}" for p in f.geometry.pads]
    frame_id = f.geometry.pads[0].link if f.geometry.pads and f.geometry.pads[0].link else ctx.device
    out: Messages = []
    for stream, arrays in (("tactile", f.values), ("tactile_raw", f.raw)):
        sensors = [m.make("sensor_msgs/msg/ChannelFloat32", name=n, values=m.array(a, "float32"))
                   for n, a in zip(names, arrays)]
        out.append((stream, TACTILE_STATE,
                    m.make(TACTILE_STATE, header=m.header(f.device_time_s, frame_id), sensors=sensors)))
    return out


def geometry_info(g: TactileGeometry, device: str) -> dict[str, Any]:
    """Pad geometry as the info queryable serves it; ``channel`` is the ChannelFloat32 name in TactileState."""
    return {"units": g.units, "raw_units": "counts", "layout": "row-major (rows x cols)",
            "pads": [{"channel": f"{device}_{p.name}", "name": p.name, "rows": p.rows, "cols": p.cols,
                      "pitch_m": list(p.pitch_m), "link": p.link, "origin_m": list(p.origin_m)} for p in g.pads]}


# --- pressure channels ----------------------------------------------------------------------------------------------

def pressure_messages(f: PressureFrame, ctx: Context) -> Messages:
    """One FluidPressure per channel. fluid_pressure is the driver's value (gauge or differential, as the sensor
    measures); sensor_msgs documents absolute pressure, so consumers needing absolute add the ambient pressure."""
    out: Messages = []
    for i, pa in enumerate(np.asarray(f.pressure_pa, dtype=np.float64)):
        t = float(f.channel_time_s[i]) if len(f.channel_time_s) > i else f.device_time_s
        out.append((f"pressure_{i}", FLUID_PRESSURE,
                    m.make(FLUID_PRESSURE, header=m.header(t, f"{ctx.device}_{i}"), fluid_pressure=float(pa),
                           variance=0.0)))
    return out


def _pressure_streams(dev: PressureChannels[Any], name: str) -> tuple[StreamSpec, ...]:
    return tuple(StreamSpec(f"pressure_{i}", FLUID_PRESSURE, f"channel {i} pressure (Pa)")
                 for i in range(dev.channel_count))


# --- RGB-D camera ---------------------------------------------------------------------------------------------------

#: REP 118: 16UC1 depth is millimetres; any other depth scale is published as 32FC1 metres
_MM = 0.001


def camera_info_msg(f: RgbdFrame, frame_id: str) -> Any:
    k = f.intrinsics
    exact = k.model == "brown_conrady" or not any(k.coeffs)
    return m.make(CAMERA_INFO, header=m.header(f.device_time_s, frame_id), height=k.height, width=k.width,
                  distortion_model="plumb_bob" if exact else k.model, d=m.array(k.coeffs, "float64"),
                  k=m.array([k.fx, 0, k.ppx, 0, k.fy, k.ppy, 0, 0, 1], "float64"),
                  r=m.array(np.eye(3), "float64"),
                  p=m.array([k.fx, 0, k.ppx, 0, 0, k.fy, k.ppy, 0, 0, 0, 1, 0], "float64"))


def rgbd_messages(f: RgbdFrame, ctx: Context) -> Messages:
    hdr = m.header(f.device_time_s, ctx.device)
    h, w = f.color.shape[:2]
    color = m.make(IMAGE, header=hdr, height=h, width=w, encoding="rgb8", is_bigendian=0, step=w * 3,
                   data=m.array(f.color, "uint8"))
    dh, dw = f.depth_raw.shape[:2]
    if abs(f.depth_scale_m - _MM) <= 1e-6 * _MM:  # devices report the scale as float32 (0.0010000000475)
        depth_bytes, enc, step = f.depth_raw.astype("<u2").tobytes(), "16UC1", dw * 2
    else:
        depth_bytes, enc, step = f.depth_m().astype("<f4").tobytes(), "32FC1", dw * 4
    depth = m.make(IMAGE, header=hdr, height=dh, width=dw, encoding=enc, is_bigendian=0, step=step,
                   data=np.frombuffer(depth_bytes, dtype=np.uint8).copy())
    return [("color", IMAGE, color), ("depth", IMAGE, depth), ("camera_info", CAMERA_INFO,
                                                              camera_info_msg(f, ctx.device))]


def _describe_camera(cam: RgbdCamera[Any], name: str) -> dict[str, Any]:
    k = cam.intrinsics
    return {"depth_scale_m": cam.depth_scale_m, "intrinsics": {
        "width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "ppx": k.ppx, "ppy": k.ppy, "model": k.model,
        "coeffs": list(k.coeffs)}}


# --- multimodal fingertips --------------------------------------------------------------------------------------------

def biotac_data(f: FingertipFrame, serial: str = "") -> Any:
    offsets = np.round((np.asarray(f.pac_time_s, dtype=np.float64) - f.device_time_s) * 1e9)
    return m.make("touchstack_msgs/msg/BioTacData", bt_serial=serial, bt_position=f.sensor,
                  tdc_data=f.raw_tdc, tac_data=f.raw_tac, pdc_data=f.raw_pdc,
                  pac_data=m.array(f.raw_pac, "int32"), electrode_data=m.array(f.raw_electrodes, "int32"),
                  pdc_pa=f.pdc_pa, pac_pa=m.array(f.pac_pa, "float64"), tdc_c=f.tdc_c, tac_c_s=f.tac_c_s,
                  electrodes_ohm=m.array(f.electrodes_ohm, "float64"),
                  pac_time_offset_ns=m.array(np.nan_to_num(offsets), "int64"), missing=f.missing)


def fingertip_messages(f: FingertipFrame, ctx: Context) -> Messages:
    hand = m.make(BIOTAC_HAND, header=m.header(f.device_time_s, ctx.device), hand_id=ctx.device,
                  bt_data=[biotac_data(f, ctx.serial)])
    return [("biotac", BIOTAC_HAND, hand)]


# --- the table ------------------------------------------------------------------------------------------------------

def _fixed(*specs: StreamSpec) -> Callable[[Any, str], tuple[StreamSpec, ...]]:
    return lambda dev, name: specs


_TARE = CommandSpec("tare", EMPTY, "take the present reading as zero", lambda d, msg: (d.tare(), "tared")[1])

MAPPINGS: dict[str, FamilyMapping] = {
    "gripper": FamilyMapping(
        _fixed(StreamSpec("joint_states", JOINT_STATE, "opening (m), rate (m/s), grip force (N)")),
        gripper_messages, GRIPPER_COMMANDS, _describe_gripper),
    "servo_bus": FamilyMapping(
        _fixed(StreamSpec("joint_states", JOINT_STATE, "per servo: position (rad), velocity (rad/s), torque (Nm)")),
        servo_messages,
        (CommandSpec("write", REGISTER_WRITE, "write a control-table item (sync write for several ids)",
                     _register_write),)),
    "tactile_array": FamilyMapping(
        _fixed(StreamSpec("tactile", TACTILE_STATE, "taxel values per pad in the geometry's units"),
               StreamSpec("tactile_raw", TACTILE_STATE, "raw taxel counts per pad")),
        tactile_messages, (_TARE,),
        lambda dev, name: {"geometry": geometry_info(dev.geometry, name)}),
    "pressure": FamilyMapping(_pressure_streams, pressure_messages, (_TARE,),
                              lambda dev, name: {"channels": dev.channel_count}),
    "rgbd_camera": FamilyMapping(
        _fixed(StreamSpec("color", IMAGE, "rgb8"), StreamSpec("depth", IMAGE, "16UC1 mm (or 32FC1 m), aligned to color"),
               StreamSpec("camera_info", CAMERA_INFO, "color intrinsics")),
        rgbd_messages, (), _describe_camera),
    "fingertip": FamilyMapping(
        _fixed(StreamSpec("biotac", BIOTAC_HAND, "one BioTacData per frame (pdc, pac, tdc, tac, electrodes)")),
        fingertip_messages, (), lambda dev, name: {"sensors": list(dev.sensors)}),
}


def mapping_for(device: Device[Any]) -> FamilyMapping:
    family = getattr(device, "family", "")
    try:
        return MAPPINGS[family]
    except KeyError:
        raise TypeError(f"{device.type_name}: family {family!r} has no bus mapping; known: {', '.join(MAPPINGS)}") \
            from None


def frame_messages(frame: Frame, family: str, ctx: Context) -> Messages:
    return MAPPINGS[family].convert(frame, ctx)


def used_types() -> Sequence[str]:
    """Every message type a node may publish or accept (the info queryable serves their definitions)."""
    return (JOINT_STATE, TACTILE_STATE, FLUID_PRESSURE, IMAGE, CAMERA_INFO, BIOTAC_HAND, DIAGNOSTICS, FLOAT64, EMPTY,
            REGISTER_WRITE)


__all__ = ["MAPPINGS", "CommandSpec", "Context", "FamilyMapping", "StreamSpec", "frame_messages", "mapping_for"]
