"""Emulated Dynamixel servos on one half-duplex bus (``dynamixel-bus``), served on a pty like a U2D2 / USB2Dynamixel.

Each servo is a control table (the driver's data files) with the firmware's rules — EEPROM writable only with torque
off (2.0) or while unlocked (1.0), read-only items, ranges and limits, all-or-nothing writes, REG_WRITE/ACTION,
reboot, factory reset, status return level and return delay — and a motor: a profile generator (profile velocity and
acceleration, or 1.0's moving speed and goal acceleration) feeding a position loop whose output is capped by the
torque limit and the supply voltage, driving pybullet joints of the scene through a transmission. Present load is the
motor torque pybullet applied; temperature integrates the copper losses; voltage droops with the bus current;
overload, overheating and voltage errors raise the hardware-error flags and shut the motor down as ``shutdown`` says.

Options (rig file ``[devices.NAME]``): ``protocol`` (2.0 / 1.0), ``baud``, ``model`` ("MX-28", "XM430-W350"),
``ids`` ([1, 2, 3]), ``usb_latency_s``, and per servo ``[devices.NAME.servos.ID]`` ``joints = ["jaw_l", "jaw_r"]``
(joint names of a scene body), ``ratio`` (joint travel per servo radian: m/rad for prismatic, rad/rad for revolute;
negative reverses) and ``zero_raw`` (the servo position where the joints are at 0). A servo without joints drives a
bare horn of its own (a revolute pybullet link with ``horn_inertia_kg_m2``), as on a bench.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pybullet as p

from touchstack.drivers.dynamixel import codec as c
from touchstack.drivers.dynamixel.tables import ControlTable, Item, table_for_model

from .device import DeviceEmulator, EmulatorContext, StreamChannel
from .registry import register_emulator

_PHYS = tomllib.loads((Path(__file__).parent / "dynamixel_servo.toml").read_text())
RPM = 2 * math.pi / 60


# --- joints ----------------------------------------------------------------------------------------------------

class JointBinding:
    """The pybullet joints one servo drives. Joint travel q = ratio · (θ − θ_zero) for every joint (a linkage moving
    both jaws alike); the motor torque is ratio · Σ joint force."""

    def __init__(self, client: int, body: int, joints: Sequence[int], ratio: float) -> None:
        if ratio == 0:
            raise ValueError("transmission ratio must be non-zero")
        self.client, self.body, self.joints, self.ratio = client, body, list(joints), ratio
        for j in self.joints:  # release pybullet's default velocity motor: we are the motor
            p.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, targetVelocity=0, force=0, physicsClientId=client)

    def state(self) -> tuple[float, float, float]:
        """(joint-side travel mean, its rate, servo-side torque from the applied joint forces)."""
        st = p.getJointStates(self.body, self.joints, physicsClientId=self.client)
        q = sum(s[0] for s in st) / len(st)
        qd = sum(s[1] for s in st) / len(st)
        torque = self.ratio * sum(s[3] for s in st)
        return q, qd, torque

    def drive(self, omega_rad_s: float, max_torque_nm: float) -> None:
        force = max(0.0, max_torque_nm) / abs(self.ratio) / len(self.joints)
        for j in self.joints:
            p.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, targetVelocity=omega_rad_s * self.ratio,
                                    force=force, physicsClientId=self.client)


def find_joints(client: int, names: Sequence[str]) -> tuple[int, list[int]]:
    """The body holding every joint in ``names`` and their indices (the scene's gripper, found by joint names)."""
    for b in range(p.getNumBodies(physicsClientId=client)):
        body = p.getBodyUniqueId(b, physicsClientId=client)
        idx = {p.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
               for j in range(p.getNumJoints(body, physicsClientId=client))}
        if all(n in idx for n in names):
            return body, [idx[n] for n in names]
    raise ValueError(f"no body in the scene has joints {list(names)}; check the rig's servos.<id>.joints and the "
                     "scene's gripper")


def bench_horn(client: int, index: int, inertia_kg_m2: float) -> JointBinding:
    """A servo on the bench: a fixed base with one revolute horn link (a disc of the given inertia)."""
    r = 0.02
    mass = 2 * inertia_kg_m2 / (r * r)
    col = p.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=0.003, physicsClientId=client)
    body = p.createMultiBody(baseMass=0, basePosition=[5.0 + 0.2 * index, 5.0, 0.1],
                             linkMasses=[mass], linkCollisionShapeIndices=[col], linkVisualShapeIndices=[-1],
                             linkPositions=[[0, 0, 0.02]], linkOrientations=[[0, 0, 0, 1]],
                             linkInertialFramePositions=[[0, 0, 0]], linkInertialFrameOrientations=[[0, 0, 0, 1]],
                             linkParentIndices=[0], linkJointTypes=[p.JOINT_REVOLUTE], linkJointAxis=[[0, 0, 1]],
                             physicsClientId=client)
    p.changeDynamics(body, 0, linearDamping=0, angularDamping=0, jointDamping=1e-4, physicsClientId=client)
    return JointBinding(client, body, [0], 1.0)


# --- one servo ------------------------------------------------------------------------------------------------

@dataclass
class _Profile:
    pos_rad: float = 0.0
    vel_rad_s: float = 0.0
    active: bool = False


@dataclass
class ServoModel:
    """One servo: its register memory, the firmware's rules and its motor."""

    table: ControlTable
    joint: JointBinding
    zero_raw: int = 2048
    phys: dict[str, Any] = field(default_factory=dict)
    ambient_c: float = 25.0

    def __repr__(self) -> str:
        return f"ServoModel({self.table.model} P{self.protocol}.0 id {self.get('id')})"

    def __post_init__(self) -> None:
        self._cache: dict[str, Item] = {}
        self._stale = False  # present-value registers are written when something reads them, not every step
        self._t_s = 0.0
        self.protocol = self.table.protocol
        self.mem = self.table.initial_memory()
        self.temp_c = self.ambient_c
        self.voltage_v = 12.0
        self.voltage_reading_v = 12.0
        self.hw_error = 0  # 2.0 Hardware Error Status bits (1.0: the matching status bits)
        self.overload_s = 0.0
        self.current_a = 0.0
        self.prof = _Profile()
        self.registered: tuple[int, bytes] | None = None
        self.locked = False  # 1.0 Lock (47)
        self.torque_nm = 0.0
        self.theta = 0.0
        self.omega = 0.0
        self._sense()
        self.set("goal_position", self.raw_position())
        self.prof.pos_rad = self.theta

    # -- registers --------------------------------------------------------------------------------------------
    def _item(self, name: str) -> Item:
        it = self._cache.get(name)
        if it is None:
            it = self._cache[name] = self.table.item(name)
        return it

    def has(self, name: str) -> bool:
        return self.table.has(name)

    def get(self, name: str) -> int:
        it = self._cache.get(name) or self._item(name)
        if self._stale and it.access == "R":
            self._publish(self._t_s)
        return it.decode(int.from_bytes(self.mem[it.address:it.address + it.size], "little"))

    def set(self, name: str, value: int) -> None:
        it = self._item(name)
        self.mem[it.address:it.address + it.size] = it.encode(int(value)).to_bytes(it.size, "little")

    @property
    def id(self) -> int:
        return self.get("id")

    @property
    def torque_on(self) -> bool:
        return self.get("torque_enable") == 1

    def return_delay_s(self) -> float:
        return self.get("return_delay_time") * 2e-6

    def status_level(self) -> int:
        return self.get("status_return_level")

    def baud_bps(self) -> int:
        return self.table.baud_bps(self.get("baud_rate"))

    # -- errors as the status byte carries them ----------------------------------------------------------------
    def status_error(self, number: int = 0, bits1: int = 0) -> int:
        if self.protocol == 2:
            return number | (c.ALERT_BIT if self.hw_error else 0)
        e = bits1
        if self.hw_error & 0x01:
            e |= c.Error1.INPUT_VOLTAGE
        if self.hw_error & 0x04:
            e |= c.Error1.OVERHEATING
        if self.hw_error & 0x20:
            e |= c.Error1.OVERLOAD
        return e

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """(error byte, data). Unused addresses inside the table read 0, as on the servo."""
        if address + length > len(self.mem) or length == 0:
            return self._err(c.Error2.ACCESS, c.Error1.RANGE), b""
        if self._stale:
            self._publish(self._t_s)
        return self.status_error(), bytes(self.mem[address:address + length])

    def _err(self, number: int, bits1: int) -> int:
        return self.status_error(number, bits1)

    def write(self, address: int, data: bytes) -> int:
        """Apply a WRITE atomically; the status error byte (0: done)."""
        end = address + len(data)
        touched: list[Item] = []
        for a in range(address, end):
            it = self._item_at(a)
            if it is None:
                if self.protocol == 2:
                    return self._err(c.Error2.ACCESS, 0)
                continue
            if it not in touched:
                touched.append(it)
        new: dict[str, int] = {}
        for it in touched:
            if it.address < address or it.address + it.size > end:
                return self._err(c.Error2.DATA_LENGTH, c.Error1.RANGE)
            if not it.writable:
                return self._err(c.Error2.ACCESS, c.Error1.RANGE)
            if it.area == "EEPROM":
                if self.protocol == 2 and self.torque_on:
                    return self._err(c.Error2.ACCESS, 0)
                if self.protocol == 1 and self.locked:
                    return self._err(0, c.Error1.RANGE)
            off = it.address - address
            new[it.name] = it.decode(int.from_bytes(data[off:off + it.size], "little"))
        limits = {n: self.get(n) for n in self._limit_refs()}
        limits.update({k: v for k, v in new.items() if k in limits})
        for name, v in new.items():
            it = self._item(name)
            lo_s, hi_s = it.min if isinstance(it.min, int) else None, it.max if isinstance(it.max, int) else None
            if (lo_s is not None and v < lo_s) or (hi_s is not None and v > hi_s):
                return self._err(c.Error2.DATA_RANGE, c.Error1.RANGE)
            lo, hi = self.table.bounds(name, limits)
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                return self._err(c.Error2.DATA_LIMIT, c.Error1.RANGE)
            if self.protocol == 1 and it is self.table.role("goal_position") and self._joint_mode1():
                cw, ccw = self.get("cw_angle_limit"), self.get("ccw_angle_limit")
                if not cw <= v <= ccw:
                    return self._err(0, c.Error1.ANGLE_LIMIT)
        te = self.table.role("torque_enable")
        if te is not None and new.get(te.name) == 1 and self.hw_error and self.protocol == 2:
            return self._err(c.Error2.RESULT_FAIL, 0)  # shut down: torque stays off until a reboot
        was_on = self.torque_on
        for name, v in new.items():
            self.set(name, v)
        if "lock" in new and new["lock"] == 1:
            self.locked = True
        if te is not None and te.name in new:
            if self.torque_on and not was_on:
                self.prof = _Profile(self.theta, 0.0, False)
                if self.protocol == 1 and self.hw_error & 0x20:
                    self.hw_error &= ~0x20  # 1.0: re-enabling torque clears the overload alarm
        gp = self.table.role("goal_position")
        if gp is not None and gp.name in new:
            self.prof.active = True
        return self.status_error()

    def _item_at(self, address: int) -> Item | None:
        for it in self.table.items.values():
            if it.address <= address < it.address + it.size:
                return it
        return None

    def _limit_refs(self) -> set[str]:
        refs = {b.lstrip("-") for it in self.table.items.values() for b in (it.min, it.max) if isinstance(b, str)}
        if self.has("operating_mode"):
            refs.add("operating_mode")
        return refs

    def _joint_mode1(self) -> bool:
        cw, ccw = self.get("cw_angle_limit"), self.get("ccw_angle_limit")
        return not (cw == 0 and ccw == 0) and not (cw == 4095 and ccw == 4095)

    def reboot(self) -> None:
        """Power cycle: RAM to initial values, errors cleared, EEPROM kept."""
        eeprom = bytes(self.mem[:self.table.eeprom_end])
        self.mem = self.table.initial_memory()
        self.mem[:self.table.eeprom_end] = eeprom
        self.hw_error = 0
        self.overload_s = 0.0
        self.locked = False
        self.registered = None
        self._sense()
        self.set("goal_position", self.raw_position())
        self.prof = _Profile(self.theta, 0.0, False)

    def factory_reset(self, option: int) -> None:
        keep_id, keep_baud = self.get("id"), self.get("baud_rate")
        self.mem = self.table.initial_memory()
        if self.protocol == 2 and option in (c.RESET_EXCEPT_ID, c.RESET_EXCEPT_ID_BAUD):
            self.set("id", keep_id)
        if self.protocol == 2 and option == c.RESET_EXCEPT_ID_BAUD:
            self.set("baud_rate", keep_baud)
        self.reboot()

    # -- motor --------------------------------------------------------------------------------------------------
    def _theta_of(self, q: float) -> float:
        return q / self.joint.ratio

    def raw_position(self) -> int:
        return int(round(self.theta / self.table.position_scale_rad)) + self.zero_raw

    def _rad_of_raw(self, raw: float) -> float:
        return (raw - self.zero_raw) * self.table.position_scale_rad

    def _mode(self) -> str:
        if self.protocol == 1:
            return "position" if self._joint_mode1() else "velocity"
        m = self.get("operating_mode")
        return {0: "current", 1: "velocity", 3: "position", 4: "position", 5: "position", 16: "pwm"}.get(m, "position")

    def _limits(self) -> tuple[float, float]:
        """(profile velocity rad/s, profile acceleration rad/s²); inf = unlimited."""
        v_nl = float(self.table.facts["no_load_speed_rpm"]) * RPM * self.voltage_v / float(
            self.table.facts["rated_voltage_v"])
        vel_it = self._item("velocity_profile")
        v = self.get(vel_it.name) * vel_it.si_scale
        if self.protocol == 1 and vel_it.name == "moving_speed":
            v = (self.get(vel_it.name) & 0x3FF) * vel_it.si_scale
        v = v_nl if v == 0 else min(v, v_nl)
        acc_name = "profile_acceleration" if self.protocol == 2 else "goal_acceleration"
        a_it = self._item(acc_name)
        a = self.get(acc_name) * a_it.si_scale
        return v, (math.inf if a == 0 else a)

    def _cap_fraction(self) -> float:
        """The torque cap as a fraction of the stall torque."""
        if self.protocol == 1:
            return min(self.get("torque_limit"), self.get("max_torque")) / 1023.0
        if self.has("goal_current") and self.get("operating_mode") in (0, 5):
            return min(abs(self.get("goal_current")), self.get("current_limit")) * 0.00269 / float(
                self.table.facts["stall_current_a"])
        return min(abs(self.get("goal_pwm")), self.get("pwm_limit")) / 885.0

    def control(self, dt: float) -> None:
        """Before a physics step: profile → velocity command → joint motor with the torque cap."""
        stall = self.table.stall_torque_nm * self.voltage_v / float(self.table.facts["rated_voltage_v"])
        v_nl = float(self.table.facts["no_load_speed_rpm"]) * RPM * self.voltage_v / float(
            self.table.facts["rated_voltage_v"])
        if not self.torque_on:
            self.prof = _Profile(self.theta, 0.0, False)
            self.joint.drive(0.0, float(self.phys.get("backdrive_friction_nm", 0.05)))
            return
        mode = self._mode()
        cap = stall * max(0.0, min(1.0, self._cap_fraction()))
        if mode == "velocity":
            if self.protocol == 1:
                ms = self.get("moving_speed")
                w = (ms & 0x3FF) * self._item("moving_speed").si_scale * (-1 if ms & 0x400 else 1)
            else:
                w = self.get("goal_velocity") * self._item("goal_velocity").si_scale
            self.joint.drive(max(-v_nl, min(v_nl, w)), cap)
            return
        if mode in ("pwm", "current"):
            sign = 1.0 if (self.get("goal_pwm") if mode == "pwm" else self.get("goal_current")) >= 0 else -1.0
            self.joint.drive(sign * v_nl, cap)
            return
        goal = self._rad_of_raw(self.get("goal_position"))
        vmax, amax = self._limits()
        pr = self.prof
        d = goal - pr.pos_rad
        v_des = math.copysign(min(vmax, math.sqrt(2 * amax * abs(d)) if math.isfinite(amax) else vmax), d)
        if math.isfinite(amax):
            dv = max(-amax * dt, min(amax * dt, v_des - pr.vel_rad_s))
            pr.vel_rad_s += dv
        else:
            pr.vel_rad_s = v_des
        step = pr.vel_rad_s * dt
        if abs(step) >= abs(d) or abs(d) < 1e-9:
            pr.pos_rad, pr.vel_rad_s, pr.active = goal, 0.0, False
        else:
            pr.pos_rad += step
            pr.active = True
        gain = float(self.phys.get("position_gain_1_s", 60.0)) * self._gain_scale()
        w = pr.vel_rad_s + gain * (pr.pos_rad - self.theta)
        # a stiff velocity loop under the torque cap (pybullet's implicit joint motor: stable against contacts).
        # Known simplification: blocked with the goal beyond the stop it pushes at the cap at once, where the
        # firmware's proportional PWM would build up with the position error.
        self.joint.drive(max(-v_nl, min(v_nl, w)), cap)

    def _gain_scale(self) -> float:
        if self.protocol == 1:
            return max(self.get("p_gain"), 1) / 32.0
        default = self._item("position_p_gain").initial or 850
        return max(self.get("position_p_gain"), 1) / float(default)

    def sense(self, t_s: float, dt: float, supply_v: float, reading_noise_v: float = 0.0) -> None:
        """After a physics step: present values, heat, voltage and the error flags. ``supply_v`` drives the motor;
        the firmware's voltage reading (register, limit check) adds ``reading_noise_v`` to it."""
        self.voltage_v = supply_v
        self.voltage_reading_v = supply_v + reading_noise_v
        self._sense()
        stall = self.table.stall_torque_nm
        kt = stall / float(self.table.facts["stall_current_a"])
        self.current_a = abs(self.torque_nm) / kt
        r_wind = float(self.table.facts["rated_voltage_v"]) / float(self.table.facts["stall_current_a"])
        heat_w = self.current_a ** 2 * r_wind + float(self.phys.get("idle_power_w", 0.1))
        c_th = float(self.phys.get("thermal_capacity_j_k", 15.0))
        r_th = float(self.phys.get("thermal_resistance_k_w", 5.0))
        self.temp_c += dt * (heat_w - (self.temp_c - self.ambient_c) / r_th) / c_th
        rated = float(self.table.facts["rated_voltage_v"])
        if abs(self.torque_nm) >= float(self.phys.get("overload_fraction", 0.9)) * stall * supply_v / rated:
            self.overload_s += dt
        else:
            self.overload_s = 0.0
        err = self.hw_error
        if self.overload_s >= float(self.phys.get("overload_after_s", 2.0)):
            err |= 0x20
        if self.temp_c >= self.get("temperature_limit"):
            err |= 0x04
        elif self.protocol == 1:
            err &= ~0x04  # 1.0 reports the present condition
        vmin, vmax = self.get("min_voltage_limit") * 0.1, self.get("max_voltage_limit") * 0.1
        if not vmin <= self.voltage_reading_v <= vmax:
            err |= 0x01
        elif self.protocol == 1:
            err &= ~0x01
        self.hw_error = err
        self._t_s = t_s
        self._stale = True
        if err and err & self.get("shutdown") and self.torque_on:
            self.set("torque_enable", 0)
            if self.protocol == 1 and err & 0x20:
                self.set("torque_limit", 0)  # 1.0 overload shutdown: Torque Limit drops to 0

    def _sense(self) -> None:
        q, qd, tau = self.joint.state()
        self.theta, self.omega, self.torque_nm = self._theta_of(q), qd / self.joint.ratio, tau

    def _publish(self, t_s: float) -> None:
        self._stale = False
        t = self.table
        self.set("present_position", self.raw_position() if self.protocol == 2 else
                 max(0, min(4095, self.raw_position())))
        vel_it = t.item("present_velocity")
        self.set(vel_it.name, max(-1023, min(1023, vel_it.from_si(self.omega))))
        frac = self.torque_nm / t.stall_torque_nm
        if t.has("present_load"):
            lim = 1000 if self.protocol == 2 else 1023
            self.set("present_load", max(-lim, min(lim, int(round(frac * 1000)))))
        if t.has("present_current"):
            kt = t.stall_torque_nm / float(t.facts["stall_current_a"])
            self.set("present_current", int(round(self.torque_nm / kt / 0.00269)))
        volt_it = t.item("present_voltage")
        self.set(volt_it.name, int(round(self.voltage_reading_v * 10)))
        self.set("present_temperature", max(0, min(255, int(round(self.temp_c)))))
        if t.has("realtime_tick"):
            self.set("realtime_tick", int(t_s * 1000) % 32768)
        if self.protocol == 2:
            threshold = self.get("moving_threshold") * t.item("moving_threshold").si_scale
            moving = abs(self.omega) > threshold or self.prof.active
            self.set("moving", int(moving))
            in_pos = abs(self.get("goal_position") - self.get("present_position")) <= int(
                self.phys.get("in_position_window", 20))
            vmax, amax = self._limits()
            ptype = (0x30 if self.get("profile_velocity") and self.get("profile_acceleration") else
                     0x10 if self.get("profile_velocity") else 0x20 if self.get("profile_acceleration") else 0)
            self.set("moving_status", int(in_pos) | (0x02 if self.prof.active else 0) | ptype)
            self.set("position_trajectory", int(round(self.prof.pos_rad / t.position_scale_rad)) + self.zero_raw)
            self.set("velocity_trajectory", t.item("velocity_trajectory").from_si(self.prof.vel_rad_s))
            self.set("hardware_error_status", self.hw_error)
            pwm = 885.0 * self.torque_nm / (t.stall_torque_nm * max(self.voltage_v, 1.0) / float(
                t.facts["rated_voltage_v"]))
            self.set("present_pwm", int(max(-885, min(885, round(pwm)))))
        else:
            self.set("moving", int(self.prof.active or abs(self.omega) > 0.05))
            self.set("registered", int(self.registered is not None))
        if t.has("registered_instruction"):
            self.set("registered_instruction", int(self.registered is not None))


# --- the bus --------------------------------------------------------------------------------------------------

@register_emulator("dynamixel-bus")
class DynamixelBusEmulator(DeviceEmulator):
    driver_type = "dynamixel-bus"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        o = ctx.options
        self.protocol = int(float(o.get("protocol", 2.0)))
        if self.protocol not in (1, 2):
            raise ValueError(f"protocol must be 1.0 or 2.0, got {o.get('protocol')}")
        self.baud = int(o.get("baud", 57600))
        self.model = str(o.get("model", "MX-28"))
        self.table = table_for_model(self.model, self.protocol)
        self.usb_latency_s = float(o.get("usb_latency_s", 0.001))
        ids = [int(i) for i in o.get("ids", [1])]
        bus = dict(_PHYS["bus"])
        bus.update({k: o[k] for k in ("supply_v", "supply_resistance_ohm", "voltage_noise_v", "ambient_c") if k in o})
        self.bus_phys = bus
        phys = dict(_PHYS.get(self.table.model, {}))
        servos_cfg: Mapping[str, Any] = o.get("servos", {})
        self.servos: list[ServoModel] = []
        client = self.world.client
        for n, sid in enumerate(ids):
            cfg = dict(servos_cfg.get(str(sid), {}))
            if cfg.get("joints"):
                body, joints = find_joints(client, [str(j) for j in cfg["joints"]])
                binding = JointBinding(client, body, joints, float(cfg.get("ratio", 1.0)))
            else:
                binding = bench_horn(client, n, float(cfg.get("horn_inertia_kg_m2", o.get("horn_inertia_kg_m2",
                                                                                          2e-5))))
            s = ServoModel(self.table, binding, zero_raw=int(cfg.get("zero_raw", self.table.center)), phys=phys,
                           ambient_c=float(bus["ambient_c"]))
            s.set("id", sid)
            self._set_baud(s)
            self.servos.append(s)
        self._dec = c.StreamDecoder(self.protocol, status=False)
        self._pending: list[tuple[float, bytes]] = []  # (due sim time, bytes) replies waiting out the return delay
        self._hooked = False
        self.counts = {"packets": 0, "bad_checks": 0, "garbage_bytes": 0, "replies": 0}

    def _set_baud(self, s: ServoModel) -> None:
        try:
            s.set("baud_rate", s.table.baud_value(self.baud))
        except Exception as e:  # noqa: BLE001 - a baud the model cannot do is an option error
            raise ValueError(f"{self.model} cannot run at {self.baud} baud: {e}") from None

    def channel(self) -> StreamChannel:
        return StreamChannel(kind="pty", baud=self.baud, half_duplex=True, usb_latency_s=self.usb_latency_s)

    def port_options(self) -> dict[str, Any]:
        return {"protocol": float(self.protocol), "baud": self.baud,
                "ids": [s.id for s in self.servos]}

    def start(self) -> None:
        if not self._hooked:
            self.world.on_pre_step(self._pre)
            self.world.on_post_step(self._post)
            self._hooked = True
        self._dec.reset()
        self._pending.clear()

    def unplugged(self) -> None:
        for s in self.servos:  # power lost: RAM resets on the next power-up
            s.reboot()

    def stop(self) -> None:
        if self._hooked:
            self.world.remove_hook(self._pre)
            self.world.remove_hook(self._post)
            self._hooked = False

    # -- physics hooks -----------------------------------------------------------------------------------------
    def _pre(self, t_s: float) -> None:
        if self.ctx.faults.unplugged:
            for s in self.servos:
                s.joint.drive(0.0, float(s.phys.get("backdrive_friction_nm", 0.05)))
            return
        for s in self.servos:
            s.control(self.world.dt_s)

    def _post(self, t_s: float) -> None:
        b = self.bus_phys
        current = sum(s.current_a for s in self.servos)
        # the noise is the servos' voltage measurement, not the motor supply: fed into the torque cap, white noise
        # at the physics rate shook a stalled jaw by a velocity LSB, so a squeeze never read as at rest
        noise = float(self.ctx.rng.normal(0.0, float(b["voltage_noise_v"])))
        supply = float(b["supply_v"]) - current * float(b["supply_resistance_ohm"])
        for s in self.servos:
            s.sense(t_s, self.world.dt_s, supply, noise)

    def step(self, t_s: float) -> None:
        self._flush(t_s)

    def _flush(self, t_s: float) -> None:
        if not self._pending:
            return
        due = [x for x in self._pending if x[0] <= t_s + 1e-12]
        if not due:
            return
        self._pending = [x for x in self._pending if x[0] > t_s + 1e-12]
        for _, data in sorted(due, key=lambda x: x[0]):
            self.ctx.link.write(data)
            self.counts["replies"] += 1

    def _reply(self, s: ServoModel, t_s: float, error: int, params: bytes = b"") -> None:
        pkt = c.encode_status(self.protocol, s.id, error, params)
        self._pending.append((t_s + s.return_delay_s(), pkt))

    # -- the protocol ------------------------------------------------------------------------------------------
    def _listening(self) -> list[ServoModel]:
        """Servos whose baud register matches the bus: a servo at another baud rate hears only noise."""
        return [s for s in self.servos if s.baud_bps() == self.baud or
                abs(s.baud_bps() - self.baud) / self.baud < 0.03]

    def _by_id(self, sid: int) -> ServoModel | None:
        for s in self._listening():
            if s.id == sid:
                return s
        return None

    def on_bytes(self, data: bytes, t_s: float) -> None:
        for item in self._dec.feed(data):
            if isinstance(item, c.BadPacket):
                if item.reason == "checksum":
                    self.counts["bad_checks"] += 1
                    s = self._by_id(item.id) if item.id is not None else None
                    if s is not None:  # the servo answers that the packet was corrupted
                        self._reply(s, t_s, s.status_error(c.Error2.CRC, c.Error1.CHECKSUM))
                else:
                    self.counts["garbage_bytes"] += len(item.raw)
                continue
            self.counts["packets"] += 1
            self._handle(item, t_s)
        self._flush(t_s)

    def _handle(self, pkt: c.Packet, t_s: float) -> None:
        inst, sid = pkt.instruction, pkt.id
        bcast = sid == c.BROADCAST_ID
        if inst == c.Inst.SYNC_READ or inst == c.Inst.FAST_SYNC_READ:
            self._sync_read(pkt, t_s, fast=inst == c.Inst.FAST_SYNC_READ)
            return
        if inst in (c.Inst.BULK_READ, c.Inst.FAST_BULK_READ):
            self._bulk_read(pkt, t_s, fast=inst == c.Inst.FAST_BULK_READ)
            return
        if inst == c.Inst.SYNC_WRITE:
            try:
                address, _, data = c.parse_sync_write(self.protocol, pkt.params)
            except c.ProtocolError:
                return
            for s in self._listening():
                if s.id in data:
                    s.write(address, data[s.id])
            return
        if inst == c.Inst.BULK_WRITE and self.protocol == 2:
            try:
                entries = c.parse_bulk_write(pkt.params)
            except c.ProtocolError:
                return
            for eid, address, d in entries:
                s = self._by_id(eid)
                if s is not None:
                    s.write(address, d)
            return
        targets = self._listening() if bcast else [x for x in [self._by_id(sid)] if x is not None]
        for s in sorted(targets, key=lambda x: x.id):
            self._unicast(s, pkt, t_s, answer=not bcast or inst == c.Inst.PING)

    def _unicast(self, s: ServoModel, pkt: c.Packet, t_s: float, *, answer: bool) -> None:
        inst, P = pkt.instruction, self.protocol
        level = s.status_level()
        old_id = s.id

        def reply(err: int, params: bytes = b"", *, kind: str = "other") -> None:
            if not answer:
                return
            if kind == "ping" or (kind == "read" and level >= 1) or level >= 2:
                pkt_id = old_id
                self._pending.append((t_s + s.return_delay_s(), c.encode_status(P, pkt_id, err, params)))

        try:
            if inst == c.Inst.PING:
                params = b"" if P == 1 else c.int_to_bytes(s.table.model_number, 2) + bytes(
                    (s.get("firmware_version"),))
                reply(s.status_error(), params, kind="ping")
            elif inst == c.Inst.READ:
                a, n = c.parse_read(P, pkt.params)
                err, data = s.read(a, n)
                reply(err, data, kind="read")
            elif inst == c.Inst.WRITE:
                a, d = c.parse_write(P, pkt.params)
                reply(s.write(a, d))
            elif inst == c.Inst.REG_WRITE:
                a, d = c.parse_write(P, pkt.params)
                s.registered = (a, d)
                reply(s.status_error())
            elif inst == c.Inst.ACTION:
                if s.registered is None:
                    reply(s.status_error(c.Error2.INSTRUCTION, c.Error1.INSTRUCTION))
                else:
                    a, d = s.registered
                    s.registered = None
                    reply(s.write(a, d))
            elif inst == c.Inst.FACTORY_RESET:
                option = pkt.params[0] if pkt.params else c.RESET_ALL
                if P == 2 and option not in (c.RESET_ALL, c.RESET_EXCEPT_ID, c.RESET_EXCEPT_ID_BAUD):
                    reply(s.status_error(c.Error2.DATA_RANGE))
                else:
                    reply(s.status_error())
                    s.factory_reset(option)
            elif inst == c.Inst.REBOOT and P == 2:
                reply(s.status_error())
                s.reboot()
            elif inst == c.Inst.CLEAR and P == 2:
                if pkt.params != c.CLEAR_MULTI_TURN:
                    reply(s.status_error(c.Error2.DATA_RANGE))
                elif s.prof.active or s.torque_on and abs(s.omega) > 0.05:
                    reply(s.status_error(c.Error2.RESULT_FAIL))
                else:
                    turn = 2 * math.pi
                    shift = math.floor((s.theta + math.pi) / turn) * turn
                    s.zero_raw += int(round(shift / s.table.position_scale_rad))
                    reply(s.status_error())
            else:
                reply(s.status_error(c.Error2.INSTRUCTION, c.Error1.INSTRUCTION))
        except c.ProtocolError:
            reply(s.status_error(c.Error2.DATA_LENGTH, c.Error1.INSTRUCTION))

    def _sync_read(self, pkt: c.Packet, t_s: float, *, fast: bool) -> None:
        if self.protocol != 2:
            return
        try:
            address, length, ids = c.parse_sync_read(pkt.params)
        except c.ProtocolError:
            return
        self._group_read(ids, [(address, length)] * len(ids), t_s, fast)

    def _bulk_read(self, pkt: c.Packet, t_s: float, *, fast: bool) -> None:
        if fast and self.protocol != 2:
            return
        try:
            entries = c.parse_bulk_read(self.protocol, pkt.params)
        except c.ProtocolError:
            return
        self._group_read([e[0] for e in entries], [(e[1], e[2]) for e in entries], t_s, fast)

    def _group_read(self, ids: Sequence[int], spans: Sequence[tuple[int, int]], t_s: float, fast: bool) -> None:
        """Servos answer in the order the request names them, each once the previous one has (the wire queues them);
        a fast read is one packet, which only firmware that supports it sends."""
        t = t_s
        group: list[tuple[int, int, bytes]] = []
        for sid, (address, length) in zip(ids, spans):
            s = self._by_id(sid)
            if s is None:
                continue
            if fast and not s.phys.get("fast_read", False):
                return
            err, data = s.read(address, length)
            if fast:
                group.append((sid, err, data.ljust(length, b"\x00")))
                continue
            if s.status_level() >= 1:
                t = t + s.return_delay_s()
                self._pending.append((t, c.encode_status(self.protocol, sid, err, data)))
        if fast and group:
            s0 = self._by_id(group[0][0])
            delay = s0.return_delay_s() if s0 is not None else 0.0
            self._pending.append((t_s + delay, c.encode_fast_status(group)))
