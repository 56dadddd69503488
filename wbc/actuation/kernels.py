"""Compiled kernels of the actuation-space maps (numba), one call per control cycle.

The loop-closure Jacobian ``K`` and the map ``Ĝ = G G_u⁻¹`` (6.2) are a few small
dense operations on index sets; as numpy calls each costs a microsecond or more of
call overhead, fused they cost about one. :class:`~wbc.actuation.ActuationModel`
calls them; :meth:`robots.hybrid.ClosedLoopKinematics.maps` is the reference they
are tested against.

The loop geometry of ``L`` loops is a tuple ``(pa, pb, Ra, mask_a, mask_b, rows)``,
refreshed once per cycle from the frame placements: ``pa``, ``pb`` the two loop
points in the world (L×3, m); ``Ra`` the rotations of the residual frames, those of
the first points (L×3×3); ``mask_a``, ``mask_b`` the spanning-tree columns moving
each point (L×nv, bool); ``rows`` the kept residual rows per loop, ``-1`` where
unused (L×3).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["actuation_map", "loop_drift", "loop_jacobian", "loop_residual"]


@njit(cache=True)
def _kept_rows(Ra, rows, loop, d, out, r):  # pragma: no cover - compiled
    # The kept rows of R_aᵀ d of one loop into out[r:]; returns the next free row.
    for k in range(3):
        row = rows[loop, k]
        if row >= 0:
            out[r] = Ra[loop, 0, row] * d[0] + Ra[loop, 1, row] * d[1] + Ra[loop, 2, row] * d[2]
            r += 1
    return r


@njit(cache=True)
def loop_residual(geometry, out):  # pragma: no cover - compiled
    """Write the loop residual ``φ``: the kept rows of ``R_aᵀ (p_a − p_b)`` (m) into ``out``.

    Args:
        geometry: the loop geometry (module docstring).
        out: ``φ`` (nc), overwritten.
    """
    pa, pb, Ra, _, _, rows = geometry
    d = np.zeros(3)
    r = 0
    for loop in range(pa.shape[0]):
        for i in range(3):
            d[i] = pa[loop, i] - pb[loop, i]
        r = _kept_rows(Ra, rows, loop, d, out, r)


@njit(cache=True)
def _point_acceleration(J, dJ, v, p, mask, out):  # pragma: no cover - compiled
    # Spatial velocity (v_O, ω) = J v and acceleration at q̈ = 0, J̇ v, in world
    # coordinates at the world origin; the point's velocity is ṗ = v_O + ω × p and its
    # classical acceleration p̈ = v̇_O + ω̇ × p + ω × ṗ.
    V = np.zeros(6)
    A = np.zeros(6)
    for j in range(v.shape[0]):
        if mask[j]:
            for i in range(6):
                V[i] += J[i, j] * v[j]
                A[i] += dJ[i, j] * v[j]
    pd0 = V[0] + V[4] * p[2] - V[5] * p[1]
    pd1 = V[1] + V[5] * p[0] - V[3] * p[2]
    pd2 = V[2] + V[3] * p[1] - V[4] * p[0]
    out[0] = A[0] + A[4] * p[2] - A[5] * p[1] + V[4] * pd2 - V[5] * pd1
    out[1] = A[1] + A[5] * p[0] - A[3] * p[2] + V[5] * pd0 - V[3] * pd2
    out[2] = A[2] + A[3] * p[1] - A[4] * p[0] + V[3] * pd1 - V[4] * pd0


@njit(cache=True)
def loop_drift(J, dJ, v, geometry, out):  # pragma: no cover - compiled
    """Write ``K̇ q̇``, the loop residual's acceleration at ``q̈ = 0`` (m/s²), into ``out``.

    The kept rows of ``R_aᵀ (p̈_a − p̈_b)``: along closed-loop motions the terms of the
    rotating residual frame multiply ``p_a − p_b`` or its rate, both zero.

    Args:
        J: world-frame joint Jacobians (``data.J``, 6×nv).
        dJ: their time variation (``computeJointJacobiansTimeVariation``, 6×nv).
        v: spanning-tree velocity (nv).
        geometry: the loop geometry (module docstring).
        out: ``K̇ q̇`` (nc), overwritten.
    """
    pa, pb, Ra, mask_a, mask_b, rows = geometry
    aa = np.zeros(3)
    ab = np.zeros(3)
    r = 0
    for loop in range(pa.shape[0]):
        _point_acceleration(J, dJ, v, pa[loop], mask_a[loop], aa)
        _point_acceleration(J, dJ, v, pb[loop], mask_b[loop], ab)
        r = _kept_rows(Ra, rows, loop, aa - ab, out, r)


@njit(cache=True)
def loop_jacobian(J, geometry, out):  # pragma: no cover - compiled
    """Write the loop-closure Jacobian ``K`` (``∂φ/∂q`` at closed loops) into ``out``.

    Loop ``l`` contributes the kept rows of ``R_aᵀ (J_pa − J_pb)``, where ``J_p`` is the
    world-aligned linear Jacobian of the point ``p``: ``J[:3] − [p]× J[3:]`` over the
    columns that move it (``mask``).

    Args:
        J: world-frame joint Jacobians of pinocchio (``data.J``, 6×nv).
        geometry: the loop geometry (module docstring).
        out: ``K`` (nc×nv), overwritten.
    """
    pa, pb, Ra, mask_a, mask_b, rows = geometry
    nv = J.shape[1]
    d = np.zeros(3)
    r = 0
    for loop in range(pa.shape[0]):
        for j in range(nv):
            for i in range(3):
                i1, i2 = (i + 1) % 3, (i + 2) % 3
                # ([p]× w)_i = p_i1 w_i2 − p_i2 w_i1
                di = 0.0
                if mask_a[loop, j]:
                    di += J[i, j] - (pa[loop, i1] * J[3 + i2, j] - pa[loop, i2] * J[3 + i1, j])
                if mask_b[loop, j]:
                    di -= J[i, j] - (pb[loop, i1] * J[3 + i2, j] - pb[loop, i2] * J[3 + i1, j])
                d[i] = di
            _kept_rows(Ra, rows, loop, d, out[:, j], r)
        for k in range(3):
            if rows[loop, k] >= 0:
                r += 1


@njit(cache=True)
def actuation_map(K, u_idx, p_idx, G_hat, Kp_inv, work):  # pragma: no cover - compiled
    """``Ĝ = G G_u⁻¹`` from ``K`` (6.2): ``Ĝ[u] = I``, ``Ĝ[p] = −K_p⁻¹ K_u``.

    ``q̇ = Ĝ ũ̇`` is the closed-loop motion (``K q̇ = 0``) with actuation velocities
    ``ũ̇``; with ``K_p`` the (square) block of the passive dofs ``p`` it is the same
    matrix as ``G G_u⁻¹`` whenever both exist, without forming ``G`` and inverting
    ``G_u``. Gauss–Jordan elimination with partial pivoting.

    Args:
        K: loop-closure Jacobian (nc×nv).
        u_idx: actuation dofs ``ũ`` (floating base, then actuators), nv_u.
        p_idx: passive dofs, nc of them.
        G_hat: output (nv×nv_u); its ``u`` rows must hold the identity already.
        Kp_inv: output ``K_p⁻¹`` (nc×nc).
        work: scratch (nc×nc).

    Returns:
        The 1-norm condition number ``‖K_p‖₁ ‖K_p⁻¹‖₁`` (inf when singular; the
        outputs are then not valid).
    """
    n = p_idx.shape[0]
    norm_a = 0.0
    for j in range(n):
        s = 0.0
        for i in range(n):
            work[i, j] = K[i, p_idx[j]]
            s += abs(work[i, j])
        norm_a = max(norm_a, s)
    for i in range(n):
        for j in range(n):
            Kp_inv[i, j] = 1.0 if i == j else 0.0
    for col in range(n):
        piv, best = col, abs(work[col, col])
        for i in range(col + 1, n):
            if abs(work[i, col]) > best:
                piv, best = i, abs(work[i, col])
        if best <= 1e-300:
            return np.inf
        if piv != col:
            for j in range(n):
                work[col, j], work[piv, j] = work[piv, j], work[col, j]
                Kp_inv[col, j], Kp_inv[piv, j] = Kp_inv[piv, j], Kp_inv[col, j]
        inv_p = 1.0 / work[col, col]
        for j in range(n):
            work[col, j] *= inv_p
            Kp_inv[col, j] *= inv_p
        for i in range(n):
            if i != col:
                f = work[i, col]
                if f != 0.0:
                    for j in range(n):
                        work[i, j] -= f * work[col, j]
                        Kp_inv[i, j] -= f * Kp_inv[col, j]
    norm_inv = 0.0
    for j in range(n):
        s = 0.0
        for i in range(n):
            s += abs(Kp_inv[i, j])
        norm_inv = max(norm_inv, s)
    m = u_idx.shape[0]
    for i in range(n):
        pi = p_idx[i]
        for j in range(m):
            uj = u_idx[j]
            acc = 0.0
            for k in range(n):
                acc += Kp_inv[i, k] * K[k, uj]
            G_hat[pi, j] = -acc
    return norm_a * norm_inv
