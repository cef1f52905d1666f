"""Pad loads of a body held between a parallel jaw's two pads, from Newton's laws instead of the solver's impulses.

pybullet's contact impulses on a body squeezed between two pads are not the pads' loads while the hand moves: their
common part (the squeeze) wanders by about 1 N rms from what the drive pushes with, and their difference from what
the body's momentum needs (a 32 g bottle: -1 to +3.7 N, where its momentum needs -0.25 to +0.13 N). More solver
iterations, compliant pads, split impulse and the gear's ERP do not change that. At rest the two agree. On seed 000's
rolled bottles those impulses were the tactile feature's floor (``benchmarks/bench_liquid_sigma.py``: empty bottles
0.024 N with them, 0.007 N with these loads).

A body whose only contacts are the two pads (lifted, or sliding out of them) obeys, along the grip axis ``u`` (from
pad a to pad b, both faces normal to it):

* ``N_a - N_b = (dP/dt - m·g)·u``: its momentum's rate from the momenta of all its links (a liquid's sloshing mass
  and a compliant wall included), less gravity; the mean over the last ``RATE_WINDOW_STEPS`` or a little more (the
  solver's net impulse on a clamped body jitters step to step as contact points enter its manifold: a one-step 4 N
  spike on the rolled dummy, undone over the next steps);
* ``N_a + N_b = 2·F``: the drive's push ``F`` on each finger, when the jaw's fingers are linked (the linkage's
  internal forces cancel in the sum) and torque-driven (a velocity motor's force is itself a solver result; then the
  solver's sum stands). The fingers' own inertia along the axis is left out: under a wrist roll about the grip's
  centre it is millinewtons.

Anything else touching the body (the table, a wall, another finger link) puts it outside these equations; then the
solver's impulses stand unchanged.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pybullet as p

if TYPE_CHECKING:
    from .grippers import Actuator, GripperModel

#: the momentum's rate is the mean over at least this many steps (5 ms at 1 kHz: the Teensy's scan period)
RATE_WINDOW_STEPS = 5
#: samples further apart than this are not differenced (the body was not read for a while): the solver's loads stand
#: until enough samples exist again
MAX_SAMPLE_GAP_STEPS = 20


class GripBalance:
    """Per physics step, the two pads' normal loads on the body they alone hold, or None (see the module docstring).

    Momentum is sampled only when asked (a sensor's scan): the rate is the mean since the newest sample at least
    ``RATE_WINDOW_STEPS`` old.
    """

    def __init__(self, gripper: "GripperModel", pad_names: tuple[str, str], jaw: "Actuator") -> None:
        self.gripper = gripper
        self.pad_names = pad_names
        self.jaw = jaw
        self._step = -1
        self._loads: tuple[int, dict[str, float]] | None = None
        self._samples: list[tuple[int, np.ndarray]] = []  # (step, momentum) of the held body, oldest first
        self._body = -1
        self._link_kg = np.zeros(0)  # the held body's link masses, base first

    def loads_n(self) -> tuple[int, dict[str, float]] | None:
        """(held body, {pad name: normal load N}) after the last physics step, or None where the solver's stand."""
        w = self.gripper.world
        if self._step != w.steps:
            self._step = w.steps
            self._loads = self._compute()
        return self._loads

    def _held_body(self) -> int | None:
        cl, gb = self.gripper.world.client, self.gripper.body
        links = [self.gripper.pads[n].link_index for n in self.pad_names]
        touching = [{cp[2] for cp in p.getContactPoints(bodyA=gb, linkIndexA=li, physicsClientId=cl)}
                    for li in links]
        if len(touching[0]) != 1 or touching[0] != touching[1]:
            return None
        body = next(iter(touching[0]))
        for cp in p.getContactPoints(bodyA=body, physicsClientId=cl):
            if cp[2] != body and (cp[2] != gb or cp[4] not in links):
                return None
        return int(body)

    def _momentum(self, body: int) -> np.ndarray:
        cl = self.gripper.world.client
        n = len(self._link_kg) - 1
        v = [p.getBaseVelocity(body, physicsClientId=cl)[0]]
        if n:
            v += [s[6] for s in p.getLinkStates(body, list(range(n)), computeLinkVelocity=1, physicsClientId=cl)]
        return np.asarray(self._link_kg @ np.asarray(v))

    def _compute(self) -> tuple[int, dict[str, float]] | None:
        body = self._held_body()
        if body != self._body:  # a new hold; pybullet reuses a removed body's id, so its masses are read afresh
            self._samples, self._body = [], -1 if body is None else body
            if body is not None:
                cl = self.gripper.world.client
                self._link_kg = np.array([p.getDynamicsInfo(body, i, physicsClientId=cl)[0]
                                          for i in range(-1, p.getNumJoints(body, physicsClientId=cl))])
        if body is None:
            return None
        w = self.gripper.world
        momentum = self._momentum(body)
        self._samples = [s for s in self._samples if w.steps - s[0] <= MAX_SAMPLE_GAP_STEPS] + [(w.steps, momentum)]
        old = [s for s in self._samples if w.steps - s[0] >= RATE_WINDOW_STEPS]
        if not old:
            return None
        step0, p0 = old[-1]
        net = (momentum - p0) / ((w.steps - step0) * w.dt_s) - self._link_kg.sum() * w.gravity_m_s2
        a, b = (self.gripper.pads[n] for n in self.pad_names)
        axis = b.pose()[0] - a.pose()[0]
        diff = float(net @ axis) / float(np.linalg.norm(axis))
        if self.jaw.torque_driven:
            total = 2.0 * self.jaw.effort
        else:
            total = a.solver_normal_force_n() + b.solver_normal_force_n()
        half = max(total, 0.0) / 2
        return body, {self.pad_names[0]: max(half + diff / 2, 0.0), self.pad_names[1]: max(half - diff / 2, 0.0)}
