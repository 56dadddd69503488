"""Compiled kernels of the per-cycle arithmetic (numba).

Each control cycle does a few dozen operations on 3- to 6-vectors: pose errors,
gains, saturation, bounds. As numpy calls each costs about a microsecond of call
overhead; fused into one compiled call each, the whole controller step costs
less than one. The kernels write into caller-owned buffers and allocate nothing.
They are the implementation behind the controllers and the ``velocity_qp``
bounds; the public classes stay the interface.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .so3 import log3_into as log3

__all__ = [
    "cartesian_acceleration",
    "cartesian_velocity",
    "contact_feedback",
    "eliminate_defined_variables",
    "finite_pose",
    "internal_force_projector",
    "joint_acceleration",
    "joint_velocity",
    "log3",
    "se3_log",
    "stacked_cost",
    "velocity_bounds",
]


@njit(cache=True, inline="always")
def _pose_error(
    R_ref: np.ndarray,
    p_ref: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    error: np.ndarray,
    E: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """``error = (p_r − p, log3(R_r Rᵀ))`` (6), with ``E`` the 3×3 buffer for ``R_r Rᵀ``."""
    for i in range(3):
        error[i] = p_ref[i] - p[i]
    for i in range(3):
        for j in range(3):
            E[i, j] = R_ref[i, 0] * R[j, 0] + R_ref[i, 1] * R[j, 1] + R_ref[i, 2] * R[j, 2]
    log3(E, error[3:])


@njit(cache=True, inline="always")
def _saturate(out: np.ndarray, inv_max: np.ndarray, n: int) -> None:  # pragma: no cover
    """Scale ``out[:n]`` as a whole so that every ``|out_i| · inv_max_i ≤ 1`` (0: unbounded)."""
    scale = 0.0
    for i in range(n):
        s = abs(out[i]) * inv_max[i]
        if s > scale:
            scale = s
    if scale > 1.0:
        for i in range(n):
            out[i] /= scale


@njit(cache=True)
def cartesian_velocity(
    R_ref: np.ndarray,
    p_ref: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    kp: np.ndarray,
    feedforward: np.ndarray,
    inv_max: np.ndarray,
    error: np.ndarray,
    E: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """2.17/4.2: ``error = (p_r − p, log3(R_r Rᵀ))``, ``out = sat(v_r + K_p error)``.

    ``inv_max`` holds 1/v̄ per element (0: unbounded); saturation scales the whole
    vector so that every ``|out_i| ≤ v̄_i``.
    """
    _pose_error(R_ref, p_ref, R, p, error, E)
    for i in range(6):
        out[i] = kp[i] * error[i] + feedforward[i]
    _saturate(out, inv_max, 6)


@njit(cache=True)
def cartesian_acceleration(
    R_ref: np.ndarray,
    p_ref: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    twist: np.ndarray,
    reference_twist: np.ndarray,
    reference_acceleration: np.ndarray,
    inv_max: np.ndarray,
    error: np.ndarray,
    E: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """2.21: ``out = sat(v̇_r + K_d (v_r − v) + K_p error)``.

    ``error`` and the saturation are those of :func:`cartesian_velocity`.
    """
    _pose_error(R_ref, p_ref, R, p, error, E)
    for i in range(6):
        out[i] = (
            kp[i] * error[i] + kd[i] * (reference_twist[i] - twist[i]) + reference_acceleration[i]
        )
    _saturate(out, inv_max, 6)


@njit(cache=True)
def se3_log(R: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """``log6`` of the transform ``(R, p)``: the twist ``(v, ω)`` (6, linear first).

    ``ω = log3(R)`` and ``v = V(ω)⁻¹ p`` with
    ``V⁻¹ = I − ½ [ω]× + β [ω]×²``, written as ``α p − ½ ω × p + β (ω·p) ω``
    (``α = θ sin θ / (2 (1 − cos θ))``, ``β = 1/θ² − sin θ / (2 θ (1 − cos θ))``),
    like ``pinocchio.log6``; a series below θ = 1e-2.
    """
    w = out[3:]
    log3(R, w)
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    t = math.sqrt(t2)
    if t < 1e-2:
        alpha = 1.0 - t2 / 12.0 - t2 * t2 / 720.0
        beta = 1.0 / 12.0 + t2 / 720.0
    else:
        st = math.sin(t)
        h = math.sin(0.5 * t)
        omc = 2.0 * h * h  # 1 − cos θ without cancellation
        alpha = t * st / (2.0 * omc)
        beta = 1.0 / t2 - st / (2.0 * t * omc)
    wp = w[0] * p[0] + w[1] * p[1] + w[2] * p[2]
    cx = w[1] * p[2] - w[2] * p[1]
    cy = w[2] * p[0] - w[0] * p[2]
    cz = w[0] * p[1] - w[1] * p[0]
    out[0] = alpha * p[0] - 0.5 * cx + beta * wp * w[0]
    out[1] = alpha * p[1] - 0.5 * cy + beta * wp * w[1]
    out[2] = alpha * p[2] - 0.5 * cz + beta * wp * w[2]


@njit(cache=True)
def contact_feedback(
    R: np.ndarray,
    p: np.ndarray,
    R_anchor: np.ndarray,
    p_anchor: np.ndarray,
    kp: float,
    E: np.ndarray,
    r: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """``out = K_p log6(M⁻¹ M_a)``: the scaled pose error of a contact (6, ``LOCAL`` axes).

    ``M = (R, p)`` is the contact frame's pose, ``M_a`` its anchor; ``E`` and ``r``
    are 3×3 and 3 work buffers.
    """
    for i in range(3):
        r[i] = (
            R[0, i] * (p_anchor[0] - p[0])
            + R[1, i] * (p_anchor[1] - p[1])
            + R[2, i] * (p_anchor[2] - p[2])
        )
        for j in range(3):
            E[i, j] = R[0, i] * R_anchor[0, j] + R[1, i] * R_anchor[1, j] + R[2, i] * R_anchor[2, j]
    se3_log(E, r, out)
    for i in range(6):
        out[i] *= kp


@njit(cache=True)
def joint_velocity(
    q_ref: np.ndarray,
    q: np.ndarray,
    index: np.ndarray,
    kp: np.ndarray,
    feedforward: np.ndarray,
    inv_max: np.ndarray,
    error: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """2.18: ``error = q_r − q[index]``, ``out = sat(q̇_r + K_p error)``."""
    for i in range(q_ref.shape[0]):
        e = q_ref[i] - q[index[i]]
        error[i] = e
        out[i] = kp[i] * e + feedforward[i]
    _saturate(out, inv_max, q_ref.shape[0])


@njit(cache=True)
def joint_acceleration(
    q_ref: np.ndarray,
    q: np.ndarray,
    q_index: np.ndarray,
    qd: np.ndarray,
    v_index: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    reference_velocity: np.ndarray,
    reference_acceleration: np.ndarray,
    inv_max: np.ndarray,
    error: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """2.22: ``error = q_r − q[q_index]``, ``out = sat(q̈_r + K_d (q̇_r − q̇[v_index]) + K_p error)``.

    Saturation as in :func:`joint_velocity`. Also the CoM law (the same PD on 3
    coordinates).
    """
    for i in range(q_ref.shape[0]):
        e = q_ref[i] - q[q_index[i]]
        error[i] = e
        u = kp[i] * e + kd[i] * (reference_velocity[i] - qd[v_index[i]])
        out[i] = u + reference_acceleration[i]
    _saturate(out, inv_max, q_ref.shape[0])


@njit(cache=True)
def velocity_bounds(
    q: np.ndarray,
    q_index: np.ndarray,
    v_index: np.ndarray,
    kq_min: np.ndarray,
    kq_max: np.ndarray,
    k: float,
    v_max: np.ndarray,
    position: bool,
    lb: np.ndarray,
    ub: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Bounds ``max(−q̇_max, k q_min − k q) ≤ q̇ ≤ min(q̇_max, k q_max − k q)``.

    ``k = γ/dt``; with ``position`` false only the velocity limits. Outside a position
    limit both bounds are kept within ``±q̇_max``, which leaves ``[q̇_max, q̇_max]``
    below a lower limit (and the mirror above an upper one): back at full speed.
    """
    for i in range(q_index.shape[0]):
        lo = -v_max[i]
        hi = v_max[i]
        if position:
            kq = k * q[q_index[i]]
            lo = min(max(lo, kq_min[i] - kq), v_max[i])
            hi = max(min(hi, kq_max[i] - kq), -v_max[i])
            if hi < lo:
                hi = lo
        lb[v_index[i]] = lo
        ub[v_index[i]] = hi


@njit(cache=True)
def stacked_cost(
    Ab: np.ndarray, w: np.ndarray, Abw: np.ndarray, reg: np.ndarray, H: np.ndarray, g: np.ndarray
) -> None:  # pragma: no cover - compiled
    """``H = AᵀW²A + diag(reg)``, ``g = −AᵀW²b`` from the stacked ``[A | b]`` (m×(n+1))."""
    m, n1 = Ab.shape
    n = n1 - 1
    for i in range(m):
        wi = w[i]
        for j in range(n1):
            Abw[i, j] = Ab[i, j] * wi
    G = np.dot(Abw.T, Abw)
    for i in range(n):
        for j in range(n):
            H[i, j] = G[i, j]
        H[i, i] += reg[i]
        g[i] = -G[i, n]


@njit(cache=True)
def finite_pose(R: np.ndarray, p: np.ndarray) -> bool:  # pragma: no cover - compiled
    """Whether ``R``, ``p`` are finite and ``R`` has the Frobenius norm √3 of a rotation."""
    fro = 0.0
    for i in range(3):
        for j in range(3):
            fro += R[i, j] * R[i, j]
    s = fro + p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
    return math.isfinite(s) and abs(fro - 3.0) < 1e-6


@njit(cache=True)
def internal_force_projector(
    G: np.ndarray, eps: float, out: np.ndarray
) -> bool:  # pragma: no cover - compiled
    """``out = ε (I − Gᵀ (G Gᵀ)⁻¹ G)`` for a full-row-rank ``G`` (r×k, r ≤ k).

    ``G Gᵀ`` is factored by Cholesky. Returns False (``out`` untouched) when it is
    not positive definite to rounding (``G`` rank deficient), so that the caller
    can use a general solve.
    """
    r, k = G.shape
    L = np.zeros((r, r))
    for i in range(r):
        for j in range(i + 1):
            s = 0.0
            for c in range(k):
                s += G[i, c] * G[j, c]
            d = s  # (G Gᵀ)_ij before elimination: the scale of the pivot
            for c in range(j):
                s -= L[i, c] * L[j, c]
            if i == j:
                if not s > 1e-12 * d:  # also False for NaN
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    # Y = L⁻¹ G (forward substitution), so Gᵀ (G Gᵀ)⁻¹ G = Yᵀ Y
    Y = np.empty((r, k))
    for c in range(k):
        for i in range(r):
            s = G[i, c]
            for j in range(i):
                s -= L[i, j] * Y[j, c]
            Y[i, c] = s / L[i, i]
    for a in range(k):
        for b in range(k):
            s = 0.0
            for i in range(r):
                s += Y[i, a] * Y[i, b]
            out[a, b] = eps * ((1.0 if a == b else 0.0) - s)
    return True


@njit(cache=True)
def eliminate_defined_variables(
    A: np.ndarray,
    b: np.ndarray,
    H: np.ndarray,
    g: np.ndarray,
    C: np.ndarray,
    l: np.ndarray,  # noqa: E741 - the QP's name
    u: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    E: np.ndarray,
    rows: np.ndarray,
    K: np.ndarray,
    keep: np.ndarray,
    A_out: np.ndarray,
    b_out: np.ndarray,
    H_out: np.ndarray,
    g_out: np.ndarray,
    C_out: np.ndarray,
    l_out: np.ndarray,
    u_out: np.ndarray,
    lb_out: np.ndarray,
    ub_out: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
) -> bool:  # pragma: no cover - compiled
    """The QP with the variables ``E`` substituted out (``x_E = h + G x_K``).

    ``E[j]`` is defined by equality row ``rows[j]`` alone; ``K`` are the other
    variables, ``keep`` the other equality rows. Writes the smaller QP: equalities
    ``A_out x_K = b_out``, cost ``H_out``, ``g_out``, inequalities ``C_out`` (the rows
    of ``C`` on ``K``, then one row per bound pair of ``x_E``) and bounds on ``x_K``
    (``lb``/``ub`` empty for none). Returns False, writing nothing, when the
    structure no longer holds: an ``E`` column with another non-zero in ``A``, a
    zero defining entry, cost on ``E``, or ``E`` in ``C``.
    """
    n_eq, n = A.shape
    ne = E.shape[0]
    for j in range(ne):
        e = E[j]
        if A[rows[j], e] == 0.0 or g[e] != 0.0:
            return False
        for i in range(n_eq):
            if i != rows[j] and A[i, e] != 0.0:
                return False
        for i in range(n):
            if H[i, e] != 0.0:
                return False
        for i in range(C.shape[0]):
            if C[i, e] != 0.0:
                return False
    nk = K.shape[0]
    for j in range(ne):
        r = rows[j]
        a = A[r, E[j]]
        h[j] = b[r] / a
        for c in range(nk):
            G[j, c] = -A[r, K[c]] / a
    for i in range(keep.shape[0]):
        r = keep[i]
        b_out[i] = b[r]
        for c in range(nk):
            A_out[i, c] = A[r, K[c]]
    for i in range(nk):
        ki = K[i]
        g_out[i] = g[ki]
        for c in range(nk):
            H_out[i, c] = H[ki, K[c]]
    nc = C.shape[0]
    for i in range(nc):
        l_out[i] = l[i]
        u_out[i] = u[i]
        for c in range(nk):
            C_out[i, c] = C[i, K[c]]
    box = lb.shape[0] > 0
    for j in range(ne):
        for c in range(nk):
            C_out[nc + j, c] = G[j, c]
        if box:
            l_out[nc + j] = lb[E[j]] - h[j]
            u_out[nc + j] = ub[E[j]] - h[j]
        else:
            l_out[nc + j] = -np.inf
            u_out[nc + j] = np.inf
    if box:
        for c in range(nk):
            lb_out[c] = lb[K[c]]
            ub_out[c] = ub[K[c]]
    return True
