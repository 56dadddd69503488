"""Robot model over pinocchio: kinematics (and, on demand, dynamics) once per cycle.

The model is updated once per control cycle with :meth:`RobotModel.update`; every
task then reads poses, relative Jacobians and the like from the same computation
(thesis 6.2.1, "Robot Model"). Frames are task-frame names of the catalog robot
(``"hand"``, ``"left_hand"``, ``"world"``) or raw pinocchio frame names.

Conventions (also those of the tasks and scenes):

* A *relative* quantity of the pair ``(root, tip)`` describes the motion of ``tip``
  as seen from ``root`` (the virtual kinematic chain of fig. 4.2): the pose
  ``root_M_tip`` and the twist ``v = (d/dt p, ω)`` of the tip relative to the root
  body, where the linear part is the velocity of the tip origin relative to the
  point of the root body that coincides with it.
* A twist or Jacobian "expressed in ``ref_frame``" has both 3-vectors in the
  coordinates of ``ref_frame`` (rotation only; the reference point stays the tip
  origin). With ``ref_frame == root`` the linear part is ``d/dt root_p_tip`` and
  ``d/dt root_R_tip = [ω]× root_R_tip``.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from robots import Robot

__all__ = ["RobotModel", "point_jacobian"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross pays numpy 2's broadcasting machinery on every call; 3-vectors need
    # none of it.
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def point_jacobian(
    model: pin.Model, data: pin.Data, joint_id: int, point: np.ndarray
) -> np.ndarray:
    """Return the 3×nv Jacobian of a world point rigidly attached to ``joint_id``.

    ``data`` must hold the joint Jacobians (``pin.computeJointJacobians``). The
    linear velocity of the point is ``v_j + ω × (p − p_j)`` with the joint's
    world-aligned twist, so ``J_p = J_v − [p − p_j]× J_ω``.
    """
    J = pin.getJointJacobian(model, data, joint_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    r = np.asarray(point, dtype=float) - data.oMi[joint_id].translation
    return J[:3] - pin.skew(r) @ J[3:]


class RobotModel:
    """Kinematics and dynamics of a catalog robot, computed once per control cycle.

    Args:
        robot: a robot of the catalog (``robots.load(name)``).

    Attributes:
        robot: the catalog robot.
        model: its pinocchio model.
        data: pinocchio data of the kinematics computed by :meth:`update`.
        nq: configuration size.
        nv: number of dofs (size of q̇ and of every Jacobian's rows).
        q: configuration of the last update (pinocchio convention).
        qd: velocity of the last update.
        frame_placements: world placement of every frame by id (``pin.SE3`` views into
            ``data.oMf``, valid after every update; do not modify).
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        # Dynamics live in their own data: crba/rnea overwrite kinematic buffers.
        self._dyn_data = self.model.createData()
        self.nq = self.model.nq
        self.nv = self.model.nv
        self.q = robot.q0.copy()
        self.qd = np.zeros(self.nv)
        self._qd_zero = True
        self._ids: dict[str, int] = {}
        self._cycle = 0
        self._jac: dict[int, tuple[int, np.ndarray]] = {}
        self._acc_cycle = -1
        self._dyn: dict[str, tuple[int, object]] = {}
        self._zero_a = np.zeros(self.nv)
        # References into data.oMf / data.oMi stay valid (the vectors never resize) and
        # see every update; fetching them once saves a wrapper per access.
        self.frame_placements = [self.data.oMf[i] for i in range(self.model.nframes)]
        self._oMi = [self.data.oMi[i] for i in range(self.model.njoints)]
        self._parent = [f.parentJoint for f in self.model.frames]
        self._rel: dict[tuple[int, int], tuple[int, pin.SE3]] = {}
        self._all_terms = False
        self.update(self.q, self.qd)

    def compute_all_terms(self) -> None:
        """From now on compute the dynamics with the kinematics, in one pass per update.

        Acceleration-level scenes call this once: :meth:`update` then runs
        ``pinocchio.computeAllTerms`` at ``(q, q̇)`` into :attr:`data`, so that the
        mass matrix, bias forces, centre of mass, its Jacobian and drift, the joint
        Jacobians and the frame accelerations at ``q̈ = 0`` (``J̇ q̇``) all come from
        that one pass instead of one pinocchio pass each. The current state is
        recomputed at once.
        """
        if not self._all_terms:
            self._all_terms = True
            self._compute()

    # -- names ---------------------------------------------------------------------
    def frame_index(self, frame: str) -> int:
        """Pinocchio frame id of a task frame or pinocchio frame name.

        Raises:
            KeyError: unknown frame; the message names it and lists the task frames.
        """
        fid = self._ids.get(frame)
        if fid is None:
            if not isinstance(frame, str):
                raise KeyError(f"frame must be a frame name, got {frame!r}")
            fid = self.robot.frame_id(frame)
            self._ids[frame] = fid
        return fid

    def joint_v_indices(self, joints: list[str] | tuple[str, ...]) -> np.ndarray:
        """Dof indices (columns of q̇) of one-dof joints given by name.

        Raises:
            KeyError: a name is not a joint of the model, or the joint has more than one dof.
        """
        out = []
        for name in joints:
            if not isinstance(name, str) or not self.model.existJointName(name):
                raise KeyError(
                    f"joint {name!r} is not a joint of robot {self.robot.name!r}; "
                    f"actuated joints: {', '.join(self.robot.actuated_joints)}"
                )
            joint = self.model.joints[self.model.getJointId(name)]
            if joint.nv != 1:
                raise KeyError(f"joint {name!r} has {joint.nv} dofs; joint tasks take 1-dof joints")
            out.append(joint.idx_v)
        return np.array(out, dtype=int)

    def joint_q_indices(self, joints: list[str] | tuple[str, ...]) -> np.ndarray:
        """Configuration indices of one-dof joints given by name (see :meth:`joint_v_indices`)."""
        self.joint_v_indices(joints)
        return np.array([self.model.joints[self.model.getJointId(j)].idx_q for j in joints])

    # -- per-cycle update ------------------------------------------------------------
    def update(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Compute joint placements, frame placements and joint Jacobians for ``q``.

        Call once per control cycle; everything else reads from this computation.

        Args:
            q: configuration (pinocchio convention, size ``nq``).
            qd: velocity (size ``nv``); zero when omitted.

        Raises:
            ValueError: wrong size or non-finite values, naming ``q`` or ``qd``.
        """
        # One dot product detects NaN and inf (and absurd magnitudes) in one call.
        try:
            finite = math.isfinite(q @ q) and (qd is None or math.isfinite(qd @ qd))
        except (TypeError, ValueError):
            finite = None
        if finite is None or np.shape(q) != (self.nq,):
            raise ValueError(f"q must be a vector of size {self.nq}, got shape {np.shape(q)}")
        if qd is not None and np.shape(qd) != (self.nv,):
            raise ValueError(f"qd must be a vector of size {self.nv}, got shape {np.shape(qd)}")
        if not finite:
            field = "q" if not np.isfinite(q).all() else "qd"
            raise ValueError(f"{field} must be finite")
        self.q[:] = q
        if qd is not None:
            self.qd[:] = qd
            self._qd_zero = False
        elif not self._qd_zero:
            self.qd[:] = 0.0
            self._qd_zero = True
        self._compute()

    def _compute(self) -> None:
        self._cycle += 1
        if self._all_terms:
            # the zero-acceleration forward pass of J̇ q̇ is part of it (data.v, data.a)
            pin.computeAllTerms(self.model, self.data, self.q, self.qd)
            self._acc_cycle = self._cycle
        else:
            pin.computeJointJacobians(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)

    # -- poses -----------------------------------------------------------------------
    def frame_pose(self, frame: str) -> pin.SE3:
        """World pose of ``frame`` (a copy)."""
        return self.frame_placements[self.frame_index(frame)].copy()

    def relative_pose(self, root: str, tip: str) -> pin.SE3:
        """Pose ``root_M_tip`` of ``tip`` in the coordinates of ``root`` (a copy)."""
        return self.relative_pose_by_id(self.frame_index(root), self.frame_index(tip)).copy()

    def relative_pose_by_id(self, rid: int, tid: int) -> pin.SE3:
        """``root_M_tip`` by frame ids, computed once per cycle (shared: do not modify)."""
        if rid == 0:
            return self.frame_placements[tid]
        key = (rid, tid)
        entry = self._rel.get(key)
        if entry is not None and entry[0] == self._cycle:
            return entry[1]
        M = self.frame_placements[rid].actInv(self.frame_placements[tid])
        self._rel[key] = (self._cycle, M)
        return M

    def rotation(self, frame: str) -> np.ndarray:
        """World rotation of ``frame`` (3×3, a view valid until the next update)."""
        return self.frame_placements[self.frame_index(frame)].rotation

    # -- Jacobians -------------------------------------------------------------------
    def frame_jacobian(self, frame: str) -> np.ndarray:
        """Jacobian of ``frame`` at its origin, world-aligned axes (6×nv, cached per cycle).

        The returned array is shared: do not modify it.
        """
        return self._frame_jacobian(self.frame_index(frame))

    def _frame_jacobian(self, fid: int) -> np.ndarray:
        entry = self._jac.get(fid)
        if entry is not None and entry[0] == self._cycle:
            return entry[1]
        J = pin.getFrameJacobian(self.model, self.data, fid, _LWA)
        self._jac[fid] = (self._cycle, J)
        return J

    def relative_jacobian(
        self, root: str, tip: str, ref_frame: str | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Jacobian of the twist of ``tip`` relative to ``root``, expressed in ``ref_frame``.

        ``J = R_ref^T [J_tip − X(r) J_root]`` with both frame Jacobians world-aligned,
        ``X(r)`` shifting the root Jacobian to the tip origin (``r = p_tip − p_root``)
        so that ``J q̇`` is the relative twist of the module docstring (fig. 4.2).

        Args:
            root: root frame of the virtual chain.
            tip: tip frame of the virtual chain.
            ref_frame: frame whose axes express the result; default ``root``.
            out: optional 6×nv array to write into.

        Returns:
            The 6×nv relative Jacobian (``out`` when given).
        """
        rid, tid = self.frame_index(root), self.frame_index(tip)
        fid = rid if ref_frame is None else self.frame_index(ref_frame)
        return self.relative_jacobian_by_id(rid, tid, fid, out)

    def relative_jacobian_by_id(
        self, rid: int, tid: int, fid: int, out: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`relative_jacobian` by frame ids (``frame_index``), for per-cycle callers."""
        if out is None:
            out = np.empty((6, self.nv))
        if fid == 0 and rid == 0:
            out[:] = pin.getFrameJacobian(self.model, self.data, tid, _LWA)
            return out
        # A virtual frame at the tip origin with the axes of ref_frame, rigidly attached
        # once to the tip's joint and once to the root's joint: the difference of the
        # two LOCAL Jacobians is the relative Jacobian, already in ref_frame axes.
        oMf, oMi, parent = self.frame_placements, self._oMi, self._parent
        oMv = oMf[fid].copy()
        oMv.translation = oMf[tid].translation
        jt = parent[tid]
        Jt = pin.getFrameJacobian(self.model, self.data, jt, oMi[jt].actInv(oMv), _LOCAL)
        if rid == 0:
            out[:] = Jt
            return out
        jr = parent[rid]
        Jr = pin.getFrameJacobian(self.model, self.data, jr, oMi[jr].actInv(oMv), _LOCAL)
        np.subtract(Jt, Jr, out=out)
        return out

    def relative_twist(self, root: str, tip: str, ref_frame: str | None = None) -> np.ndarray:
        """Twist ``(v, ω)`` of ``tip`` relative to ``root`` in ``ref_frame`` (m/s, rad/s)."""
        return self.relative_jacobian(root, tip, ref_frame) @ self.qd

    def manipulability(self, root: str, tip: str, ref_frame: str | None = None) -> float:
        """Yoshikawa manipulability ``sqrt(det(J Jᵀ))`` of the relative chain (A.7)."""
        J = self.relative_jacobian(root, tip, ref_frame)
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))

    def jdot_qdot(self, root: str, tip: str, ref_frame: str | None = None) -> np.ndarray:
        """Drift ``J̇ q̇`` of the relative twist expressed in ``ref_frame`` (A.5).

        It is ``d/dt (J q̇)`` at ``q̈ = 0``, including the rotation of a moving
        ``ref_frame``. Computes second-order kinematics once per cycle on first use.
        """
        rid, tid = self.frame_index(root), self.frame_index(tip)
        fid = rid if ref_frame is None else self.frame_index(ref_frame)
        return self.jdot_qdot_by_id(rid, tid, fid)

    def jdot_qdot_by_id(self, rid: int, tid: int, fid: int) -> np.ndarray:
        """:meth:`jdot_qdot` by frame ids (``frame_index``), for per-cycle callers."""
        model, data = self.model, self.data
        if self._acc_cycle != self._cycle:
            pin.forwardKinematics(model, data, self.q, self.qd, self._zero_a)
            self._acc_cycle = self._cycle
        if rid == 0 and fid == 0:
            # a world frame's drift: its classical acceleration at q̈ = 0, world axes
            # (copied while the Motion lives: .vector does not own its memory)
            return pin.getFrameClassicalAcceleration(model, data, tid, _LWA).vector.copy()

        def point(fid_: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            v = pin.getFrameVelocity(model, data, fid_, _LWA)
            a = pin.getFrameClassicalAcceleration(model, data, fid_, _LWA)
            return v.linear, v.angular, a.linear, a.angular

        vt, wt, at, alt = point(tid)
        oMf = self.frame_placements
        if rid == 0:
            lin_v, ang_v, lin_a, ang_a = vt, wt, at, alt
        else:
            vr, wr, ar, alr = point(rid)
            r = oMf[tid].translation - oMf[rid].translation
            rd = vt - vr
            lin_v = rd - _cross(wr, r)
            ang_v = wt - wr
            lin_a = at - ar - _cross(alr, r) - _cross(wr, rd)
            ang_a = alt - alr
        if fid == 0:
            return np.concatenate([lin_a, ang_a])
        R = oMf[fid].rotation
        w_ref = pin.getFrameVelocity(model, data, fid, _LWA).angular
        # d/dt (Rᵀ x) = Rᵀ (ẋ − ω_ref × x)
        return np.concatenate(
            [R.T @ (lin_a - _cross(w_ref, lin_v)), R.T @ (ang_a - _cross(w_ref, ang_v))]
        )

    # -- dynamics (computed on first use per cycle) -------------------------------------
    def _cached(self, key: str, compute):
        entry = self._dyn.get(key)
        if entry is not None and entry[0] == self._cycle:
            return entry[1]
        value = compute()
        self._dyn[key] = (self._cycle, value)
        return value

    def mass_matrix(self) -> np.ndarray:
        """Joint-space inertia matrix H(q) (nv×nv, symmetric, includes armature) (B.1)."""

        def compute():
            M = self.data.M if self._all_terms else pin.crba(self.model, self._dyn_data, self.q)
            # pinocchio fills the upper triangle only
            M = np.triu(M) + np.triu(M, 1).T
            return M

        return self._cached("H", compute)

    def bias_forces(self) -> np.ndarray:
        """Coriolis, centrifugal and gravity forces h(q, q̇) (nv) (B.1)."""
        if self._all_terms:
            return self._cached("h", lambda: self.data.nle.copy())
        return self._cached(
            "h", lambda: pin.nonLinearEffects(self.model, self._dyn_data, self.q, self.qd).copy()
        )

    def gravity(self) -> np.ndarray:
        """Generalized gravity forces g(q) (nv)."""
        return self._cached(
            "g", lambda: pin.computeGeneralizedGravity(self.model, self._dyn_data, self.q).copy()
        )

    def com(self) -> np.ndarray:
        """Centre of mass in world coordinates (m)."""
        if self._all_terms:
            return self._cached("com", lambda: self.data.com[0].copy())
        return self._cached(
            "com", lambda: pin.centerOfMass(self.model, self._dyn_data, self.q).copy()
        )

    def com_jacobian(self) -> np.ndarray:
        """Jacobian of the centre of mass, world coordinates (3×nv)."""
        if self._all_terms:
            return self._cached("Jcom", lambda: self.data.Jcom.copy())
        return self._cached(
            "Jcom", lambda: pin.jacobianCenterOfMass(self.model, self._dyn_data, self.q).copy()
        )

    def com_drift(self) -> np.ndarray:
        """``J̇_com q̇``: the centre-of-mass acceleration at ``q̈ = 0`` (m/s², world)."""

        def compute():
            if self._all_terms:
                # from the forward pass of the update (data.v, data.a at q̈ = 0)
                pin.centerOfMass(self.model, self.data, pin.KinematicLevel.ACCELERATION, True)
                return self.data.acom[0].copy()
            pin.centerOfMass(self.model, self._dyn_data, self.q, self.qd, self._zero_a)
            return self._dyn_data.acom[0].copy()

        return self._cached("acom", compute)
