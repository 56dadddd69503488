"""Robot model in the actuation space of a series-parallel hybrid robot (thesis 6.3.3).

:class:`ActuationModel` is a :class:`~wbc.robot_model.RobotModel` whose dofs are the
actuation coordinates ``ũ = (u_b, u)`` (6.3.3: the floating base as a virtual 6-dof
linkage, then the actuators) instead of the spanning-tree joints. Every Jacobian it
hands out is already mapped, ``J_u = J G G_u⁻¹`` (6.2), its mass matrix and bias are
``H_u``, ``h_u`` (6.4), and its drifts include the loop-closure acceleration, so the
library's tasks, scenes and solvers work on it unchanged.

A serial robot (no loops) gives ``G = I`` and ``Ĝ`` the selection of its actuated
dofs: the same scenes then solve the tree-type problem, which is how the thesis
compares hybrid and serial models (table 6.4).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from robots import Robot
from robots.hybrid import ClosedLoopKinematics, HybridRobot, LoopSolution

from ..robot_model import RobotModel
from . import kernels

__all__ = ["ActuationModel"]


def _finite(field: str, value, size: int) -> np.ndarray:
    """``value`` as a float vector of ``size``, or ``ValueError`` naming ``field``."""
    arr = (
        value
        if type(value) is np.ndarray and value.dtype == float
        else np.asarray(value, dtype=float)
    )
    # One dot product catches NaN and inf.
    if arr.shape != (size,) or not math.isfinite(arr @ arr):
        raise ValueError(f"{field} must be a finite vector of size {size}, got shape {arr.shape}")
    return arr


class ActuationModel(RobotModel):
    """Kinematics and dynamics in actuation space, computed once per control cycle.

    The tree quantities come from a :class:`~wbc.robot_model.RobotModel` of the
    spanning tree (:attr:`tree`, updated here with ``q̇ = Ĝ ũ̇``); this class maps
    them. Only the public robot-model interface and its documented id-based
    ``relative_jacobian_by_id`` / ``jdot_qdot_by_id`` are used, so tree-model speed-ups carry over.

    Args:
        robot: a :class:`~robots.hybrid.HybridRobot` (loops resolved through ``G``)
            or any catalog robot (``Ĝ`` selects its base and actuated dofs).
        damping: damping of the inverses used at singular mechanism configurations
            (the cycle goes on with a damped ``Ĝ``; :attr:`singular_cycles` counts).

    Attributes:
        tree: robot model of the spanning tree.
        nv: number of actuation coordinates ``N_p`` (+6 for a floating base); the
            width of every Jacobian and the size of ``qd``.
        q: spanning-tree configuration of the last update (closed loops).
        qd: actuation velocities ``ũ̇`` of the last update.
        tree_velocity: spanning-tree velocity ``q̇ = Ĝ ũ̇``.
        G_hat: ``G G_u⁻¹`` of the last update (``N_n × nv``), computed as
            ``Ĝ[p] = −K_p⁻¹ K_u`` from the loop Jacobian's passive block ``K_p``.
        condition: 1-norm condition number of ``K_p`` (singular exactly where ``G_u``
            is); above ``kin.singular_condition`` the damped maps are used.
        n_base: 6 for a floating base, else 0; actuator ``k`` is dof ``n_base + k``.
        singular_cycles: updates that needed the damped maps.
    """

    def __init__(self, robot: Robot, damping: float = 1e-3):
        self.robot = robot
        self.model = robot.model
        self.tree = RobotModel(robot)
        self.data = self.tree.data
        # the tree's frame placements (views that every update refreshes), read by bindings
        self.frame_placements = self.tree.frame_placements
        self._dyn_data = self.model.createData()
        self.nq = self.model.nq
        self.tree_nv = self.model.nv
        self.hybrid = isinstance(robot, HybridRobot) and bool(robot.loops)
        base = np.arange(6) if robot.floating_base else np.arange(0)
        self.n_base = len(base)
        self.u_index = np.concatenate([base, np.asarray(robot.actuated_v, dtype=int)])
        self.nv = len(self.u_index)
        self.damping = float(damping)
        if self.hybrid:
            # The kinematics share the tree model's data: update() computes the tree once.
            self.kin = ClosedLoopKinematics(robot)
            self.kin.data = self.tree.data
            self._init_kernels(robot)
        else:
            self.kin = None
            self._K = np.zeros((0, self.tree_nv))
            self._selection = np.eye(self.tree_nv)[:, self.u_index]
        self._actuator_v = {j: self.n_base + k for k, j in enumerate(robot.actuated_joints)}
        self.q = robot.q0.copy()
        self.qd = np.zeros(self.nv)
        self.tree_velocity = np.zeros(self.tree_nv)
        self.G_hat = np.zeros((self.tree_nv, self.nv))
        self.singular_cycles = 0
        self.condition = 1.0
        self._cycle = 0
        self._dyn: dict[str, tuple[int, object]] = {}
        self._bias: tuple[int, np.ndarray] = (-1, np.zeros(self.tree_nv))
        self.update(self.q, self.qd)

    def _init_kernels(self, robot: HybridRobot) -> None:
        """Index sets and buffers of the compiled ``K`` and ``Ĝ`` (:mod:`.kernels`)."""
        model, nv = self.model, self.tree_nv
        loops = robot.loops
        self._passive = np.setdiff1d(np.arange(nv), self.u_index)
        nc = robot.n_constraints
        # Ĝ from the passive block of K needs as many loop equations as passive dofs.
        self._compiled = len(self._passive) == nc
        n_loops = len(loops)
        self._pa, self._pb = np.zeros((n_loops, 3)), np.zeros((n_loops, 3))
        self._Ra = np.zeros((n_loops, 3, 3))
        self._mask_a = np.zeros((n_loops, nv), dtype=np.bool_)
        self._mask_b = np.zeros((n_loops, nv), dtype=np.bool_)
        self._loop_rows = np.full((n_loops, 3), -1, dtype=np.int64)

        def support(fid: int) -> np.ndarray:
            mask = np.zeros(nv, dtype=np.bool_)
            for j in model.supports[model.frames[fid].parentJoint]:
                if j > 0:
                    jm = model.joints[j]
                    mask[jm.idx_v : jm.idx_v + jm.nv] = True
            return mask

        for i, lp in enumerate(loops):
            self._mask_a[i], self._mask_b[i] = support(lp.frame_a), support(lp.frame_b)
            self._loop_rows[i, : len(lp.rows)] = lp.rows
        self._geometry = (self._pa, self._pb, self._Ra, self._mask_a, self._mask_b, self._loop_rows)
        # References into data.oMf stay valid across updates (the vector never resizes).
        oMf = self.data.oMf
        self._loop_frames = [(oMf[lp.frame_a], oMf[lp.frame_b]) for lp in loops]
        self._K = np.zeros((nc, nv))
        self._G_hat_buf = np.zeros((nv, self.nv))
        self._G_hat_buf[self.u_index, np.arange(self.nv)] = 1.0
        self._Kp_inv = np.zeros((nc, nc))
        self._work = np.zeros((nc, nc))
        self._u_idx = np.ascontiguousarray(self.u_index, dtype=np.int64)
        self._p_idx = np.ascontiguousarray(self._passive, dtype=np.int64)
        self._phi = np.zeros(nc)
        self._drift = np.zeros(nc)
        # J̇ of the loop points in its own data: the tree's velocity pass stays untouched.
        self._dj_data = model.createData()

    @property
    def compiled_map(self) -> bool:
        """Whether the last update's ``Ĝ`` is the compiled, well-conditioned map.

        ``False`` when it came from the damped fallback of the closed-loop kinematics.
        """
        return self.G_hat is self._G_hat_buf

    def _update_maps(self) -> None:
        """``K`` and ``Ĝ`` at the tree state just computed (compiled; damped if singular)."""
        pa, pb, Ra = self._pa, self._pb, self._Ra
        for i, (oa, ob) in enumerate(self._loop_frames):
            pa[i] = oa.translation
            pb[i] = ob.translation
            Ra[i] = oa.rotation
        kernels.loop_jacobian(self.data.J, self._geometry, self._K)
        kernels.loop_residual(self._geometry, self._phi)
        cond = np.inf
        if self._compiled:
            cond = kernels.actuation_map(
                self._K, self._u_idx, self._p_idx, self._G_hat_buf, self._Kp_inv, self._work
            )
        if cond <= self.kin.singular_condition:
            self.condition = cond
            self.G_hat = self._G_hat_buf
            return
        maps = self.kin.maps(self.q, K=self._K, damping=self.damping)
        self.condition = max(cond, maps.condition) if self._compiled else maps.condition
        if self.condition > self.kin.singular_condition:
            self.singular_cycles += 1
        self.G_hat = maps.G_hat

    # -- names ---------------------------------------------------------------------
    def frame_index(self, frame: str) -> int:
        """Pinocchio frame id of a task frame or pinocchio frame name (``KeyError``)."""
        return self.tree.frame_index(frame)

    def joint_v_indices(self, joints: list[str] | tuple[str, ...]) -> np.ndarray:
        """Actuation-space dof indices of actuators given by name.

        Raises:
            KeyError: a name is not an actuator (passive and independent joints are
                not coordinates of the actuation space).
        """
        out = []
        for name in joints:
            if name not in self._actuator_v:
                raise KeyError(
                    f"joint {name!r} is not an actuator of robot {self.robot.name!r}; "
                    f"actuators: {', '.join(self.robot.actuated_joints)}"
                )
            out.append(self._actuator_v[name])
        return np.array(out, dtype=int)

    def joint_q_indices(self, joints: list[str] | tuple[str, ...]) -> np.ndarray:
        """Configuration indices of actuators given by name (see :meth:`joint_v_indices`)."""
        self.joint_v_indices(joints)
        return np.array([self.model.joints[self.model.getJointId(j)].idx_q for j in joints])

    # -- per-cycle update ------------------------------------------------------------
    def update(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Compute the tree kinematics at ``q`` and the actuation-space maps.

        Args:
            q: spanning-tree configuration with closed loops (e.g. from
                :meth:`robots.hybrid.ClosedLoopKinematics.forward`), size ``nq``.
            qd: actuation velocities ``ũ̇`` (size :attr:`nv`); zero when omitted.

        Raises:
            ValueError: wrong size or non-finite values, naming ``q`` or ``qd``.
        """
        self._set_state(
            _finite("q", q, self.nq), None if qd is None else _finite("qd", qd, self.nv)
        )

    def _set_state(self, q: np.ndarray, qd: np.ndarray | None) -> None:
        self.q[:] = q
        if qd is None:
            self.qd[:] = 0.0
        else:
            self.qd[:] = qd
        self.tree.update(self.q)
        if self.hybrid:
            self._update_maps()
        else:
            self.G_hat = self._selection
        np.matmul(self.G_hat, self.qd, out=self.tree_velocity)
        # Velocity-dependent tree quantities are computed lazily from tree.qd.
        self.tree.qd[:] = self.tree_velocity
        self._cycle += 1

    def update_actuators(
        self,
        u: np.ndarray,
        qd: np.ndarray | None = None,
        q_guess: np.ndarray | None = None,
        *,
        tol: float = 1e-10,
        max_iter: int = 8,
    ) -> LoopSolution:
        """Close the loops for actuator positions ``u`` (``u ↦ q``, 6.3.2) and update there.

        What a hybrid robot reports are its actuator positions: this fuses
        :meth:`ClosedLoopKinematics.forward` and :meth:`update`. Newton steps on the
        passive dofs use this cycle's compiled ``K_p⁻¹`` (each step is one update); from
        a closed guess with unchanged ``u`` it is a single update. Where the maps are
        damped or Newton is slow, the damped mapping of the kinematics takes over.

        Args:
            u: actuator positions (``N_p``, m or rad).
            qd: actuation velocities ``ũ̇``; zero when omitted.
            q_guess: start configuration (floating base and assembly branch); default
                the last update's configuration.
            tol: loop residual tolerance ``‖φ‖∞`` (m).
            max_iter: Newton steps before the damped mapping takes over.

        Raises:
            ValueError: bad shapes or NaN, naming the field.
            UnreachableError: no closed configuration has these actuator positions.
        """
        robot = self.robot
        u = _finite("u", u, len(robot.actuated_joints))
        q = _finite("q_guess", self.q if q_guess is None else q_guess, self.nq).copy()
        if qd is not None:
            qd = _finite("qd", qd, self.nv)
        q[robot.actuated_q] = u
        self._set_state(q, qd)
        if not self.hybrid:
            return LoopSolution(q=q, residual=0.0, iterations=0, converged=True)
        r = self._phi  # the residual at the state just set
        err = max(float(r.max()), -float(r.min()))
        it = 0
        if err > tol:
            start, dv = q.copy(), np.zeros(self.tree_nv)
            while err > tol and it < max_iter and self.G_hat is self._G_hat_buf:
                it += 1
                dv[self._passive] = -(self._Kp_inv @ r)
                q = pin.integrate(self.model, q, dv)
                self._set_state(q, qd)
                err = max(float(r.max()), -float(r.min()))
            if err > tol:
                sol = self.kin.forward(u, start, tol=tol)
                self._set_state(sol.q, qd)
                return sol
        return LoopSolution(q=q, residual=err, iterations=it, converged=True)

    def _loop_bias(self) -> np.ndarray:
        """``c``: tree acceleration at ``ũ̈ = 0`` (``K c = −K̇ q̇``, zero on actuated dofs)."""
        if self._bias[0] != self._cycle:
            c = np.zeros(self.tree_nv)
            if self.hybrid and self.G_hat is self._G_hat_buf:
                # K_p⁻¹ of this cycle's Ĝ: c_p = −K_p⁻¹ K̇ q̇.
                d = self._dj_data
                pin.computeJointJacobiansTimeVariation(self.model, d, self.q, self.tree_velocity)
                kernels.loop_drift(d.J, d.dJ, self.tree_velocity, self._geometry, self._drift)
                c[self._passive] = -(self._Kp_inv @ self._drift)
            elif self.hybrid:
                c = self.kin.actuation_bias(self.q, self.tree_velocity, K=self._K)
            self._bias = (self._cycle, c)
        return self._bias[1]

    def _cached(self, key: str, compute):
        entry = self._dyn.get(key)
        if entry is not None and entry[0] == self._cycle:
            return entry[1]
        value = compute()
        self._dyn[key] = (self._cycle, value)
        return value

    # -- poses ---------------------------------------------------------------------
    def frame_pose(self, frame: str) -> pin.SE3:
        """World pose of ``frame`` (a copy)."""
        return self.tree.frame_pose(frame)

    def relative_pose(self, root: str, tip: str) -> pin.SE3:
        """Pose ``root_M_tip`` of ``tip`` in the coordinates of ``root``."""
        return self.tree.relative_pose(root, tip)

    def relative_pose_by_id(self, rid: int, tid: int) -> pin.SE3:
        """``root_M_tip`` by frame ids, the tree's (shared: do not modify)."""
        return self.tree.relative_pose_by_id(rid, tid)

    def rotation(self, frame: str) -> np.ndarray:
        """World rotation of ``frame`` (3×3)."""
        return self.tree.rotation(frame)

    # -- Jacobians (6.2) ---------------------------------------------------------------
    def frame_jacobian(self, frame: str) -> np.ndarray:
        """``J_u`` of ``frame`` at its origin, world-aligned axes (6×nv)."""
        return self.relative_jacobian_by_id(0, self.frame_index(frame), 0)

    def tree_jacobian(self, frame: str) -> np.ndarray:
        """World-aligned frame Jacobian of the spanning tree (6×``N_n``), for comparison."""
        return self.tree.frame_jacobian(frame)

    def relative_jacobian(
        self, root: str, tip: str, ref_frame: str | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """``J_u = J G G_u⁻¹`` of the relative chain ``root → tip`` in ``ref_frame`` (6.2)."""
        rid, tid = self.frame_index(root), self.frame_index(tip)
        fid = rid if ref_frame is None else self.frame_index(ref_frame)
        return self.relative_jacobian_by_id(rid, tid, fid, out)

    def relative_jacobian_by_id(
        self, rid: int, tid: int, fid: int, out: np.ndarray | None = None
    ) -> np.ndarray:
        J = self.tree.relative_jacobian_by_id(rid, tid, fid)
        if out is None:
            return J @ self.G_hat
        np.matmul(J, self.G_hat, out=out)
        return out

    def relative_twist(self, root: str, tip: str, ref_frame: str | None = None) -> np.ndarray:
        """Twist of ``tip`` relative to ``root`` in ``ref_frame``, ``J_u ũ̇`` (m/s, rad/s)."""
        return self.relative_jacobian(root, tip, ref_frame) @ self.qd

    def jdot_qdot(self, root: str, tip: str, ref_frame: str | None = None) -> np.ndarray:
        """``J̇_u ũ̇`` of the relative chain in ``ref_frame`` (see :meth:`jdot_qdot_by_id`)."""
        rid, tid = self.frame_index(root), self.frame_index(tip)
        fid = rid if ref_frame is None else self.frame_index(ref_frame)
        return self.jdot_qdot_by_id(rid, tid, fid)

    def jdot_qdot_by_id(self, rid: int, tid: int, fid: int) -> np.ndarray:
        """``J̇_u ũ̇``: the task acceleration at ``ũ̈ = 0``, so ``J̇ q̇ + J c`` (``q̈ = c``)."""
        drift = self.tree.jdot_qdot_by_id(rid, tid, fid)
        if not self.hybrid:
            return drift
        return drift + self.tree.relative_jacobian_by_id(rid, tid, fid) @ self._loop_bias()

    # -- dynamics in actuation space (6.4) ---------------------------------------------
    def tree_mass_matrix(self) -> np.ndarray:
        """Spanning-tree inertia matrix H (``N_n × N_n``, includes armature)."""
        return self.tree.mass_matrix()

    def mass_matrix(self) -> np.ndarray:
        """``H_u = G_u⁻ᵀ Gᵀ H G G_u⁻¹`` (6.4), ``nv × nv``."""
        return self._cached("H", lambda: self.G_hat.T @ self.tree.mass_matrix() @ self.G_hat)

    def bias_forces(self) -> np.ndarray:
        """``h_u = Ĝᵀ (H c + h)``: tree bias plus the loops' acceleration, projected."""
        return self._cached(
            "h",
            lambda: (
                self.G_hat.T
                @ (self.tree.mass_matrix() @ self._loop_bias() + self.tree.bias_forces())
            ),
        )

    def gravity(self) -> np.ndarray:
        """Actuation-space gravity ``Ĝᵀ g(q)``."""
        return self._cached("g", lambda: self.G_hat.T @ self.tree.gravity())

    def com(self) -> np.ndarray:
        """Centre of mass in world coordinates (m)."""
        return self.tree.com()

    def com_jacobian(self) -> np.ndarray:
        """CoM Jacobian in actuation space (3×nv)."""
        return self._cached("Jcom", lambda: self.tree.com_jacobian() @ self.G_hat)

    def com_drift(self) -> np.ndarray:
        """CoM acceleration at ``ũ̈ = 0`` (m/s²), loop-closure acceleration included."""

        def compute():
            pin.centerOfMass(
                self.model, self._dyn_data, self.q, self.tree_velocity, self._loop_bias()
            )
            return self._dyn_data.acom[0].copy()

        return self._cached("acom", compute)

    # -- actuator state ----------------------------------------------------------------
    @property
    def actuator_positions(self) -> np.ndarray:
        """Actuator positions ``u`` (m or rad) of the last update."""
        return self.q[self.robot.actuated_q]

    @property
    def actuator_velocities(self) -> np.ndarray:
        """Actuator velocities ``u̇`` of the last update."""
        return self.qd[self.n_base :]
