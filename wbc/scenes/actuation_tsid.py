"""``actuation_tsid`` scene: acceleration/force-level WBC in actuation space (thesis 6.3–6.6).

Decision variables (6.5): ``x = (ũ̈, τ_u, f_1 … f_c)`` with ``ũ̈ = (v̇_b, ü)`` the
actuation accelerations (floating base first, 6.3.3), ``τ_u`` the actuator forces
and torques and ``f_j`` the contact wrenches (world-aligned, at the contact frame).
Per level ``min Σ_i ‖W_i (J_u,i ũ̈ + J̇_u,i ũ̇ − v̇_d,i)‖² + ε‖x‖²`` subject to (6.6)

* the equations of motion in actuation space ``H_u ũ̈ + h_u = Sᵀ τ_u + Σ_j J_cu,jᵀ f_j``
  with ``H_u`` of (6.4) and ``h_u`` from the same projection,
* rigid contacts ``J_cu,j ũ̈ = −J̇_cu,j ũ̇``,
* actuator force boxes ``τ_um ≤ τ_u ≤ τ_uM`` (6.3),
* optionally actuator velocity and position boxes as acceleration bounds for one
  period ``dt``: ``u̇ + ü dt`` and ``u + u̇ dt + ½ ü dt²`` inside their boxes,
* unilateral contacts ``f_z ≥ 0`` and a linearized friction pyramid;

plus ``ε_f ‖P f‖²`` on the internal contact wrenches.

``QPSolver`` solves it; the loop-closure forces never appear because ``Ĝᵀ Kᵀ = 0``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..actuation.model import ActuationModel
from ..problem import Level, Problem
from ..tasks import Task
from .acceleration_tsid import ForceRegularizedProblem, internal_force_hessian
from .base import Scene, check_nonnegative, contact_frame_ids

__all__ = ["ActuationTSIDScene"]

_BIG = 1e20  # proxsuite reads this as "no bound"


class ActuationTSIDScene(Scene):
    """Tasks on actuation accelerations with EOM, contacts and actuator boxes (6.3).

    Args:
        model: actuation-space robot model (update it each cycle first).
        tasks: tasks; their references are desired task accelerations.
        contacts: frames in rigid contact with the world.
        friction: friction coefficient μ of the pyramid ``|f_x|, |f_y| ≤ μ f_z``.
        force_limits: bound ``τ_u`` by the actuators' effort limits.
        dt: control period (s) for the velocity and position boxes.
        velocity_limits: keep ``u̇ + ü dt`` inside the actuator velocity box.
        position_limits: keep ``u + u̇ dt + ½ ü dt²`` inside the actuator stroke.
        regularization: ε on every decision variable.
        force_regularization: ε_f on the internal contact wrenches (those without a
            base wrench, ``ε_f (I − Gᵀ (G Gᵀ)⁻¹ G)``, as in ``acceleration_tsid``): it
            picks how the feet share the load without biasing the tasks. Without it the
            wrenches are unique only up to ε: on the legs two solvers given the same
            problem returned wrenches 9 mN apart after 7 to 15 iterations, with 1e-5 the
            same answer (5e-14) after 10.

    Raises:
        ValueError: ``model`` is not an ActuationModel, negative ``friction`` or
            ``regularization``, non-positive ``dt``.
        KeyError: unknown contact frame or task frame/joint.
    """

    level = "acceleration"

    def __init__(
        self,
        model: ActuationModel,
        tasks: Sequence[Task],
        contacts: Sequence[str] = (),
        friction: float = 0.7,
        force_limits: bool = True,
        dt: float = 0.002,
        velocity_limits: bool = False,
        position_limits: bool = False,
        regularization: float = 1e-8,
        force_regularization: float = 1e-5,
    ):
        if not isinstance(model, ActuationModel):
            raise ValueError(f"model must be an ActuationModel, got {type(model).__name__}")
        self.friction = check_nonnegative("friction", friction)
        reg = check_nonnegative("regularization", regularization)
        self._freg = check_nonnegative("force_regularization", force_regularization)
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        self.contacts = tuple(contacts)
        self._contact_ids = contact_frame_ids(model, self.contacts)
        self.force_limits = bool(force_limits)
        self.dt = float(dt)
        self.velocity_limits = bool(velocity_limits)
        self.position_limits = bool(position_limits)
        self._reg = reg
        robot = model.robot
        self.n_act = len(robot.actuated_joints)
        self._act = model.n_base + np.arange(self.n_act)
        self._umin, self._umax = robot.position_limits
        self._vmax = robot.velocity_limit
        self._effort = robot.effort_limit
        super().__init__(model, tasks)

    def _variables(self) -> tuple[tuple[str, slice], ...]:
        nv, na, nc = self.nv, self.n_act, 6 * len(self._contact_ids)
        return (
            ("udd", slice(0, nv)),
            ("tau", slice(nv, nv + na)),
            ("f", slice(nv + na, nv + na + nc)),
        )

    def _make_problem(self, levels: list[Level]) -> Problem:
        nv, na, nc = self.nv, self.n_act, len(self._contact_ids)
        p = ForceRegularizedProblem.empty(self.n, levels, bounds=True)
        p.force_block = slice(nv + na, nv + na + 6 * nc)
        p.force_hessian = np.zeros((6 * nc, 6 * nc)) if self._freg > 0 else None
        self._eye_f = np.eye(6 * nc)
        self._Jc = np.zeros((6 * nc, nv))
        p.A = np.zeros((nv + 6 * nc, self.n))
        p.b = np.zeros(nv + 6 * nc)
        # Sᵀ τ: actuator k acts on actuation dof n_base + k (Ĝ is the identity there).
        p.A[self._act, nv + np.arange(na)] = -1.0
        p.C = np.zeros((4 * nc, self.n))
        p.l = np.full(4 * nc, -_BIG)
        p.u = np.zeros(4 * nc)
        mu = self.friction
        for j in range(nc):
            f0 = nv + na + 6 * j
            for r, (axis, sign) in enumerate(((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))):
                p.C[4 * j + r, f0 + axis] = sign
                p.C[4 * j + r, f0 + 2] = -mu
            p.lb[f0 + 2] = 0.0
        if self.force_limits:
            p.lb[nv : nv + na] = -self._effort
            p.ub[nv : nv + na] = self._effort
        p.regularization[:] = self._reg
        return p

    def _task_rhs(self, task: Task, out: np.ndarray) -> None:
        out[:] = task.reference - task.compute_jdot_qdot(self.model)

    def _build_constraints(self, problem: Problem) -> None:
        model, nv, na = self.model, self.nv, self.n_act
        A, b = problem.A, problem.b
        A[:nv, :nv] = model.mass_matrix()
        b[:nv] = -model.bias_forces()
        for j, fid in enumerate(self._contact_ids):
            Jc = model.relative_jacobian_by_id(0, fid, 0, self._Jc[6 * j : 6 * j + 6])
            f0 = nv + na + 6 * j
            A[:nv, f0 : f0 + 6] = -Jc.T
            A[nv + 6 * j : nv + 6 * j + 6, :nv] = Jc
            b[nv + 6 * j : nv + 6 * j + 6] = -model.jdot_qdot_by_id(0, fid, 0)
        if problem.force_hessian is not None:
            nb = model.n_base
            internal_force_hessian(
                self._Jc[:, :nb].T if nb else None, self._freg, self._eye_f, problem.force_hessian
            )
        lb, ub, act = problem.lb, problem.ub, self._act
        lb[act] = -np.inf
        ub[act] = np.inf
        u, ud, dt = model.actuator_positions, model.actuator_velocities, self.dt
        if self.velocity_limits:
            lb[act] = np.maximum(lb[act], (-self._vmax - ud) / dt)
            ub[act] = np.minimum(ub[act], (self._vmax - ud) / dt)
        if self.position_limits:
            lb[act] = np.maximum(lb[act], 2.0 * (self._umin - u - ud * dt) / dt**2)
            ub[act] = np.minimum(ub[act], 2.0 * (self._umax - u - ud * dt) / dt**2)
        np.maximum(ub, lb, out=ub)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(ũ̈, τ_u, f)`` of a solution; ``f`` is ``(contacts, 6)``."""
        nv, na = self.nv, self.n_act
        return x[:nv], x[nv : nv + na], x[nv + na :].reshape(-1, 6)

    def eom_residual(self, x: np.ndarray) -> float:
        """``‖H_u ũ̈ + h_u − Sᵀτ − Σ J_cuᵀ f‖∞`` of the last built problem."""
        p = self.problem
        nv = self.nv
        return float(np.max(np.abs(p.A[:nv] @ x - p.b[:nv])))
