"""The velocity-level control loop in actuation space, on a closed-loop simulation.

Every control period :class:`ActuationLoop` reads the measured actuator positions,
closes the loops on them (``u ↦ q``, 6.3.2) and updates the
:class:`~wbc.actuation.ActuationModel` there, runs the bindings, solves the
``actuation_velocity`` problem (6.1) for ``ũ̇`` and integrates its actuator part into
the position reference of the actuator servos, with ``u̇`` fed forward (section 6.2.2).
The scene's position bounds refer to that integrated command, so ``ũ̇ = 0`` is always
feasible and no command leaves the strokes. Passive joints are never commanded: the
mechanism moves them.

Bad data is handled as in :class:`~wbc.loop.ControlLoop`: events, never exceptions.
"""

from __future__ import annotations

import time

import numpy as np

from ..loop import Loop
from ..scenes.actuation_velocity import ActuationVelocityScene
from ..scenes.base import Scene
from ..sim import Simulation
from .model import ActuationModel
from .sim import ClosedLoopSimulation

__all__ = ["ActuationLoop"]


class ActuationLoop(Loop):
    """Run an ``actuation_velocity`` scene on a :class:`ClosedLoopSimulation`.

    Arguments as :class:`~wbc.loop.Loop`; the scene's model is an
    :class:`~wbc.actuation.ActuationModel` of the simulated robot.

    Attributes:
        mapping_residual: loop residual ``‖φ‖∞`` (m) of the configuration the last cycle
            closed on the measured actuators.
        max_mapping_residual: its largest value since the last :meth:`reset_reference`.
        unclosed_cycles: cycles whose loops did not close to tolerance (they ran on the
            damped mapping).

    Raises:
        ValueError: as :class:`~wbc.loop.Loop`; a scene that is not
            ``actuation_velocity``, a simulation without loop projection, a floating base.
    """

    def _check_scene(self, sim: Simulation, scene: Scene) -> None:
        if not isinstance(scene, ActuationVelocityScene):
            raise ValueError(f"ActuationLoop runs actuation_velocity, not {type(scene).__name__}")
        if not isinstance(sim, ClosedLoopSimulation):
            raise ValueError("ActuationLoop needs a ClosedLoopSimulation")
        if scene.model.n_base:
            raise ValueError("ActuationLoop commands the actuators of a fixed base only")

    def reset_reference(self) -> None:
        """Restart the command from the simulation's measured actuator positions."""
        self.u_ref = np.asarray(self.sim.q[self._act_q], dtype=float).copy()
        self.scene.set_command_positions(self.u_ref)
        self.scene.set_command_velocities(np.zeros(len(self.u_ref)))
        self.solution[:] = 0.0
        self.mapping_residual = 0.0
        self.max_mapping_residual = 0.0
        self.unclosed_cycles = 0

    @property
    def task_residuals(self) -> dict[str, np.ndarray]:
        """``J_u ũ̇ − v_d`` of every task for the last solution."""
        return self.scene.task_residuals(self.solution)

    def step(self) -> np.ndarray:
        """One control cycle plus the physics steps up to the next one; returns ``ũ̇``."""
        t0 = time.perf_counter()
        sim = self.sim
        model: ActuationModel = self.model
        q = sim.q
        measured = sim.v[model.u_index]
        sol = model.update_actuators(q[self._act_q], measured, q_guess=q)
        self.mapping_residual = float(sol.residual)
        self.max_mapping_residual = max(self.max_mapping_residual, self.mapping_residual)
        if not sol.converged:
            self.unclosed_cycles += 1
        x = self._solve_or_hold()
        ud = x[model.n_base :]
        self.u_ref = np.clip(self.u_ref + ud * self.dt, self._qmin, self._qmax)
        self.scene.set_command_positions(self.u_ref)
        self.scene.set_command_velocities(ud)
        sim.set_position_reference(self.u_ref, ud)
        self.cycle_time = time.perf_counter() - t0
        sim.step(self.substeps)
        self.cycles += 1
        return x
