"""The physics world: one pybullet client (DIRECT unless a GUI is asked for) on a simulation clock.

Time is ``step_count * dt_s``; nothing here reads the wall clock. The rig decides how fast steps happen relative to
wall time (real time, a speed factor, or as fast as possible).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p
import pybullet_data

ASSETS = Path(__file__).parent / "assets"
# The solver every world (every rig, the squeeze tool) runs unless told otherwise. 50 iterations: the squeeze trial's
# results do not move from 50 to 200 (at 20-30 the open/full container's slow creep does). Pyramid friction (two
# friction directions, each bounded by mu*N, instead of Coulomb's cone): the open/full squeeze, the slowest with the
# cone, steps ~35 % faster in contact (benchmarks/bench_squeeze_rtf.py); closed containers step ~20 % slower, below
# what open/full cost with the cone; the container states rank as with the cone and the physics tests pass.
# The cost: static friction up to sqrt(2) larger on the diagonal of the two directions (sliding friction follows the
# slip direction, which Bullet takes as the first). cone_friction=True is exact Coulomb.
SOLVER_ITERATIONS = 50
CONE_FRICTION = False
# Measured and left at Bullet's defaults (issue 3): contactProcessingThreshold 0 (no solver rows for manifold points
# still apart) makes the squeeze's stepSimulation ~5 % cheaper (0.75-1.26 per object state) and keeps its results
# within what 50 → 100 iterations move them, but those speculative rows keep a pad's load smooth along its line
# contact and the force peak at arrival: the rolled-dummy taxel, tape-dispenser and Teensy impact tests fail without
# them. contactBreakingThreshold (a process-wide Bullet global) 0.02 → 0.002 changes how many points a pad's manifold
# keeps (1 → 3 on juice_bottle_a), so the taxel images. warmStartingFactor does not reach multibody contacts here.


class World:
    def __init__(self, *, physics_hz: float = 1000.0, seed: int = 0, gui: bool = False,
                 gravity_m_s2: float = -9.81, solver_iterations: int = SOLVER_ITERATIONS,
                 cone_friction: bool = CONE_FRICTION,
                 solver_residual_threshold: float | None = None) -> None:
        if physics_hz < 1.0:
            raise ValueError(f"physics_hz must be ≥ 1, got {physics_hz}")
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        self.dt_s = 1.0 / physics_hz
        self.gravity_m_s2 = np.array((0.0, 0.0, gravity_m_s2))
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.steps = 0
        self.scene: Any = None  # what scene.build_scene made (the rig sets it), for emulators to find bodies
        self._pre_step: list[Callable[[float], None]] = []
        self._post_step: list[Callable[[float], None]] = []
        self._body_info: dict[int, Any] = {}
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        p.setTimeStep(self.dt_s, physicsClientId=self.client)
        p.setGravity(0, 0, gravity_m_s2, physicsClientId=self.client)
        # deterministic solver settings: fixed iterations, no sleeping bodies; friction model: see CONE_FRICTION
        p.setPhysicsEngineParameter(numSolverIterations=solver_iterations, deterministicOverlappingPairs=1,
                                    enableConeFriction=int(cone_friction),
                                    physicsClientId=self.client)
        # solver_residual_threshold: stop iterating once the largest squared velocity error of a step falls below it
        # (None: pybullet's default, in effect always the full solver_iterations); still deterministic
        if solver_residual_threshold is not None:
            p.setPhysicsEngineParameter(solverResidualThreshold=solver_residual_threshold,
                                        physicsClientId=self.client)

    @property
    def time_s(self) -> float:
        return self.steps * self.dt_s

    def on_pre_step(self, fn: Callable[[float], None]) -> None:
        """Run ``fn(t_s)`` before every physics step (actuators apply their commands here)."""
        self._pre_step.append(fn)

    def on_post_step(self, fn: Callable[[float], None]) -> None:
        """Run ``fn(t_s)`` after every physics step (sensors read contacts here)."""
        self._post_step.append(fn)

    def remove_hook(self, fn: Callable[[float], None]) -> None:
        """Stop calling ``fn`` (registered with :meth:`on_pre_step` or :meth:`on_post_step`); e.g. a removed object."""
        for hooks in (self._pre_step, self._post_step):
            while fn in hooks:
                hooks.remove(fn)

    def register_body(self, body_id: int, info: Any) -> None:
        """Attach a Python model to a pybullet body (an object's material, its patch geometry) for contact models."""
        self._body_info[body_id] = info

    def unregister_body(self, body_id: int) -> None:
        self._body_info.pop(body_id, None)

    def body_info(self, body_id: int) -> Any:
        """The model registered for ``body_id``, or None (scenery such as the floor)."""
        return self._body_info.get(body_id)

    def step(self) -> None:
        t = self.time_s
        for fn in self._pre_step:
            fn(t)
        p.stepSimulation(physicsClientId=self.client)
        self.steps += 1
        t = self.time_s
        for fn in self._post_step:
            fn(t)

    def child_rng(self, name: str) -> np.random.Generator:
        """A generator seeded from the world seed and ``name``, so adding a device does not shift another's noise."""
        key = sum((i + 1) * b for i, b in enumerate(name.encode()))
        return np.random.default_rng([self.seed, key])

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)
