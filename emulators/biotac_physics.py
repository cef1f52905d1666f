"""The BioTac's physics signal source: contacts on each BioTac's pad in the rig's scene → raw counts.

Per sensor (bound to a scene gripper pad by the emulator's ``pads`` option), after every physics step:

* PDC — fluid pressure: the pad's total normal force over the skin's effective area, plus the rig's drift fault (Pa)
  and a slow random walk;
* PAC — the same pressure through the AC coupling (first-order high-pass), plus the slip vibration the scene's
  :class:`~touchstack.emulators.contact.SlipVibration` makes over the touched material's texture, as pressure,
  evaluated at each PAC sample's own time (2200 Hz; the texture phase integrates slip speed / period);
* electrodes — each impedance rises with the force of the contact points near it on the core (Gaussian in distance,
  weighted by how squarely the electrode faces the pad) and falls slightly with the total force (skin bulge);
* TDC / TAC — the scene's :class:`~touchstack.emulators.contact.ThermalSkin` (heat flow into the touched material
  by its effusivity) drives a thermistor node in the core; TAC is its low-passed rate, inverted as on the sensor.
  Objects are at room temperature unless the scene object has a ``temperature_c`` parameter or the emulator the
  ``object_temperature_c`` option.

Samples add white noise and quantise to 12 bits. Parameters: ``biotac_model.toml``.
"""

from __future__ import annotations

import functools
import logging
import math
import tomllib
from importlib import resources
from typing import Any

import numpy as np

from touchstack.drivers.biotac import codec as bt

from .contact import SlipVibration, ThermalSkin
from .device import EmulatorContext

log = logging.getLogger(__name__)


@functools.cache
def model() -> dict[str, Any]:
    return tomllib.loads(resources.files("touchstack.emulators").joinpath("biotac_model.toml").read_text())


class _Sensor:
    """State of one BioTac's physics."""

    def __init__(self, index: int, pad: Any, rest: dict[str, Any], rng: np.random.Generator) -> None:
        m = model()
        self.index, self.pad, self.rng = index, pad, rng
        self.rest = rest
        self.rest_pdc = float(rest["pdc"])
        self.rest_pac = float(rest["pac"])
        self.rest_tac = float(rest["tac"])
        self.rest_el = np.asarray(rest["electrodes"], dtype=np.float64)
        self.rest_z = bt.electrode_ohm(self.rest_el)
        th = m["thermal"]
        self.t_rest_c = float(rest["tdc"]) * bt.TDC_C_PER_COUNT
        self.skin = ThermalSkin(ambient_c=float(th["ambient_c"]), core_c=self.t_rest_c + float(th["heater_over_rest_c"]))
        g_h, g_s = float(th["thermistor_to_heater_w_k"]), float(th["thermistor_to_skin_w_k"])
        self.g_h, self.g_s, self.c_th = g_h, g_s, float(th["thermistor_heat_capacity_j_k"])
        # heater temperature that holds the thermistor at its rest value with the skin at its own rest
        self.t_heater = ((g_h + g_s) * self.t_rest_c - g_s * self.skin.skin_c) / g_h
        self.t_th = self.t_rest_c
        self.tac_tau = float(th["tac_lowpass_s"])
        self.dtdt = 0.0
        self.vib = SlipVibration(rng)
        self.pressure_pa = 0.0
        self.pac_pa = 0.0
        self.vib_pa = 0.0
        self.vib_t_s: float | None = None
        self.contacts: list[Any] = []
        self._p_prev = 0.0
        self.walk_counts = 0.0
        self.el_load = np.zeros(bt.ELECTRODES_BIOTAC)  # Σ force × weight per electrode (N)
        self.force_n = 0.0
        self.contact_centre_m: np.ndarray | None = None


class PhysicsSource:
    """Signal source of the BioTac emulator when ``source = "physics"`` (see the module docstring)."""

    def __init__(self, ctx: EmulatorContext, sensors: int) -> None:
        m = model()
        self.ctx = ctx
        self.noise = {k: float(v) for k, v in m["noise"].items()}
        fl, el = m["fluid"], m["electrodes"]
        self.area_m2 = float(fl["effective_area_m2"])
        self.hp_rc_s = 1.0 / (2 * math.pi * float(fl["pac_highpass_hz"]))
        self.sigma_m = float(el["sigma_m"])
        self.gain = float(el["impedance_gain_per_n"])
        self.bulge = float(el["bulge_per_n"])
        pos = bt.electrode_positions_m()
        self.el_xy = pos[:, :2]
        self.el_facing = np.clip(pos[:, 2] / float(el["pad_face_z_m"]), 0.0, 1.0)
        self.x0, self.u_to_x, self.v_to_y = float(el["pad_centre_x_m"]), float(el["u_to_x"]), float(el["v_to_y"])
        t_obj = ctx.options.get("object_temperature_c")
        self.object_c = None if t_obj is None else float(t_obj)
        pads = self._pads(ctx, sensors)
        rests = m["rest"]
        base = int(ctx.rng.integers(2**31))
        self.sensors = [_Sensor(k, pads[k], rests[k % len(rests)], np.random.default_rng([base, 11, k]))
                        for k in range(sensors)]
        self._t_prev: float | None = None

    @staticmethod
    def _pads(ctx: EmulatorContext, n: int) -> list[Any]:
        names = list(ctx.options.get("pads", ["left", "right", "third"]))
        scene = getattr(ctx.world, "scene", None) if ctx.world is not None else None
        gripper = getattr(scene, "gripper", None)
        pads = dict(getattr(gripper, "pads", {}) or {})
        out = []
        for k in range(n):
            name = names[k] if k < len(names) else ""
            if name and name not in pads and pads:
                raise ValueError(f"biotac {ctx.name}: pad {name!r} not on the scene gripper "
                                 f"(pads: {', '.join(pads)})")
            out.append(pads.get(name))
        if not pads:
            log.warning("biotac %s: the rig has no scene gripper with pads; the sensors rest untouched", ctx.name)
        return out

    # -- physics step -------------------------------------------------------------------------------------------
    def step(self, t_s: float) -> None:
        dt = 0.0 if self._t_prev is None else t_s - self._t_prev
        self._t_prev = t_s
        if dt <= 0.0:
            return
        drift = self.ctx.faults.drift.at(t_s) if getattr(self.ctx, "faults", None) is not None else 0.0
        for s in self.sensors:
            contacts = s.pad.contacts() if s.pad is not None else []
            force = float(sum(c.normal_force_n for c in contacts))
            s.force_n = force
            s.pressure_pa = force / self.area_m2 + drift
            s.contacts = contacts
            a = self.hp_rc_s / (self.hp_rc_s + dt)
            s.pac_pa = a * (s.pac_pa + s.pressure_pa - s._p_prev)
            s._p_prev = s.pressure_pa
            s.walk_counts += self.noise["pdc_walk_counts_per_sqrt_s"] * math.sqrt(dt) * float(s.rng.standard_normal())
            self._electrodes(s, contacts)
            area = s.pad.contact_area_m2() if (s.pad is not None and contacts) else 0.0
            material = next((c.material for c in contacts if c.material is not None), None)
            skin_c = s.skin.step(dt, area, material, self._object_c(contacts))
            flow = s.g_h * (s.t_heater - s.t_th) + s.g_s * (skin_c - s.t_th)
            rate = flow / s.c_th
            s.t_th += dt * rate
            s.dtdt += (rate - s.dtdt) * (dt / (s.tac_tau + dt))

    def _object_c(self, contacts: list[Any]) -> float | None:
        """Temperature of the touched object: its own ``temperature_c`` parameter if the scene gives one, else the
        emulator's ``object_temperature_c`` option, else room temperature (None)."""
        for c in contacts:
            params = getattr(c.obj, "params", None) or {}
            if "temperature_c" in params:
                return float(params["temperature_c"])
        return self.object_c

    def _electrodes(self, s: _Sensor, contacts: list[Any]) -> None:
        if not contacts:
            s.el_load[:] = 0.0
            s.contact_centre_m = None
            return
        uv = np.array([c.pad_uv_m for c in contacts], dtype=np.float64)
        f = np.array([c.normal_force_n for c in contacts], dtype=np.float64)
        xy = np.stack([self.x0 + self.u_to_x * uv[:, 0], self.v_to_y * uv[:, 1]], axis=1)
        d2 = ((self.el_xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
        w = self.el_facing[:, None] * np.exp(-d2 / (2 * self.sigma_m ** 2))
        s.el_load = (w * f[None, :]).sum(1)
        s.contact_centre_m = (f[:, None] * xy).sum(0) / f.sum() if f.sum() > 0 else None

    # -- sampling -----------------------------------------------------------------------------------------------
    def sample(self, sensor: int, channel: int, t_s: float, slot: int = 0) -> int:
        if sensor >= len(self.sensors):
            return bt.FULL_SCALE // 2
        s = self.sensors[sensor]
        n = self.noise
        r = s.rng.standard_normal
        if channel == bt.Channel.PDC:
            x = s.rest_pdc + s.pressure_pa / bt.PDC_PA_PER_COUNT + s.walk_counts + n["pdc"] * r()
        elif channel == bt.Channel.PAC:
            # texture vibration evaluated at the sample's own time (2200 Hz), over the last step's contacts
            dt = t_s - s.vib_t_s if s.vib_t_s is not None else 0.0
            if dt > 0 or s.vib_t_s is None:
                s.vib_pa = s.vib.step(max(dt, 0.0), s.contacts) / self.area_m2
                s.vib_t_s = t_s
            x = s.rest_pac + (s.pac_pa + s.vib_pa) / bt.PAC_PA_PER_COUNT + n["pac"] * r()
        elif channel == bt.Channel.TDC:
            x = s.t_th / bt.TDC_C_PER_COUNT + n["tdc"] * r()
        elif channel == bt.Channel.TAC:
            x = s.rest_tac + s.dtdt / bt.TAC_C_S_PER_COUNT + n["tac"] * r()
        else:
            i = bt.electrode_index(channel)
            if i is None or i >= bt.ELECTRODES_BIOTAC:
                return bt.FULL_SCALE // 2
            z = s.rest_z[i] * (1.0 + self.gain * s.el_load[i] + self.bulge * s.force_n)
            x = bt.FULL_SCALE / (max(z, 0.0) / bt.ELECTRODE_LOAD_OHM + 1.0) + n["electrodes"] * r()
        return int(min(max(round(x), 0), bt.FULL_SCALE))
