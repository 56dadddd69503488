"""Kinematic rollouts of many candidates at once (vectorized across candidates).

Same controller and solver as :class:`~learning.optim.rollouts.Rollout` on the
``kinematic`` integrator — Cartesian P with feed-forward and saturation (2.17,
4.2), one level of weighted tasks solved by the damped least squares of the
``hls`` solver with its adaptive damping (4.1, 5.9, A.13–A.14) — but the N
candidates of a batch advance together: pinocchio computes the kinematics of
each candidate (a loop of C++ calls), everything else (relative poses, pose
errors, controllers, the weighted SVD solve, integration) is one numpy
operation over the batch. Tests check it against the per-candidate rollout on
the real ``wbc`` objects.

Scope: fixed-base robots (q̇ integrates as ``q + q̇ Δt``), Cartesian tasks in one
soft-priority level, no obstacles.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc.so3 import log3

from .rollouts import RolloutConfig, WBCParameters, feedforward_twists
from .trace import RolloutTrace

__all__ = ["BatchedKinematicRollout"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _skew(v: np.ndarray) -> np.ndarray:
    S = np.zeros((*v.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


class BatchedKinematicRollout:
    """Roll out N candidates (priority profiles, same parameters) of one configuration.

    Args:
        config: a ``kinematic`` configuration without obstacles on a fixed-base robot.

    Raises:
        ValueError: the configuration is outside the scope above.
    """

    def __init__(self, config: RolloutConfig) -> None:
        import robots

        if config.integrator != "kinematic":
            raise ValueError("integrator: the batched rollout is kinematic only")
        if config.obstacles:
            raise ValueError("obstacles: the batched rollout has no avoidance tasks")
        self.config = config
        self.robot = robots.load(config.robot)
        model = self.robot.model
        if model.nq != model.nv:
            raise ValueError(f"robot {config.robot!r} is not a fixed-base robot with nq == nv")
        self.model = model
        self.data = model.createData()
        self.q0 = self.robot.q0.copy() if config.q0 is None else np.asarray(config.q0, float)
        locked = config.locked_joints
        if locked is None:
            locked = tuple(n for n in model.names if "finger" in n)
        free = np.ones(model.nv, dtype=bool)
        for name in locked:
            if not model.existJointName(name):
                raise ValueError(f"locked_joints: {name!r} is not a joint of {config.robot!r}")
            j = model.joints[model.getJointId(name)]
            free[j.idx_v : j.idx_v + j.nv] = False
        self.free = np.flatnonzero(free)
        frames: list[int] = []
        self.pairs = []
        for t in config.tasks:
            rid, tid = self.robot.frame_id(t.root), self.robot.frame_id(t.tip)
            for fid in (rid, tid):
                if fid != 0 and fid not in frames:
                    frames.append(fid)
            self.pairs.append((rid, tid))
        self.frames = frames
        self.slot = {fid: i for i, fid in enumerate(frames)}
        self.ref_p = np.stack([t.positions for t in config.tasks], axis=1)  # (S, T, 3)
        self.ref_R = np.stack([t.rotations for t in config.tasks], axis=1)  # (S, T, 3, 3)
        self.ff = np.stack(
            [feedforward_twists(t.positions, t.rotations, config.dt) for t in config.tasks], axis=1
        )  # (S, T, 6)

    def run(self, params: WBCParameters, priorities: np.ndarray) -> list[RolloutTrace]:
        """Roll out every candidate's priorities (N, tasks, S); returns N traces."""
        cfg = self.config
        S, T = cfg.steps, len(cfg.tasks)
        W = np.asarray(priorities, dtype=float)
        if W.ndim != 3 or W.shape[1:] != (T, S):
            raise ValueError(f"priorities must have shape (N, {T}, {S}), got {W.shape}")
        names = [t.name for t in cfg.tasks]
        for label, table in (
            ("kp", params.kp),
            ("weight", params.weight),
            ("saturation", params.saturation),
        ):
            for n in names:
                if n not in table:
                    raise KeyError(f"params.{label} has no entry for task {n!r}")
        kp = np.array([params.kp[n] for n in names])[:, None]  # (T, 1)
        sat = np.array([params.saturation[n] for n in names])  # (T,)
        base_w = np.array([params.weight[n] for n in names])  # (T,)
        N = W.shape[0]
        nv, free = self.model.nv, self.free
        nf = len(self.frames)
        q = np.repeat(self.q0[None], N, axis=0)
        Q = np.zeros((N, S, nv))
        QD = np.zeros((N, S, nv))
        E = np.zeros((N, S, T, 6))
        P = np.zeros((N, S, T, 3))
        V = np.zeros((N, S, T, 6))
        Jf = np.zeros((N, nf + 1, 6, nv))  # slot nf: the world frame (zero Jacobian)
        pf = np.zeros((N, nf + 1, 3))
        Rf = np.repeat(np.eye(3)[None, None], N, axis=0).repeat(nf + 1, axis=1)
        slot = [self.slot.get(fid, nf) for pair in self.pairs for fid in pair]
        root_slots, tip_slots = np.array(slot[0::2]), np.array(slot[1::2])
        qmax_inv = 1.0 / cfg.max_solution_norm
        k_free = len(free)
        model, data = self.model, self.data
        for k in range(S):
            for n in range(N):
                pin.computeJointJacobians(model, data, q[n])
                # Only the task frames: updating all frames costs twice as much here.
                for i, fid in enumerate(self.frames):
                    M = pin.updateFramePlacement(model, data, fid)
                    Jf[n, i] = pin.getFrameJacobian(model, data, fid, _LWA)
                    pf[n, i] = M.translation
                    Rf[n, i] = M.rotation
            Rr, Rt = Rf[:, root_slots], Rf[:, tip_slots]  # (N, T, 3, 3)
            pr, pt = pf[:, root_slots], pf[:, tip_slots]
            RrT = np.swapaxes(Rr, -1, -2)
            rel_p = np.einsum("ntij,ntj->nti", RrT, pt - pr)
            rel_R = RrT @ Rt
            e = np.empty((N, T, 6))
            e[..., :3] = self.ref_p[k][None] - rel_p
            e[..., 3:] = log3(self.ref_R[k][None] @ np.swapaxes(rel_R, -1, -2))
            u = kp * e + self.ff[k][None]
            scale = np.max(np.abs(u) / sat[None, :, None], axis=-1)
            u /= np.maximum(scale, 1.0)[..., None]
            # relative Jacobians in the root frame (same formula as wbc.RobotModel)
            Jr, Jt = Jf[:, root_slots][..., free], Jf[:, tip_slots][..., free]  # (N,T,6,f)
            J = Jt - Jr
            J[..., :3, :] += _skew(pt - pr) @ Jr[..., 3:, :]
            J[..., :3, :] = RrT @ J[..., :3, :]
            J[..., 3:, :] = RrT @ J[..., 3:, :]
            A = J.reshape(N, 6 * T, k_free)
            b = u.reshape(N, 6 * T)
            w = np.repeat(base_w[None] * W[:, :, k], 6, axis=1)  # (N, 6T)
            x_free = self._solve(A, b, w, qmax_inv)
            x = np.zeros((N, nv))
            x[:, free] = x_free
            Q[:, k] = q
            QD[:, k] = x
            E[:, k] = e
            P[:, k] = rel_p
            V[:, k] = (A @ x_free[..., None])[..., 0].reshape(N, T, 6)
            q = q + x * cfg.dt
        traces = []
        for n in range(N):
            traces.append(
                RolloutTrace(
                    cfg.dt,
                    Q[n],
                    QD[n],
                    {nm: E[n, :, i] for i, nm in enumerate(names)},
                    {nm: P[n, :, i] for i, nm in enumerate(names)},
                    {nm: V[n, :, i] for i, nm in enumerate(names)},
                    None,
                    {nm: W[n, i] for i, nm in enumerate(names)},
                )
            )
        return traces

    def _solve(self, A: np.ndarray, b: np.ndarray, w: np.ndarray, qmax_inv: float) -> np.ndarray:
        """One weighted level of the ``hls`` solver for a batch (A.13, A.14).

        With ``M = W A = U S Vᵀ`` the damped solution is ``V S/(S² + λ²) Uᵀ W b``
        ``= (MᵀM + λ²I)⁻¹ Mᵀ W b`` on the range of M. The singular values for the
        damping come from the eigenvalues of the small Gram matrix ``MᵀM`` (a
        batched SVD costs several times more). With fewer active rows than dofs
        the Gram matrix is singular; then its eigenvectors with
        ``s² > 1e-12 s_max²`` span the range (below that the eigenvalues are
        rounding noise; the SVD's threshold is 1e-10 s_max).
        """
        N, m, nf = A.shape
        Aw = A * w[..., None]
        r = w * b
        G = np.swapaxes(Aw, 1, 2) @ Aw
        lam2 = np.linalg.eigvalsh(G)[:, ::-1]  # descending, = s²
        s = np.sqrt(np.clip(lam2, 0.0, None))
        k = np.count_nonzero(w, axis=1)
        idx = np.clip(np.minimum(k, nf), 1, min(m, nf)) - 1
        s_m = s[np.arange(N), idx]
        lam = np.where(
            s_m >= qmax_inv,
            0.0,
            np.where(
                s_m <= 0.5 * qmax_inv,
                0.5 * qmax_inv,
                np.sqrt(np.clip(s_m * (qmax_inv - s_m), 0.0, None)),
            ),
        )
        g = np.einsum("nmf,nm->nf", Aw, r)
        x = np.zeros((N, nf))
        # At least nf active rows: G + λ²I is positive definite (λ = 0 only when
        # s_min ≥ 1/q_max), so a plain solve gives the damped pseudo-inverse.
        full = k >= nf
        if np.any(full):
            H = G[full] + (lam[full] ** 2)[:, None, None] * np.eye(nf)
            x[full] = np.linalg.solve(H, g[full][..., None])[..., 0]
        part = ~full & (k > 0)
        if np.any(part):
            # Fewer rows than dofs: G is singular, keep its range only.
            l2, V = np.linalg.eigh(G[part])
            keep = l2 > 1e-12 * np.maximum(l2[:, -1:], 1.0)
            den = l2 + (lam[part] ** 2)[:, None]
            inv = np.divide(1.0, den, out=np.zeros_like(den), where=keep)
            y = inv * np.einsum("nfk,nf->nk", V, g[part])
            x[part] = np.einsum("nfk,nk->nf", V, y)
        x[k == 0] = 0.0
        return x
