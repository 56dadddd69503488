"""``acceleration_tsid`` scene: task-space inverse dynamics with contacts (2.16, table 6.3).

Decision variables ``x = (q̈, τ, f)``: joint accelerations (nv, floating base
first), torques of the actuated joints (na) and the wrenches of the k surface
contacts (6k, :mod:`wbc.contacts`). Per level the cost is the weighted task sum
``Σ_i ‖W_i (J_i q̈ + J̇_i q̇ − v̇_d,i)‖²`` plus a small ``ε_f ‖P f‖²`` and
``ε ‖q̈‖²``. ``P = I − Gᵀ (G Gᵀ)⁻¹ G`` projects onto the internal forces, the
wrenches that do not act on the floating base (``G = J_c,uᵀ``, the unactuated
rows of the equations of motion): the regularization picks how the feet share
the load without biasing any task, since the net contact wrench is left free (``τ`` is fixed by the
equations of motion and not regularized, so both forms below have the same
optimum); the hard constraints are

* equations of motion with the actuation matrix ``S`` (2.23, B.2):
  ``H q̈ − Sᵀ τ − J_cᵀ f = −h``;
* rigid, non-moving contacts: ``J_c q̈ = −J̇_c q̇`` (2.16), optionally with a
  feedback ``+ K_p e_c − K_d v_c`` on the pose error ``e_c = log(M_c⁻¹ M_c,0)`` of
  each contact frame from the pose it had when the scene was made (or at
  :meth:`AccelerationTSIDScene.anchor_contacts`) and its velocity ``v_c``
  (``LOCAL`` axes): with the pure form an unloaded foot (``f_z = 0``) drifts off,
  since nothing but the model holds it;
* contact wrench limits: friction pyramid, centre of pressure and torsion rows
  ``C f ≤ 0``, normal forces ``f_z ≥ f_min``;
* torque limits ``τ_m ≤ τ ≤ τ_M`` (bounds on ``τ``).

The *reduced* form drops ``τ``: only the nb = nv − na unactuated (floating-base)
rows of the equations of motion remain equalities, ``H_u q̈ − J_c,uᵀ f = −h_u``;
the torques ``τ = H_a q̈ + h_a − J_c,aᵀ f`` are recovered afterwards and their
limits become inequality rows on ``(q̈, f)``. Both forms have the same solution.

Everything the constraints and the tasks need (H, h, joint Jacobians, the centre of
mass and its Jacobian, the zero-acceleration forward pass for ``J̇ q̇``) comes from
the one ``pinocchio.computeAllTerms`` of the model's update
(:meth:`~wbc.robot_model.RobotModel.compute_all_terms`), copied into buffers
allocated once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .. import kernels
from ..contacts import CONSTRAINT_ROWS, ContactSet
from ..problem import Level, Problem
from ..robot_model import RobotModel
from ..tasks import Task
from .base import Scene

__all__ = ["AccelerationTSIDScene", "ForceRegularizedProblem", "internal_force_hessian"]


class ForceRegularizedProblem(Problem):
    """A problem whose cost adds ``ε_f P`` to the Hessian block of the wrenches."""

    force_block: slice = slice(0, 0)
    force_hessian: np.ndarray | None = None

    def cost(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        H, g = super().cost(k)
        if self.force_hessian is not None:
            fs = self.force_block
            H[fs, fs] += self.force_hessian
        return H, g


def internal_force_hessian(
    G: np.ndarray | None, eps: float, eye: np.ndarray, out: np.ndarray
) -> None:
    """Write ``ε_f (I − Gᵀ (G Gᵀ)⁻¹ G)`` into ``out``: the regularization of internal forces.

    Args:
        G: ``J_c,uᵀ``, the rows of the contact Jacobians' transpose on the unactuated
            (floating-base) dofs: the base wrench of ``f``; None for a fixed base
            (every wrench is then regularized).
        eps: ``ε_f``.
        eye: identity of the wrench dimension.
        out: output (wrench dimension squared).
    """
    if G is None:
        np.multiply(eye, eps, out=out)
        return
    if kernels.internal_force_projector(G, eps, out):
        return
    np.matmul(G.T, np.linalg.solve(G @ G.T, G), out=out)
    np.subtract(eye, out, out=out)
    out *= eps


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as a slice when it is a contiguous ascending run, else unchanged."""
    if index.size and (np.diff(index) == 1).all():
        return slice(int(index[0]), int(index[-1]) + 1)
    return index


# Infinite bounds as proxsuite expects them (it treats |bound| >= 1e20 as absent).
_INF = 1e20


class AccelerationTSIDScene(Scene):
    """Task-space inverse dynamics on a floating- or fixed-base robot (2.16).

    Args:
        model: robot model (update it each cycle before :meth:`build_problem`).
        tasks: tasks; their references are desired task accelerations.
        contacts: surface contact frames (``robot.contact_frames`` or task frames
            mapping to them, e.g. ``("left_foot", "right_foot")``), rigid and
            non-moving; they must rest on the floor in the model's current state.
        friction: friction coefficient μ of the floor.
        min_normal_force: lower bound on each contact's normal force (N).
        torque_limits: symmetric limits ``|τ| ≤ τ_M`` per actuated joint (na, > 0);
            default the robot's effort limits.
        reduced: solve the reduced form (q̈ and f only).
        regularization: ε on q̈.
        force_regularization: ε_f on the internal contact wrenches.
        floor_height: height of the floor (m) for the contact check.
        contact_tolerance: accepted contact distance/tilt from the floor (m, rad).
        support_margin: shrinks each contact's CoP rectangle on every side (m).
        contact_gains: ``(K_p, K_d)`` of the contact feedback (1/s², 1/s, ≥ 0);
            ``(0, 0)`` is the pure rigid-contact constraint of 2.16.
        joint_weights: least-squares joint weights (nv), used by the fallback.

    Raises:
        KeyError: unknown contact frame or task frame/joint.
        ValueError: an actuation-space model, a contact off the floor, torque limits of
            the wrong size or not positive, negative regularization, bad friction.
    """

    level = "acceleration"

    def __init__(
        self,
        model: RobotModel,
        tasks: Sequence[Task],
        contacts: Sequence[str] = (),
        friction: float = 0.7,
        min_normal_force: float = 0.0,
        torque_limits=None,
        reduced: bool = False,
        regularization: float = 1e-8,
        force_regularization: float = 1e-5,
        floor_height: float = 0.0,
        contact_tolerance: float = 0.01,
        support_margin: float = 0.01,
        contact_gains: tuple[float, float] = (0.0, 0.0),
        joint_weights=None,
    ):
        for field, value in (
            ("regularization", regularization),
            ("force_regularization", force_regularization),
        ):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{field} must be non-negative, got {value!r}")
        gains = np.asarray(contact_gains, dtype=float)
        if gains.shape != (2,) or not np.isfinite(gains).all() or (gains < 0).any():
            raise ValueError(f"contact_gains must be two gains >= 0, got {contact_gains!r}")
        self.contact_gains = (float(gains[0]), float(gains[1]))
        if isinstance(model, RobotModel) and type(model).update is not RobotModel.update:
            # the scene reads the dynamics of RobotModel.update's computeAllTerms
            raise ValueError(
                f"model must be a joint-space RobotModel, got {type(model).__name__} "
                "(actuation-space models go with the actuation_tsid scene)"
            )
        robot = model.robot
        self.contacts = ContactSet(
            model,
            contacts,
            friction,
            min_normal_force,
            floor_height,
            contact_tolerance,
            support_margin,
        )
        self.contacts.check_on_floor()
        self.reduced = bool(reduced)
        self._reg = float(regularization)
        self._freg = float(force_regularization)
        self._act = np.asarray(robot.actuated_v, dtype=int)
        self.na = len(self._act)
        nv = model.nv
        self._unact = np.setdiff1d(np.arange(nv), self._act)
        self.nb = len(self._unact)
        self._torque_limits = np.zeros(self.na)
        self._limits_version = 0
        self.torque_limits = robot.effort_limit if torque_limits is None else torque_limits
        # H, h, the joint Jacobians and the J̇ q̇ forward pass come from the model's update
        model.compute_all_terms()
        self._data = model.data
        self.nc = self.contacts.dim
        self._H = np.zeros((nv, nv))
        self._h = np.zeros(nv)
        self._Jc = np.zeros((self.nc, nv))
        self._drift = np.zeros(self.nc)
        self._lower = np.tril(np.ones((nv, nv), dtype=bool), -1)
        # Index arrays as slices where they are contiguous (a floating base first, then
        # the actuated joints): slicing writes in place, fancy indexing makes copies.
        self._act_ix = _as_slice(self._act)
        self._unact_ix = _as_slice(self._unact)
        self._anchors: list[pin.SE3] = []
        self._contact_ref = np.zeros(self.nc)
        self._contact_velocity = np.zeros(self.nc)
        self._log_buffers = (np.zeros((3, 3)), np.zeros(3))
        super().__init__(model, tasks, joint_weights)
        self.anchor_contacts()

    def anchor_contacts(self) -> None:
        """Hold the contacts at their current poses (in the model's last update)."""
        oMf = self.model.frame_placements
        self._anchors = [pin.SE3(oMf[int(fid)]) for fid in self.contacts.ids]
        # (R, p) of each contact frame and of its anchor: views, read without wrappers
        self._contact_poses = [
            (oMf[int(f)].rotation, oMf[int(f)].translation, a.rotation, a.translation)
            for f, a in zip(self.contacts.ids, self._anchors, strict=True)
        ]

    # -- configuration -------------------------------------------------------------------
    @property
    def torque_limits(self) -> np.ndarray:
        """Symmetric torque limits ``τ_M`` of the actuated joints (a copy)."""
        return self._torque_limits.copy()

    @torque_limits.setter
    def torque_limits(self, value) -> None:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(self.na, float(arr))
        if arr.shape != (self.na,):
            raise ValueError(
                f"torque_limits must have length {self.na} (actuated joints), got shape {arr.shape}"
            )
        if not np.isfinite(arr).all() or (arr <= 0).any():
            raise ValueError(f"torque_limits must be finite and positive, got {arr.tolist()}")
        self._torque_limits[:] = arr
        self._limits_version += 1

    # -- scene hooks ---------------------------------------------------------------------
    def _variables(self) -> tuple[tuple[str, slice], ...]:
        nv, na, nc = self.nv, self.na, self.contacts.dim
        if self.reduced:
            return (("qdd", slice(0, nv)), ("f", slice(nv, nv + nc)))
        return (
            ("qdd", slice(0, nv)),
            ("tau", slice(nv, nv + na)),
            ("f", slice(nv + na, nv + na + nc)),
        )

    def _make_problem(self, levels: list[Level]) -> Problem:
        nv, na, nc, n = self.nv, self.na, self.nc, self.n
        p = ForceRegularizedProblem.empty(n, levels, bounds=True)
        self._fs = dict(self.variables)["f"]
        fs = self._fs
        p.regularization[:] = 0.0
        p.regularization[: self.nv] = self._reg
        p.force_block = fs
        p.force_hessian = np.zeros((nc, nc))
        self._eye_f = np.eye(nc)
        n_eq = (self.nb if self.reduced else nv) + nc
        p.A = np.zeros((n_eq, n))
        p.b = np.zeros(n_eq)
        n_w = CONSTRAINT_ROWS * len(self.contacts)
        n_in = n_w + (na if self.reduced else 0)
        p.C = np.zeros((n_in, n))
        p.l = np.full(n_in, -_INF)
        p.u = np.zeros(n_in)
        p.C[:n_w, fs] = self.contacts.wrench_constraints
        p.lb[:] = -_INF
        p.ub[:] = _INF
        p.lb[fs.start + self.contacts.normal_force_indices()] = self.contacts.min_normal_force
        if not self.reduced:
            # Sᵀ: the torque of actuated joint i acts on dof act[i].
            p.A[self._act, nv + np.arange(na)] = -1.0
        self._n_w = n_w
        self._bounds_version = -1  # torque bounds written at the first build
        return p

    def _task_rhs(self, task: Task, out: np.ndarray) -> None:
        np.subtract(task.reference, task.compute_jdot_qdot(self.model), out=out)

    def _build_constraints(self, problem: Problem) -> None:
        data = self._data  # computeAllTerms of the model's update
        nv, nc = self.nv, self.nc
        H = self._H
        np.copyto(H, data.M)
        np.copyto(H, H.T, where=self._lower)  # computeAllTerms fills the upper triangle only
        h = self._h
        np.copyto(h, data.nle)
        Jc = self.contacts.jacobian(data, self._Jc)
        drift = self.contacts.drift(data, self._drift)
        fs = self._fs
        A, b = problem.A, problem.b
        act, unact = self._act_ix, self._unact_ix
        if self.reduced:
            nb = self.nb
            A[:nb, :nv] = H[unact]
            np.negative(Jc[:, unact].T, out=A[:nb, fs])
            np.negative(h[unact], out=b[:nb])
            row = nb
            n_w = self._n_w
            C = problem.C
            C[n_w:, :nv] = H[act]
            np.negative(Jc[:, act].T, out=C[n_w:, fs])
            np.subtract(-self._torque_limits, h[act], out=problem.l[n_w:])
            np.subtract(self._torque_limits, h[act], out=problem.u[n_w:])
        else:
            A[:nv, :nv] = H
            np.negative(Jc.T, out=A[:nv, fs])
            np.negative(h, out=b[:nv])
            row = nv
            if self._bounds_version != self._limits_version:
                ts = slice(nv, nv + self.na)
                np.negative(self._torque_limits, out=problem.lb[ts])
                problem.ub[ts] = self._torque_limits
                self._bounds_version = self._limits_version
        self._internal_force_hessian(Jc, problem.force_hessian)
        A[row : row + nc, :nv] = Jc
        ref = self._contact_reference(Jc)
        np.subtract(ref, drift, out=b[row : row + nc])

    def _internal_force_hessian(self, Jc: np.ndarray, out: np.ndarray) -> None:
        internal_force_hessian(
            Jc[:, self._unact_ix].T if self.nb else None, self._freg, self._eye_f, out
        )

    def _contact_reference(self, Jc: np.ndarray) -> np.ndarray:
        """Desired contact accelerations ``K_p e_c − K_d v_c`` (zero without gains)."""
        ref = self._contact_ref
        kp, kd = self.contact_gains
        if kp == 0.0 and kd == 0.0:
            return ref
        E, r = self._log_buffers
        for j, (R, p, R_a, p_a) in enumerate(self._contact_poses):
            kernels.contact_feedback(R, p, R_a, p_a, kp, E, r, ref[6 * j : 6 * j + 6])
        if kd:
            np.matmul(Jc, self.model.qd, out=self._contact_velocity)
            self._contact_velocity *= kd
            ref -= self._contact_velocity
        return ref

    # -- solution ------------------------------------------------------------------------
    def accelerations(self, x: np.ndarray) -> np.ndarray:
        """Joint accelerations q̈ (nv) of a solution (a view)."""
        return x[: self.nv]

    def contact_wrenches(self, x: np.ndarray) -> np.ndarray:
        """Contact wrenches (k×6, contact axes: force N, moment N·m) of a solution."""
        return x[self._fs].reshape(len(self.contacts), 6)

    def joint_torques(self, x: np.ndarray) -> np.ndarray:
        """Torques of the actuated joints (na) of a solution of the last built problem.

        The full form returns its ``τ``; the reduced form recovers
        ``τ = H_a q̈ + h_a − J_c,aᵀ f`` (2.23).
        """
        if not self.reduced:
            return x[self.nv : self.nv + self.na].copy()
        act = self._act_ix
        qdd, f = x[: self.nv], x[self._fs]
        return self._H[act] @ qdd + self._h[act] - self._Jc[:, act].T @ f

    def dynamics_residual(self, x: np.ndarray) -> np.ndarray:
        """``H q̈ + h − Sᵀ τ − J_cᵀ f`` (nv) for the last built problem (N·m, N)."""
        qdd, f = x[: self.nv], x[self._fs]
        r = self._H @ qdd + self._h - self._Jc.T @ f
        r[self._act] -= self.joint_torques(x)
        return r

    def contact_acceleration(self, x: np.ndarray) -> np.ndarray:
        """Spatial accelerations ``J_c q̈ + J̇_c q̇`` of the contacts (6k) for a solution."""
        return self._Jc @ x[: self.nv] + self._drift

    @property
    def contact_reference(self) -> np.ndarray:
        """Desired contact accelerations of the last built problem (6k, zero without gains)."""
        return self._contact_ref.copy()

    def describe(self) -> dict:
        """Scene configuration as plain data."""
        d = super().describe()
        d.update(
            self.contacts.describe(),
            reduced=self.reduced,
            torque_limits=self._torque_limits.tolist(),
        )
        return d
