"""The torque control loop: an acceleration scene on MuJoCo in torque mode (section 6.2.2).

Every control period (default 1 kHz, the physics rate) the loop reads ``q``,
``q̇`` from the simulation, updates the robot model, runs the bindings (desired
task accelerations), builds and solves the scene's problem and sends

    τ_cmd = τ + K_p (q_r − q) + K_d (q̇_r − q̇)

to the actuated joints: the scene's torques ``τ`` as feed-forward plus a low-gain
joint PD on the reference obtained by integrating the solution's ``q̈``,
``q̇_r ← q̇_r + q̈ Δt``, ``q_r ← q_r + q̇_r Δt``, each relaxing towards the
measured state with a time constant ``T`` (a leak of ``Δt/T`` per cycle) and kept
within ``max_deviation`` of it, so that an unmodelled disturbance never winds up
the PD. The feed-forward compensates the modelled dynamics; the PD, as on the
thesis robots, absorbs what the model misses over short horizons.

Failures never stop the loop: a solve that falls back (infeasible, not
converged) or returns non-finite values keeps the last valid torques and holds
the reference (``q̈ = 0``), and is recorded in :attr:`TorqueLoop.events`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from .bindings import Binding
from .loop import Loop, LoopEvent
from .scenes.base import Scene
from .sim import Simulation
from .solvers.base import Solver

__all__ = ["TorqueLoop"]


class TorqueLoop(Loop):
    """Run an acceleration-level scene in torque mode on a :class:`~wbc.sim.Simulation`.

    Args:
        sim: the simulation (its robot must be the scene model's robot).
        scene: an acceleration scene with ``joint_torques(x)`` (``acceleration_tsid``,
            or ``acceleration`` on a fixed-base robot).
        solver: the solver.
        bindings: controller bindings, at most one per task.
        rate: control rate (Hz); the physics rate must be an integer multiple.
        kp: joint PD stiffness (scalar or one per actuated joint, N·m/rad); default
            10 % of the robot's servo stiffness.
        kd: joint PD damping (N·m·s/rad); default 10 % of the servo damping.
        reference_time_constant: time constant (s) with which the integrated
            reference relaxes towards the measured joint state.
        max_deviation: largest distance of the integrated reference from the measured
            joint positions (rad) and velocities (rad/s, ten times this value).

    Raises:
        ValueError: bad rate or gains, a scene that is not on acceleration level or
            gives no torques for this robot, bindings not of the scene's tasks.
    """

    def __init__(
        self,
        sim: Simulation,
        scene: Scene,
        solver: Solver,
        bindings: Sequence[Binding] = (),
        rate: float = 1000.0,
        kp=None,
        kd=None,
        reference_time_constant: float = 0.1,
        max_deviation: float = 0.05,
    ):
        na = len(scene.model.robot.actuated_joints)
        # The integrated reference, filled by reset_reference() at the end of Loop.__init__.
        self.q_ref = np.zeros(na)
        self.qd_ref = np.zeros(na)
        super().__init__(sim, scene, solver, bindings, rate)
        if not np.isfinite(max_deviation) or max_deviation <= 0:
            raise ValueError(f"max_deviation must be positive, got {max_deviation!r}")
        if not np.isfinite(reference_time_constant) or reference_time_constant <= 0:
            raise ValueError(
                f"reference_time_constant must be positive, got {reference_time_constant!r}"
            )
        robot = scene.model.robot
        self.kp = self._gain("kp", 0.1 * robot.servo_kp if kp is None else kp, na)
        self.kd = self._gain("kd", 0.1 * robot.servo_kv if kd is None else kd, na)
        self.max_deviation = float(max_deviation)
        # Pure integration of q̈ is a random walk away from the measured state (the WBC
        # corrects the robot, not the reference); a first-order leak bounds it.
        self._leak = min(1.0, self.dt / float(reference_time_constant))
        self.effort_limit = robot.effort_limit
        #: feed-forward torques of the last cycle (N·m)
        self.torque = np.zeros(na)
        #: total commanded torques (feed-forward + PD) of the last cycle (N·m)
        self.command = np.zeros(na)
        self.fallbacks = 0
        self._have_torque = False

    def _check_scene(self, sim: Simulation, scene: Scene) -> None:
        if scene.level != "acceleration" or not hasattr(scene, "joint_torques"):
            raise ValueError(
                f"scene {type(scene).__name__} is not an acceleration scene with torques"
            )
        robot = scene.model.robot
        if robot is not sim.robot:
            raise ValueError("the simulation and the scene must use the same robot")
        if robot.floating_base and not hasattr(scene, "contacts"):
            raise ValueError(
                f"robot {robot.name!r} has a floating base: use the acceleration_tsid scene"
            )

    @staticmethod
    def _gain(field: str, value, n: int) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        if arr.shape != (n,) or not np.isfinite(arr).all() or (arr < 0).any():
            raise ValueError(f"{field} must be {n} finite non-negative values")
        return arr.copy()

    # -- state ---------------------------------------------------------------------
    def reset_reference(self) -> None:
        """Restart the integrated reference from the simulation's current state.

        A scene with contact anchors (``acceleration_tsid``) holds its contacts where
        they are now.
        """
        self.q_ref[:] = self.sim.joint_positions
        self.qd_ref[:] = self.sim.joint_velocities
        anchor = getattr(self.scene, "anchor_contacts", None)
        if anchor is not None:
            self.model.update(self.sim.q, self.sim.v)
            anchor()

    # -- running -------------------------------------------------------------------
    def step(self) -> np.ndarray:
        """One control cycle plus the physics steps up to the next; returns the torques."""
        t0 = time.perf_counter()
        sim, model = self.sim, self.model
        q, v = sim.q, sim.v
        model.update(q, v)
        self._update_bindings("acceleration")
        t1 = time.perf_counter()
        x = self.solver.solve(self.scene.build_problem())
        self.solve_time = time.perf_counter() - t1
        ok = not self.solver.info.fallback and np.isfinite(x).all()
        tau = self.scene.joint_torques(x) if ok else None
        if tau is not None and np.isfinite(tau).all():
            self.solution[:] = x
            self.torque[:] = tau
            qdd = x[self._act_v]
            self._have_torque = True
        else:
            self.fallbacks += 1
            self.events.append(
                LoopEvent(
                    sim.time,
                    "",
                    "solver_fallback",
                    f"{self.solver.info.status}; last torques kept, reference held",
                )
            )
            if not self._have_torque:
                self.torque[:] = 0.0
            qdd = np.zeros_like(self.qd_ref)
        np.clip(self.torque, -self.effort_limit, self.effort_limit, out=self.torque)
        self._integrate(q[self._act_q], v[self._act_v], qdd)
        self.command[:] = (
            self.torque
            + self.kp * (self.q_ref - q[self._act_q])
            + self.kd * (self.qd_ref - v[self._act_v])
        )
        sim.set_torque(self.torque, self.kp, self.kd, self.q_ref, self.qd_ref)
        self.cycle_time = time.perf_counter() - t0
        sim.step(self.substeps)
        self.cycles += 1
        return self.torque

    def _integrate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        dt, dev = self.dt, self.max_deviation
        a = self._leak
        self.qd_ref += qdd * dt + a * (qd - self.qd_ref)
        np.clip(self.qd_ref, qd - 10.0 * dev, qd + 10.0 * dev, out=self.qd_ref)
        self.q_ref += self.qd_ref * dt + a * (q - self.q_ref)
        np.clip(self.q_ref, q - dev, q + dev, out=self.q_ref)
        np.clip(self.q_ref, self._qmin, self._qmax, out=self.q_ref)
