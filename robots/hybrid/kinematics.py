"""Constrained kinematics of a series-parallel hybrid robot (thesis 6.3.2, 6.2, 6.4).

Three coordinate sets describe the robot: the spanning tree ``q`` (``N_n`` dofs),
the independent joints ``y`` (``N_m``) and the actuators ``u`` (``N_p``). The loop
closures ``φ(q) = 0`` tie them together; their Jacobian ``K = ∂φ/∂q`` gives

* the loop-closure Jacobian ``G`` with ``q̇ = G ẏ`` (``K G = 0``, identity rows on y),
* the actuator Jacobian ``G_u = G[u]`` with ``u̇ = G_u ẏ``,
* the actuation-space map ``Ĝ = G G_u⁻¹`` with ``q̇ = Ĝ u̇``, so that a tree Jacobian
  ``J`` becomes ``J_u = J G G_u⁻¹`` (6.2) and the mass matrix ``H_u = Ĝᵀ H Ĝ`` (6.4).

Position-level mappings solve ``φ(q) = 0`` for the passive joints by a damped
Newton (Levenberg–Marquardt) method with step acceptance on ``‖φ‖``: it never
divides by a vanishing pivot and never returns NaN; unreachable targets raise
:class:`UnreachableError`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .robot import HybridRobot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class UnreachableError(ValueError):
    """No configuration closes the loops for the requested coordinates."""


class SingularConfigurationError(ValueError):
    """The mechanism is singular here: an actuator or passive Jacobian has lost rank."""


class LoopSolution(NamedTuple):
    """Result of a position-level mapping.

    Attributes:
        q: spanning-tree configuration (pinocchio ``q``).
        residual: ``‖φ(q)‖∞`` after the solve (m).
        iterations: Newton iterations used.
        converged: whether ``residual <= tol``.
    """

    q: np.ndarray
    residual: float
    iterations: int
    converged: bool


class ActuationMaps(NamedTuple):
    """Velocity maps at one configuration.

    Attributes:
        G: loop-closure Jacobian, ``q̇ = G ẏ`` (``N_n × N_m``).
        G_u: actuator Jacobian, ``ũ̇ = G_u ẏ`` (``N_m × N_m`` incl. the floating base).
        G_hat: ``G G_u⁻¹``, ``q̇ = Ĝ ũ̇`` (``N_n × N_m``).
        condition: 1-norm condition number of ``G_u`` (inf where exactly singular).
    """

    G: np.ndarray
    G_u: np.ndarray
    G_hat: np.ndarray
    condition: float


def _damped_solve(A: np.ndarray, B: np.ndarray, damping: float) -> np.ndarray:
    """``(AᵀA + λ²I)⁻¹ Aᵀ B``: finite for any ``A`` when ``λ > 0``."""
    lam2 = max(float(damping), 1e-12) ** 2
    return np.linalg.solve(A.T @ A + lam2 * np.eye(A.shape[1]), A.T @ B)


def _check_vector(name: str, value, size: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f"{name}: expected shape ({size},), got {arr.shape}")
    # One dot product catches NaN, inf and absurd magnitudes at once.
    if not math.isfinite(float(arr @ arr)):
        raise ValueError(f"{name}: contains NaN or inf")
    return arr


class ClosedLoopKinematics:
    """Loop residual, its Jacobian and the q/y/u mappings of one hybrid robot.

    The object owns a ``pin.Data``; it is cheap to build, one per thread.

    Args:
        robot: the hybrid robot.
        singular_condition: condition number of ``G_u`` (or of the passive block of
            ``K``) above which the configuration counts as singular.
    """

    def __init__(self, robot: HybridRobot, singular_condition: float = 1e8):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.singular_condition = singular_condition
        nv = robot.nv
        self._y = robot.y_index
        self._u = robot.u_index
        self._not_y = np.setdiff1d(np.arange(nv), self._y)
        self._not_u = np.setdiff1d(np.arange(nv), self._u)
        self._rows = [(lp.frame_a, lp.frame_b, np.array(lp.rows)) for lp in robot.loops]
        self.nc = robot.n_constraints

    @property
    def data(self) -> pin.Data:
        """The pinocchio data the kinematics compute in (may be shared with a robot model)."""
        return self._data

    @data.setter
    def data(self, data: pin.Data) -> None:
        self._data = data
        # Views into data.oMf stay valid (the vector never resizes): fetch them once.
        self._oMf = [data.oMf[i] for i in range(self.model.nframes)]

    # -- loop closure ------------------------------------------------------------------
    def _placements(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def _residual_now(self) -> np.ndarray:
        out = np.empty(self.nc)
        oMf, r = self._oMf, 0
        for fa, fb, rows in self._rows:
            oa = oMf[fa]
            out[r : r + len(rows)] = (oa.rotation.T @ (oa.translation - oMf[fb].translation))[rows]
            r += len(rows)
        return out

    def residual(self, q: np.ndarray) -> np.ndarray:
        """Return the loop-closure residual ``φ(q)``: each loop's ``R_aᵀ (p_a − p_b)`` (m).

        Args:
            q: spanning-tree configuration.
        """
        self._placements(_check_vector("q", q, self.model.nq))
        return self._residual_now()

    def _jacobian_now(self) -> np.ndarray:
        K = np.zeros((self.nc, self.model.nv))
        r = 0
        for fa, fb, rows in self._rows:
            Ja = pin.getFrameJacobian(self.model, self.data, fa, LWA)[:3]
            Jb = pin.getFrameJacobian(self.model, self.data, fb, LWA)[:3]
            K[r : r + len(rows)] = (self._oMf[fa].rotation.T @ (Ja - Jb))[rows]
            r += len(rows)
        return K

    def constraint_jacobian(self, q: np.ndarray, *, computed: bool = False) -> np.ndarray:
        """Return ``K`` with ``K q̇ = 0`` along closed-loop motions (``n_c × N_n``).

        At a closed configuration it is the exact derivative of :meth:`residual`
        (the rotation of the residual frame multiplies a zero difference there).

        Args:
            q: spanning-tree configuration.
            computed: ``self.data`` already holds ``computeJointJacobians`` and the
                frame placements of ``q`` (a robot model sharing the data object).
        """
        if not computed:
            q = _check_vector("q", q, self.model.nq)
            pin.computeJointJacobians(self.model, self.data, q)
            pin.updateFramePlacements(self.model, self.data)
        return self._jacobian_now()

    def constraint_drift(
        self, q: np.ndarray, v: np.ndarray, *, computed: bool = False
    ) -> np.ndarray:
        """Return ``K̇ q̇``: the loop residual's acceleration at ``q̈ = 0`` (m/s²).

        The residual frame rotates, but every term it adds multiplies ``p_a − p_b`` or
        its rate, both zero along closed-loop motions; only the classical point
        accelerations remain.

        Args:
            q: spanning-tree configuration.
            v: spanning-tree velocity.
            computed: ``self.data`` already holds ``forwardKinematics(q, v, 0)`` and the
                frame placements of ``q``.
        """
        if not computed:
            q = _check_vector("q", q, self.model.nq)
            v = _check_vector("v", v, self.model.nv)
            pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.model.nv))
            pin.updateFramePlacements(self.model, self.data)
        out = []
        for fa, fb, rows in self._rows:
            aa = pin.getFrameClassicalAcceleration(self.model, self.data, fa, LWA).linear
            ab = pin.getFrameClassicalAcceleration(self.model, self.data, fb, LWA).linear
            out.append((self._oMf[fa].rotation.T @ (aa - ab))[rows])
        return np.concatenate(out) if out else np.zeros(0)

    # -- velocity maps -----------------------------------------------------------------
    def maps(
        self, q: np.ndarray, *, K: np.ndarray | None = None, damping: float | None = None
    ) -> ActuationMaps:
        """Return ``G``, ``G_u`` and ``Ĝ = G G_u⁻¹`` at ``q`` (6.2).

        Args:
            q: closed-loop spanning-tree configuration.
            K: the constraint Jacobian at ``q`` when already computed.
            damping: None to raise at singular configurations; otherwise the damping
                ``λ`` of the damped least-squares inverses ``(AᵀA + λ²I)⁻¹Aᵀ`` used
                there instead (the control loop's safe answer; ``condition`` tells).

        Raises:
            SingularConfigurationError: (``damping`` None) the passive joints cannot
                follow ``ẏ`` (singular passive block of ``K``) or the actuators lose
                control of ``y`` (singular ``G_u``); the message names the condition.
        """
        if K is None:
            K = self.constraint_jacobian(q)
        nv = self.model.nv
        G = np.zeros((nv, len(self._y)))
        G[self._y, np.arange(len(self._y))] = 1.0
        if self.nc:
            K_d = K[:, self._not_y]
            K_d_inv, cond_d = self._inverse(K_d)
            if K_d_inv is not None:
                G[self._not_y] = -K_d_inv @ K[:, self._y]
            elif damping is None:
                raise SingularConfigurationError(
                    f"q: passive joints singular for the independent joints "
                    f"(condition {cond_d:.3g})"
                )
            else:
                G[self._not_y] = -_damped_solve(K_d, K[:, self._y], damping)
        G_u = G[self._u]
        G_u_inv, cond_u = self._inverse(G_u)
        if G_u_inv is not None:
            # Ĝ from K directly would avoid the inverse, but (6.2) defines it through G_u.
            G_hat = G @ G_u_inv
        elif damping is None:
            raise SingularConfigurationError(
                f"q: actuator Jacobian G_u singular (condition {cond_u:.3g}); the actuators "
                "cannot move the independent joints here"
            )
        else:
            G_hat = _damped_solve(G_u.T, G.T, damping).T
        return ActuationMaps(G=G, G_u=G_u, G_hat=G_hat, condition=float(cond_u))

    def _inverse(self, A: np.ndarray) -> tuple[np.ndarray | None, float]:
        """``(A⁻¹, κ₁(A))``, or ``(None, κ)`` when ``A`` is singular beyond the threshold.

        The 1-norm condition number from the explicit inverse costs a fraction of an SVD.
        """
        try:
            inv = np.linalg.inv(A)
        except np.linalg.LinAlgError:
            return None, float("inf")
        cond = float(np.abs(A).sum(axis=0).max() * np.abs(inv).sum(axis=0).max())
        if not np.isfinite(cond) or cond > self.singular_condition:
            return None, cond
        return inv, cond

    def actuation_bias(self, q: np.ndarray, v: np.ndarray, *, K: np.ndarray | None = None):
        """Return ``c`` with ``q̈ = Ĝ ũ̈ + c`` on closed-loop motions (the ``ũ̈ = 0`` part).

        ``c`` is zero on the actuated dofs and closes ``K c = −K̇ q̇`` on the others.
        """
        if K is None:
            K = self.constraint_jacobian(q)
        c = np.zeros(self.model.nv)
        if self.nc:
            c[self._not_u] = -np.linalg.solve(K[:, self._not_u], self.constraint_drift(q, v))
        return c

    # -- position mappings -------------------------------------------------------------
    def solve_loops(
        self,
        q_guess: np.ndarray,
        free: np.ndarray,
        *,
        tol: float = 1e-10,
        max_iter: int = 60,
        polish: bool = True,
    ) -> LoopSolution:
        """Close the loops by moving the dofs ``free`` of ``q_guess`` (damped Newton).

        Levenberg–Marquardt: the step solves ``(KᵀK + μI) Δ = −Kᵀφ`` on the free dofs;
        a step that does not decrease ``‖φ‖`` is rejected and ``μ`` grows, an
        accepted one shrinks it. Singular Jacobians only slow it down.

        Args:
            q_guess: start configuration; the dofs not in ``free`` keep their values.
            free: dof (``v``) indices the solver may move.
            tol: residual tolerance ``‖φ‖∞`` (m).
            max_iter: iteration limit.
            polish: take one more step once within ``tol`` (to rounding level).
        """
        q = np.array(q_guess, dtype=float)
        nv = self.model.nv
        self._placements(q)
        r = self._residual_now()
        err = float(np.max(np.abs(r))) if r.size else 0.0
        mu = 1e-9
        it = 0
        dv = np.zeros(nv)
        placed = True  # self.data holds the placements of q
        while (err > tol or polish) and it < max_iter:
            if err <= tol:
                # One more step at quadratic convergence costs little and takes the
                # residual to rounding level, so that G, G_u at the result are exact.
                polish = False
                if err < 1e-14:
                    break
            it += 1
            pin.computeJointJacobians(self.model, self.data, q)
            Kf = self._jacobian_now()[:, free]
            A = Kf.T @ Kf
            g = Kf.T @ r
            accepted = False
            for _ in range(30):
                step = -np.linalg.solve(A + mu * np.eye(len(free)), g)
                dv[:] = 0.0
                dv[free] = step
                q_new = pin.integrate(self.model, q, dv)
                self._placements(q_new)
                r_new = self._residual_now()
                err_new = float(np.max(np.abs(r_new)))
                if np.isfinite(err_new) and np.linalg.norm(r_new) < np.linalg.norm(r):
                    q, r, err = q_new, r_new, err_new
                    mu = max(mu * 0.1, 1e-12)
                    accepted = placed = True
                    break
                placed = False
                mu = mu * 10.0 + 1e-9
            if not accepted:
                break
        if not placed:
            self._placements(q)
        return LoopSolution(q=q, residual=err, iterations=it, converged=err <= tol)

    def _guess(self, q_guess) -> np.ndarray:
        if q_guess is None:
            return self.robot.q0.copy()
        return _check_vector("q_guess", q_guess, self.model.nq).copy()

    def forward(
        self,
        u: np.ndarray,
        q_guess: np.ndarray | None = None,
        *,
        base: np.ndarray | None = None,
        tol: float = 1e-10,
        strict: bool = True,
    ) -> LoopSolution:
        """Map actuator positions to the spanning tree: ``u ↦ q`` (forward kinematics).

        Args:
            u: actuator positions (``N_p``, m or rad), order of ``actuated_joints``.
            q_guess: start (and assembly branch); default ``robot.q0``.
            base: floating-base ``[p, quat xyzw]`` (7); default the guess's base.
            tol: loop residual tolerance (m).
            strict: raise when the loops cannot be closed; otherwise return the
                damped least-squares configuration with ``converged=False``.

        Raises:
            ValueError: ``u`` (or ``base``, ``q_guess``) has the wrong shape or NaN.
            UnreachableError: no closed configuration has these actuator positions.
        """
        r = self.robot
        u = _check_vector("u", u, r.n_actuators)
        q = self._guess(q_guess)
        if base is not None:
            q[:7] = _check_vector("base", base, 7)
        q[r.actuated_q] = u
        sol = self.solve_loops(q, self._not_u, tol=tol)
        if strict and not sol.converged:
            raise UnreachableError(
                f"u: actuator positions {np.round(u, 6).tolist()} are outside the reachable "
                f"set (loop residual {sol.residual:.3g} m after {sol.iterations} iterations)"
            )
        return sol

    def inverse(
        self,
        y: np.ndarray,
        q_guess: np.ndarray | None = None,
        *,
        base: np.ndarray | None = None,
        tol: float = 1e-10,
        strict: bool = True,
    ) -> LoopSolution:
        """Map independent joints to the spanning tree: ``y ↦ q`` (then ``u = q[u]``).

        Args:
            y: independent joint positions (order of ``independent_joints``, without
                the floating base).
            q_guess: start (and assembly branch); default ``robot.q0``.
            base: floating-base ``[p, quat xyzw]`` (7); default the guess's base.
            tol: loop residual tolerance (m).
            strict: raise when the loops cannot be closed.

        Raises:
            ValueError: bad shape or NaN.
            UnreachableError: no closed configuration has these independent joints.
        """
        r = self.robot
        y = _check_vector("y", y, len(r.independent_joints))
        q = self._guess(q_guess)
        if base is not None:
            q[:7] = _check_vector("base", base, 7)
        q[r.q_index(r.y_index[len(r.base_v) :])] = y
        sol = self.solve_loops(q, self._not_y, tol=tol)
        if strict and not sol.converged:
            raise UnreachableError(
                f"y: independent joints {np.round(y, 6).tolist()} cannot be assembled "
                f"(loop residual {sol.residual:.3g} m after {sol.iterations} iterations)"
            )
        return sol

    def project(
        self, q: np.ndarray, v: np.ndarray, *, tol: float = 1e-12
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Project a state onto the loop-closure manifold, keeping base and actuators.

        Post-stabilization of a simulated closed-loop state: ``q`` becomes the closed
        configuration with the same floating base and actuator positions (``u ↦ q``),
        ``v`` the closed-loop velocity with the same actuation velocities,
        ``q̇ = Ĝ ũ̇`` (6.2), so ``K q̇ = 0``. A soft or drifting loop (MuJoCo's
        equality constraints) is thereby moved by its own violation only.

        Args:
            q: spanning-tree configuration, loops closed up to a small violation.
            v: spanning-tree velocity.
            tol: loop residual tolerance of the position projection (m).

        Returns:
            ``(q, v, residual)``: the projected state and ``‖φ‖∞`` of ``q`` *before*
            the projection (m).

        Raises:
            ValueError: wrong shapes or NaN, naming ``q`` or ``v``.
            UnreachableError: the actuator positions of ``q`` close no loop.
        """
        q = _check_vector("q", q, self.model.nq)
        v = _check_vector("v", v, self.model.nv)
        self._placements(q)
        before = float(np.max(np.abs(self._residual_now()))) if self.nc else 0.0
        sol = self.solve_loops(q, self._not_u, tol=tol, polish=False)
        if not sol.converged:
            raise UnreachableError(
                f"q: the actuator positions close no loop (residual {sol.residual:.3g} m)"
            )
        K = self.constraint_jacobian(sol.q)
        v_new = v.copy()
        if self.nc:
            # K q̇ = 0 with ũ̇ kept: the passive rows solve K_p q̇_p = −K_u ũ̇ (damped
            # least squares where the mechanism is singular: finite, never NaN).
            K_p, rhs = K[:, self._not_u], K[:, self._u] @ v[self._u]
            K_p_inv, _ = self._inverse(K_p)
            v_new[self._not_u] = -(
                K_p_inv @ rhs if K_p_inv is not None else _damped_solve(K_p, rhs, 1e-6)
            )
        return sol.q, v_new, before

    def actuators_of(self, q: np.ndarray) -> np.ndarray:
        """Return the actuator positions ``u`` of a spanning-tree configuration."""
        return np.asarray(q)[self.robot.actuated_q].copy()

    def independent_of(self, q: np.ndarray) -> np.ndarray:
        """Return the independent joint positions ``y`` (without the floating base)."""
        r = self.robot
        return np.asarray(q)[r.q_index(r.y_index[len(r.base_v) :])].copy()

    # -- dynamics in actuation space -----------------------------------------------
    def actuation_dynamics(self, q: np.ndarray, v: np.ndarray):
        """Return ``(H_u, h_u, Ĝ, c)`` of the actuation-space equations of motion (6.4).

        ``H_u ũ̈ + h_u = τ_u`` (plus contact terms ``Ĝᵀ J_cᵀ f``) with
        ``H_u = Ĝᵀ H Ĝ = G_u⁻ᵀ Gᵀ H G G_u⁻¹`` and ``h_u = Ĝᵀ (H c + h)``: projecting
        the tree's equations onto closed-loop motions removes the loop forces
        (``Ĝᵀ Kᵀ = 0``), and an actuator force enters once because ``Ĝ`` is the
        identity on the actuated rows.
        """
        K = self.constraint_jacobian(q)
        m = self.maps(q, K=K)
        c = self.actuation_bias(q, v, K=K)
        H = pin.crba(self.model, self.data, q)
        H = np.triu(H) + np.triu(H, 1).T
        h = pin.rnea(self.model, self.data, q, v, np.zeros(self.model.nv))
        G_hat = m.G_hat
        return G_hat.T @ H @ G_hat, G_hat.T @ (H @ c + h), G_hat, c
