"""MuJoCo simulation of a hybrid robot with its loops projected closed after every step.

MuJoCo closes kinematic loops with soft equality constraints: a stiff impedance
pulls the loop points together, but under load and in fast motion they stay apart
by 1e-7–1e-5 m (the impedance cannot be made harder than MuJoCo's time-constant
safety of two timesteps, and direct stiffness above that diverges). The spanning-tree
mapping of :class:`~robots.hybrid.ClosedLoopKinematics` closes them to 1e-10.

:class:`ClosedLoopSimulation` adds a post-stabilization step (constraint projection,
as in Cline & Pai's post-step stabilization): after each MuJoCo step the state is
projected onto the loop-closure manifold, keeping the floating base and the
actuator positions and velocities, ``q ← (u ↦ q)``, ``q̇ ← Ĝ ũ̇`` (6.2). MuJoCo's
own loop equalities stay in the model and carry the loop forces within the step;
the projection moves the passive joints by that step's violation only.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robots.hybrid import ClosedLoopKinematics, HybridRobot, UnreachableError

from ..sim import Simulation, SimulationDiverged
from .model import ActuationModel

__all__ = ["ClosedLoopSimulation"]


class ClosedLoopSimulation(Simulation):
    """A :class:`~wbc.sim.Simulation` whose loops are projected closed after every step.

    Args:
        robot: a hybrid robot.
        physics_hz: physics rate (Hz).
        model: optional MuJoCo model to simulate instead of ``robot.mj_model``.
        tol: loop residual tolerance of the position projection (m).

    Attributes:
        step_violation: largest loop violation (m) MuJoCo left within one step, over
            the steps since the last :meth:`reset` (measured before each projection).
        last_violation: the violation of the latest step (m).
        projections: physics steps projected since the last :meth:`reset`.

    Raises:
        ValueError: ``robot`` is not a hybrid robot with loops; non-positive ``tol``.
    """

    def __init__(
        self, robot: HybridRobot, physics_hz: float = 1000.0, model=None, tol: float = 1e-12
    ):
        if not isinstance(robot, HybridRobot) or not robot.loops:
            raise ValueError(f"robot must be a hybrid robot with loops, got {robot.name!r}")
        if not np.isfinite(tol) or tol <= 0:
            raise ValueError(f"tol must be positive, got {tol!r}")
        self.kin = ClosedLoopKinematics(robot)
        # Its compiled K and Ĝ (shared pinocchio data with its own kinematics) drive the
        # Newton steps of the projection.
        self._model = ActuationModel(robot)
        self.tol = float(tol)
        self.step_violation = 0.0
        self.last_violation = 0.0
        self.projections = 0
        super().__init__(robot, physics_hz=physics_hz, model=model)

    def reset(self, q: np.ndarray | None = None, v: np.ndarray | None = None) -> None:
        """Set the state as :meth:`Simulation.reset`, projected onto closed loops first."""
        super().reset(q, v)
        self._project()
        self.step_violation = 0.0
        self.last_violation = 0.0
        self.projections = 0

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps, projecting the loops closed after each one.

        Raises:
            SimulationDiverged: as :meth:`Simulation.step`, or a step that left the
                actuators where no closed configuration exists (a mechanism torn apart,
                e.g. by a fall); the state from before this call is restored.
        """
        d = self.data
        snapshot = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time)
        for _ in range(n):
            super().step(1)
            try:
                self.last_violation = self._project()
            except UnreachableError as err:
                d.qpos[:], d.qvel[:], d.act[:], d.time = snapshot
                mujoco.mj_forward(self.model, d)
                raise SimulationDiverged(
                    f"the loops of {self.robot.name!r} do not close after t = {d.time:.4f} s "
                    f"({err}); state restored to before the call"
                ) from None
            self.step_violation = max(self.step_violation, self.last_violation)
            self.projections += 1

    def loop_residual(self) -> float:
        """MuJoCo's largest loop-equality violation in the current state (m)."""
        d = self.data
        rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        return float(np.max(np.abs(d.efc_pos[rows]))) if rows.any() else 0.0

    def _project(self) -> float:
        robot, d = self.robot, self.data
        nq, nv = self._robot_nq, self._robot_nv
        q = robot.q_from_mj(d.qpos[:nq])
        v = robot.v_from_mj(q, d.qvel[:nv])
        projected = self._newton(q, v)
        if projected is None:
            # Singular or slow: the damped (Levenberg–Marquardt) mapping of the kinematics.
            projected = self.kin.project(q, v, tol=self.tol)
        q, v, before = projected
        d.qpos[:nq] = robot.q_to_mj(q)
        d.qvel[:nv] = robot.v_to_mj(q, v)
        # Positions, Jacobians, constraint rows and sensors of the projected state.
        mujoco.mj_forward(self.model, d)
        return before

    def _newton(self, q: np.ndarray, v: np.ndarray):
        """Newton on the passive dofs with the compiled ``K_p⁻¹`` and ``Ĝ`` of the model.

        Returns ``(q, v, violation)`` like :meth:`ClosedLoopKinematics.project`, or None
        when the model's Newton steps do not close the loops (singular or slow).
        """
        model = self._model
        before = float(np.max(np.abs(self.kin.residual(q))))
        u = q[self.robot.actuated_q]
        # max_iter and a residual check instead of the kinematics' fallback: the
        # caller's fallback also projects the velocity.
        try:
            sol = model.update_actuators(u, q_guess=q, tol=self.tol, max_iter=8)
        except UnreachableError:  # the damped projection decides
            return None
        if not sol.converged or not model.compiled_map:
            return None
        return sol.q, model.G_hat @ v[model.u_index], before
