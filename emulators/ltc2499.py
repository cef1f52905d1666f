"""Emulated LTC2499 with Honeywell HSC sensors on seed 004's air bubbles (``ltc2499-hsc``), behind an I2C
transaction link.

The chip: it NACKs its address while a conversion runs; a STOP (any transaction) starts the next conversion with the
present selection; a read returns the last finished conversion — the one selected by the transaction before
(one-conversion pipeline); over/under-range codes outside ±VREF/2; conversion times drawn between the datasheet's
min and max. The input is the sinc-filtered (averaged) voltage over the conversion window.

The sensors: each channel is one bubble of a scene pad (``scene.gripper.pads[...]``, one taxel per bubble). The
bubble's air pressure follows the contact force on its area with the elastomer load sharing the seed measured (see
``ltc2499_bubbles.toml``), a pneumatic lag, the HSC transfer function, its noise, the board's divider, ADC noise.

Options: ``address`` (0x45), ``vref_v``, ``divider``, ``sensor`` (part number), ``pads`` (["left", "right"]),
``channel_map`` ([[pad index, bubble], ...] per input; default: inputs 0-6 left bubbles, 7-13 right), ``source``
("scene" or "none": no contact forces, e.g. a bench with nothing on the bubbles).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from touchstack.drivers.errors import ProtocolError
from touchstack.drivers.ltc2499 import codec as c

from .device import DeviceEmulator, EmulatorContext, TransactionChannel, TransactionNack
from .registry import register_emulator

BUBBLES = tomllib.loads((Path(__file__).parent / "ltc2499_bubbles.toml").read_text())


@register_emulator("ltc2499-hsc")
class Ltc2499Emulator(DeviceEmulator):
    driver_type = "ltc2499-hsc"

    def __init__(self, ctx: EmulatorContext) -> None:
        super().__init__(ctx)
        o = ctx.options
        board = c.board_defaults()
        self.address = int(o.get("address", board["address"]))
        self.vref_v = float(o.get("vref_v", board["vref_v"]))
        self.divider = float(o.get("divider", board["divider"]))
        self.sensor = c.load_sensor(str(o.get("sensor", "HSCDRRN160MDAA5")))
        self.pad_names = [str(x) for x in o.get("pads", ["left", "right"])]
        default_map = [[pi, b] for pi in range(len(self.pad_names)) for b in range(7)]
        self.channel_map: list[tuple[int, int]] = [(int(a), int(b)) for a, b in o.get("channel_map", default_map)]
        if len(self.channel_map) > 16:
            raise ValueError(f"the LTC2499 has 16 inputs; channel_map has {len(self.channel_map)}")
        self.source = str(o.get("source", "scene"))
        self.phys = dict(BUBBLES)
        self.phys.update({k: o[k] for k in ("transmission", "saturation_n", "tube_time_constant_s") if k in o})
        self.rng = ctx.rng
        # chip state
        self.sel_channel = 0
        self.differential = False
        self.speed = 1
        self.rejection = c.Rejection.HZ_50_60
        self.temperature = False
        self.result = c.encode_word(0.0, self.vref_v)
        self.conv_end_s = 0.0
        self._conv_pending = False
        self._acc = 0.0
        self._acc_n = 0
        self._conv_cfg: tuple[int, bool, bool] = (0, False, False)
        self.bubble_pa = np.zeros((len(self.pad_names), 7))  # air pressure after the pneumatic lag
        self.counts = {"transactions": 0, "nacks": 0, "conversions": 0}
        self._hooked = False

    def channel(self) -> TransactionChannel:
        return TransactionChannel(protocol="i2c", bit_rate_hz=400_000, address=self.address)

    def port_options(self) -> dict[str, Any]:
        return {"address": self.address, "channels": list(range(len(self.channel_map))),
                "divider": self.divider, "vref_v": self.vref_v, "sensor": self.sensor.part}

    def start(self) -> None:
        if not self._hooked:
            self.world.on_post_step(self._sense)
            self._hooked = True
        self._start_conversion(self.world.time_s)  # the chip converts once at power-up

    def stop(self) -> None:
        if self._hooked:
            self.world.remove_hook(self._sense)
            self._hooked = False

    # -- the bubbles -------------------------------------------------------------------------------------------
    def _pad_forces_n(self) -> np.ndarray:
        """(pads, 7) normal force per bubble from the scene's contacts."""
        out = np.zeros((len(self.pad_names), 7))
        if self.source != "scene":
            return out
        scene = self.world.scene
        g = getattr(scene, "gripper", None)
        if g is None:
            raise ValueError("ltc2499-hsc needs a scene gripper with bubble pads (or source = \"none\")")
        for i, name in enumerate(self.pad_names):
            pad = g.pads.get(name)
            if pad is None:
                raise ValueError(f"scene gripper {g.name!r} has no pad {name!r}; pads: {', '.join(g.pads)}")
            f = np.asarray(pad.taxel_forces_n(), dtype=np.float64).ravel()[:7]
            if self.phys.get("bubbles_protrude", True) and f.sum() > 0:
                # the hexagons stand proud of the panel: whatever presses on the pad presses on the bubbles, in
                # the proportions the contact field gives each footprint
                f = f * (pad.normal_force_n() / f.sum())
            out[i, :f.size] = f
        return out

    def bubble_target_pa(self, forces_n: np.ndarray) -> np.ndarray:
        """Air pressure each bubble settles to under these per-bubble forces (elastomer load sharing included)."""
        ph = self.phys
        total = forces_n.sum(axis=1, keepdims=True)
        share = 1.0 / (1.0 + total / float(ph["saturation_n"]))
        return float(ph["transmission"]) * forces_n / float(ph["bubble_area_m2"]) * share

    def _sense(self, t_s: float) -> None:
        dt = self.world.dt_s
        target = self.bubble_target_pa(self._pad_forces_n())
        tau = float(self.phys["tube_time_constant_s"])
        self.bubble_pa += (target - self.bubble_pa) * (1.0 - math.exp(-dt / tau))
        if self._conv_pending and t_s <= self.conv_end_s + 1e-12:
            self._acc += self._input_v(t_s)
            self._acc_n += 1
        if self._conv_pending and t_s + 1e-12 >= self.conv_end_s:
            self._finish()

    def _input_v(self, t_s: float) -> float:
        """The voltage at the selected input (single-ended against COM) now."""
        ch, diff, temp = self._conv_cfg
        if temp:
            return c.temperature_code(float(self.phys["die_temperature_k"]), self.vref_v) / (1 << 24) * self.vref_v / 2
        v = self._channel_v(ch, t_s)
        if diff:
            v -= self._channel_v(ch ^ 1, t_s)
        return v

    def _channel_v(self, ch: int, t_s: float) -> float:
        if ch >= len(self.channel_map):
            return 0.0  # unconnected input, pulled to COM
        pad, bubble = self.channel_map[ch]
        p = float(self.bubble_pa[pad, bubble]) + self.ctx.faults.drift.at(t_s)
        v_sensor = self.sensor.volts(p)
        v_sensor += float(self.rng.normal(0.0, self.sensor.noise_fraction_fs * self.sensor.out_span_fraction
                                          * self.sensor.supply_v))
        return v_sensor * self.divider

    # -- the chip ----------------------------------------------------------------------------------------------
    def _start_conversion(self, t_s: float) -> None:
        lo, typ, hi = c.CONVERSION_S[(self.speed, self.rejection)] if self.speed == 1 or \
            self.rejection is c.Rejection.HZ_50_60 else c.CONVERSION_S[(1, self.rejection)]
        dur = float(np.clip(self.rng.normal(typ, (hi - lo) / 6), lo, hi))
        self.conv_end_s = t_s + dur
        self._conv_pending = True
        self._acc, self._acc_n = 0.0, 0
        self._conv_cfg = (self.sel_channel, self.differential, self.temperature)

    def _finish(self) -> None:
        v = self._acc / self._acc_n if self._acc_n else self._input_v(self.conv_end_s)
        v += float(self.rng.normal(0.0, float(self.phys["adc_noise_v"])))
        self.result = c.encode_word(v, self.vref_v)
        self._conv_pending = False
        self.counts["conversions"] += 1

    def on_i2c(self, address: int, write: bytes, read_len: int, t_s: float) -> bytes:
        self.counts["transactions"] += 1
        if self._conv_pending:
            if t_s + 1e-12 >= self.conv_end_s:
                self._finish()
            else:
                self.counts["nacks"] += 1
                raise TransactionNack()
        out = self.result[:read_len] if read_len else b""
        if write:
            try:
                sel = c.parse_write(write)
            except ProtocolError:
                sel = None  # the chip ACKs and ignores bytes without a valid preamble
            if sel is not None:
                if sel.channel is not None:
                    self.sel_channel, self.differential = sel.channel, sel.differential
                if sel.speed is not None and sel.rejection is not None and sel.temperature is not None:
                    self.speed, self.rejection, self.temperature = sel.speed, sel.rejection, sel.temperature
        # STOP: the next conversion starts with the present selection
        bits = 9 * (2 + len(write) + read_len)
        self._start_conversion(t_s + bits / 400_000)
        return out

    def on_transaction(self, request: bytes, t_s: float) -> bytes:
        return self.on_i2c(self.address, request, 4, t_s)
