"""The torque control loop in actuation space, on a closed-loop simulation in torque mode.

Every control period :class:`ActuationTorqueLoop` reads the measured actuator
positions and the actuation velocities ``ũ̇ = (v_b, u̇)``, closes the loops on them
(``u ↦ q``, 6.3.2) and updates the :class:`~wbc.actuation.ActuationModel` there, runs
the bindings (desired task accelerations), solves the ``actuation_tsid`` problem
(6.3, 6.5) for ``(ũ̈, τ_u, f)`` and sends the actuator forces and torques ``τ_u`` as
feed-forward plus a low-gain PD on the integrated actuator reference, as
:class:`~wbc.torque_loop.TorqueLoop` does for tree robots (section 6.2.2). Only the
actuators are commanded: the passive joints of the mechanism get no torque, and the
loop-closure forces stay inside the simulated mechanism (``Ĝᵀ Kᵀ = 0``).

Bad data is handled as in :class:`~wbc.torque_loop.TorqueLoop`: events, never exceptions.
"""

from __future__ import annotations

import time

import numpy as np

from ..loop import LoopEvent
from ..scenes.actuation_tsid import ActuationTSIDScene
from ..scenes.base import Scene
from ..sim import Simulation
from ..torque_loop import TorqueLoop
from .model import ActuationModel
from .sim import ClosedLoopSimulation

__all__ = ["STROKE_INFLUENCE", "ActuationTorqueLoop", "limit_influence"]

#: influence distance of a linear actuator's limit avoidance, as a share of its stroke
#: (a revolute joint's 0.15 rad, read as metres, would span a whole ankle actuator)
STROKE_INFLUENCE = 0.1


def limit_influence(robot, revolute: float = 0.15) -> float | list[float]:
    """Influence distances of the actuated joints' limit avoidance (rad or m).

    ``revolute`` (rad) on revolute joints, :data:`STROKE_INFLUENCE` of the stroke on
    prismatic ones; ``revolute`` itself when every actuated joint is revolute.
    """
    model = robot.model
    lo, hi = robot.position_limits
    prismatic = [
        model.joints[model.getJointId(j)].shortname().startswith("JointModelP")
        for j in robot.actuated_joints
    ]
    if not any(prismatic):
        return float(revolute)
    return [
        STROKE_INFLUENCE * float(h - lw) if p else float(revolute)
        for p, lw, h in zip(prismatic, lo, hi, strict=True)
    ]


class ActuationTorqueLoop(TorqueLoop):
    """Run an ``actuation_tsid`` scene in torque mode on a :class:`ClosedLoopSimulation`.

    Arguments as :class:`~wbc.torque_loop.TorqueLoop`; the scene's model is an
    :class:`~wbc.actuation.ActuationModel` of the simulated robot. The PD gains act on
    the actuators (N/m on a linear actuator, N·m/rad on a revolute one).

    Attributes:
        mapping_residual, max_mapping_residual, unclosed_cycles: as
            :class:`~wbc.actuation.loop.ActuationLoop` (the loops the last cycles closed
            on the measured actuators).

    Raises:
        ValueError: as :class:`~wbc.torque_loop.TorqueLoop`; a scene that is not
            ``actuation_tsid`` or a simulation without loop projection.
    """

    def _check_scene(self, sim: Simulation, scene: Scene) -> None:
        if not isinstance(scene, ActuationTSIDScene):
            raise ValueError(f"ActuationTorqueLoop runs actuation_tsid, not {type(scene).__name__}")
        if not isinstance(sim, ClosedLoopSimulation):
            raise ValueError("ActuationTorqueLoop needs a ClosedLoopSimulation")
        if scene.model.robot is not sim.robot:
            raise ValueError("the simulation and the scene must use the same robot")

    def _close(self) -> None:
        # The robot reports its actuators: the model closes the loops on them.
        sim, model = self.sim, self.model
        q = sim.q
        sol = model.update_actuators(q[self._act_q], sim.v[model.u_index], q_guess=q)
        self.mapping_residual = float(sol.residual)
        self.max_mapping_residual = max(self.max_mapping_residual, self.mapping_residual)
        if not sol.converged:
            self.unclosed_cycles += 1

    def reset_reference(self) -> None:
        """Restart the actuator reference from the simulation's measured actuators."""
        self.q_ref[:] = self.sim.joint_positions
        self.qd_ref[:] = self.sim.joint_velocities
        self.mapping_residual = 0.0
        self.max_mapping_residual = 0.0
        self.unclosed_cycles = 0

    def step(self) -> np.ndarray:
        """One control cycle plus the physics steps up to the next; returns ``τ_u``."""
        t0 = time.perf_counter()
        sim = self.sim
        model: ActuationModel = self.model
        self._close()
        self._update_bindings("acceleration")
        t1 = time.perf_counter()
        x = self.solver.solve(self.scene.build_problem())
        self.solve_time = time.perf_counter() - t1
        udd, tau, _ = self.scene.split(x)
        if self.solver.info.fallback or not np.isfinite(x).all():
            self.fallbacks += 1
            status = self.solver.info.status
            self.events.append(
                LoopEvent(sim.time, "", "solver_fallback", f"{status}; last forces kept")
            )
            if not self._have_torque:
                self.torque[:] = 0.0
            uddot = np.zeros_like(self.qd_ref)
        else:
            self.solution[:] = x
            self.torque[:] = tau
            uddot = udd[model.n_base :]
            self._have_torque = True
        np.clip(self.torque, -self.effort_limit, self.effort_limit, out=self.torque)
        u, ud = sim.joint_positions, sim.joint_velocities
        self._integrate(u, ud, uddot)
        self.command[:] = self.torque + self.kp * (self.q_ref - u) + self.kd * (self.qd_ref - ud)
        sim.set_torque(self.torque, self.kp, self.kd, self.q_ref, self.qd_ref)
        self.cycle_time = time.perf_counter() - t0
        sim.step(self.substeps)
        self.cycles += 1
        return self.torque
