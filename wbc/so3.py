"""Rotations as so(3) rotation vectors: log/exp maps and continuous trajectories (4.3-4.5).

A rotation vector ``r = θ ω̂`` (rad) represents the rotation by ``θ`` about the
unit axis ``ω̂``. The principal logarithm restricts ``θ`` to ``[0, π]``; along a
trajectory that passes through ``θ = π`` it jumps from ``π ω̂`` to ``-π ω̂``. The
continuous form replaces such a sample by an equivalent vector ``ω̂ (θ + 2πk)``
(the same rotation), which is how section 4.4.2 keeps regression targets smooth.

The one SO(3) module of the project: the vectorized maps here serve the recorder,
the preprocessing and the batched rollouts; :func:`log3_into` is the compiled
single-matrix log of the per-cycle kernels (:mod:`wbc.kernels`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_SMALL = 1e-8


def _skew(r: np.ndarray) -> np.ndarray:
    """Return the skew-symmetric matrices ``[r]×`` of vectors ``r`` (..., 3)."""
    out = np.zeros(r.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -r[..., 2], r[..., 1]
    out[..., 1, 0], out[..., 1, 2] = r[..., 2], -r[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -r[..., 1], r[..., 0]
    return out


def exp3(r: np.ndarray) -> np.ndarray:
    """Return the rotation matrices ``exp([r]×)`` (Rodrigues' formula).

    Args:
        r: rotation vectors (rad), shape (3,) or (N, 3).

    Returns:
        Rotation matrices, shape (3, 3) or (N, 3, 3).
    """
    r = np.asarray(r, dtype=float)
    theta = np.linalg.norm(r, axis=-1)[..., None, None]
    k = _skew(r)
    small = theta < 1e-4
    t2 = theta * theta
    safe = np.where(small, 1.0, theta)
    # Taylor series below 1e-4 rad keep full precision where sin(θ)/θ cancels.
    a = np.where(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - np.cos(safe)) / (safe * safe))
    return np.eye(3) + a * k + b * (k @ k)


def log3(rotation: np.ndarray) -> np.ndarray:
    """Return the principal rotation vectors of rotation matrices, eqs. (4.3)-(4.5).

    The angle is ``θ = atan2(‖w‖, (tr R − 1)/2) ∈ [0, π]`` with ``w = vee(R − Rᵀ)/2``,
    accurate at both ends, where ``acos`` of the trace is not. At ``θ = π`` the axis
    sign is ambiguous; this returns the axis with a non-negative z component (the
    "upper half" of 4.4.2), then non-negative y, then x.

    Args:
        rotation: rotation matrices, shape (..., 3, 3).

    Returns:
        Rotation vectors (rad), shape (..., 3).
    """
    rot = np.asarray(rotation, dtype=float)
    if rot.shape[-2:] != (3, 3):
        raise ValueError(f"rotation must have shape (..., 3, 3), got {rot.shape}")
    shape = rot.shape[:-2]
    rot = rot.reshape(-1, 3, 3)
    vee = np.stack(
        [rot[:, 2, 1] - rot[:, 1, 2], rot[:, 0, 2] - rot[:, 2, 0], rot[:, 1, 0] - rot[:, 0, 1]],
        axis=1,
    )
    cos = np.clip((np.trace(rot, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    sin2 = np.linalg.norm(vee, axis=1)  # 2 sin θ
    theta = np.arctan2(sin2 / 2.0, cos)
    out = np.empty((rot.shape[0], 3))
    # Near π, (R - Rᵀ)/(2 sin θ) loses all precision; use the symmetric part instead.
    near_pi = theta > np.pi - 1e-3
    regular = ~near_pi
    small = regular & (theta < 1e-4)
    t2 = theta * theta
    with np.errstate(divide="ignore", invalid="ignore"):
        # θ / (2 sin θ), its series below 1e-4 rad
        factor = np.where(small, 0.5 + t2 / 12.0 + 7.0 * t2 * t2 / 720.0, theta / sin2)
    out[regular] = factor[regular, None] * vee[regular]
    if np.any(near_pi):
        r = rot[near_pi]
        th = theta[near_pi]
        # R + Rᵀ = 2 cos θ I + 2 (1 - cos θ) ω̂ω̂ᵀ gives ω̂ up to sign from its largest column.
        sym = (r + np.transpose(r, (0, 2, 1))) / 2.0
        outer = (sym - cos[near_pi, None, None] * np.eye(3)) / (1.0 - cos[near_pi, None, None])
        col = np.argmax(np.diagonal(outer, axis1=1, axis2=2), axis=1)
        axis = outer[np.arange(len(col)), :, col]
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        # The skew part, tiny but exact in sign, decides the sign while θ < π.
        sign = np.sign(np.einsum("ij,ij->i", axis, vee[near_pi]))
        at_pi = np.abs(np.einsum("ij,ij->i", axis, vee[near_pi])) < 1e-12
        canon = _canonical_sign(axis)
        sign = np.where(at_pi, canon, np.where(sign == 0, 1.0, sign))
        out[near_pi] = (sign * th)[:, None] * axis
    return out.reshape(shape + (3,))


def _canonical_sign(axis: np.ndarray) -> np.ndarray:
    """Return ±1 per row so that the first non-zero of (z, y, x) is positive."""
    sign = np.ones(len(axis))
    for row, a in enumerate(axis):
        for comp in (a[2], a[1], a[0]):
            if abs(comp) > 1e-12:
                sign[row] = 1.0 if comp > 0 else -1.0
                break
    return sign


def make_continuous(rotvec: np.ndarray) -> np.ndarray:
    """Return a rotation-vector trajectory without jumps at ``θ = 0`` and ``θ = π`` (4.4.2).

    The first sample is kept as the principal log. Every later sample is replaced
    by the equivalent vector ``ω̂ (θ + 2πk)``, ``k ∈ {-2, ..., 2}``, nearest to its
    predecessor, so the thesis's rule "flip the axis and use 2π − θ when the axis
    changes sign" is applied wherever it removes a jump and only there.

    Args:
        rotvec: rotation vectors (rad), shape (N, 3).

    Returns:
        Continuous rotation vectors (rad), shape (N, 3); ``exp3`` of each row is
        the same rotation as the input row.
    """
    r = np.array(rotvec, dtype=float, copy=True)
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"rotvec must have shape (N, 3), got {r.shape}")
    theta = np.linalg.norm(r, axis=1)
    for i in range(1, len(r)):
        if theta[i] < _SMALL:
            continue
        axis = r[i] / theta[i]
        ks = np.arange(-2, 3)
        cands = (theta[i] + 2.0 * np.pi * ks)[:, None] * axis
        r[i] = cands[np.argmin(np.linalg.norm(cands - r[i - 1], axis=1))]
    return r


@njit(cache=True)
def log3_into(R: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Rotation vector ``θ ω̂`` of the rotation matrix ``R`` into ``out`` (3).

    Exact near θ = 0 (series) and near θ = π (axis from the symmetric part, its sign
    from the antisymmetric part), like ``pinocchio.log3``.
    """
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    wx = R[2, 1] - R[1, 2]
    wy = R[0, 2] - R[2, 0]
    wz = R[1, 0] - R[0, 1]
    # atan2 of (sin θ, cos θ) stays accurate at both ends, where acos(c) does not
    theta = math.atan2(0.5 * math.sqrt(wx * wx + wy * wy + wz * wz), c)
    if theta < 1e-4:
        f = 0.5 + theta * theta / 12.0  # θ / (2 sin θ), series
        out[0], out[1], out[2] = f * wx, f * wy, f * wz
    elif theta < math.pi - 1e-3:
        f = theta / (2.0 * math.sin(theta))
        out[0], out[1], out[2] = f * wx, f * wy, f * wz
    else:
        # R + Rᵀ = 2 c I + 2 (1 − c) a aᵀ: take the axis from the largest diagonal entry.
        d = 1.0 - c
        a0 = (R[0, 0] - c) / d
        a1 = (R[1, 1] - c) / d
        a2 = (R[2, 2] - c) / d
        if a0 >= a1 and a0 >= a2:
            x = math.sqrt(max(a0, 0.0))
            y = (R[0, 1] + R[1, 0]) / (2.0 * d * x)
            z = (R[0, 2] + R[2, 0]) / (2.0 * d * x)
        elif a1 >= a2:
            y = math.sqrt(max(a1, 0.0))
            x = (R[0, 1] + R[1, 0]) / (2.0 * d * y)
            z = (R[1, 2] + R[2, 1]) / (2.0 * d * y)
        else:
            z = math.sqrt(max(a2, 0.0))
            x = (R[0, 2] + R[2, 0]) / (2.0 * d * z)
            y = (R[1, 2] + R[2, 1]) / (2.0 * d * z)
        n = math.sqrt(x * x + y * y + z * z)
        if x * wx + y * wy + z * wz < 0.0:  # w = 2 sin θ a, sin θ > 0 below π
            n = -n
        out[0], out[1], out[2] = theta * x / n, theta * y / n, theta * z / n
