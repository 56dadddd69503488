"""Physical bounds on the inputs of tasks and controllers.

Every number that reaches a scene's problem is checked against a documented bound,
so that no input (a request, a spec file, a learned model) can make one control cycle
arbitrarily expensive or numerically meaningless. The bounds are generous for real
robots and far below what breaks the solvers:

- task weights (soft priorities, 2.7/2.15) lie in ``[0, MAX_WEIGHT]``. Weights are
  relative and enter the QP cost squared (``Jᵀ W² J``), so its condition number grows
  with the square of the spread between tasks. With the posture task at ``1e-3``, the
  QP solver (proxsuite, default tolerances) still reaches the weighted least-squares
  optimum at ``MAX_WEIGHT`` in a few tens of iterations; ten times more already runs
  into its iteration limit and falls back. A strict ordering beyond that spread is
  what priority levels are for;
- controller gains (``kp`` in 1/s or 1/s², ``kd`` in 1/s) lie in ``[0, MAX_GAIN]``:
  ``1e4`` 1/s² is a bandwidth of 100 rad/s, above any servo the loop drives;
- positions (targets, obstacles) lie within ``WORKSPACE_RADIUS`` of the world origin
  in every axis;
- orientations given as quaternions must be unit quaternions up to
  ``QUATERNION_TOLERANCE`` on the norm; within it they are normalized, beyond it
  refused (a quaternion of huge or tiny entries is no rotation).

Each check raises :class:`ValueError` whose message starts with the field name and a
colon, so callers can report the field (``"weights: ..."``).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "MAX_GAIN",
    "MAX_WEIGHT",
    "QUATERNION_TOLERANCE",
    "WORKSPACE_RADIUS",
    "check_bounded",
    "check_position",
    "check_unit_quaternion",
]

#: largest task weight (dimensionless, relative between tasks)
MAX_WEIGHT = 1e4
#: largest controller gain (1/s for velocity-level ``kp`` and ``kd``, 1/s² for ``kp``
#: of acceleration-level controllers)
MAX_GAIN = 1e4
#: half side of the axis-aligned box around the world origin that holds every
#: position target (m)
WORKSPACE_RADIUS = 100.0
#: largest deviation of a quaternion's norm from 1 that is normalized silently
QUATERNION_TOLERANCE = 1e-2


def check_bounded(
    field: str, value, size: int, lower: float = -np.inf, upper: float = np.inf
) -> np.ndarray:
    """A finite vector of ``size`` values in ``[lower, upper]`` (a scalar is broadcast).

    Raises:
        ValueError: ``"<field>: <reason>"`` for a wrong length, a non-finite value or a
            value outside the bounds.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{field}: must be numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ValueError(f"{field}: must have length {size}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{field}: must be finite, got {arr.tolist()}")
    if (arr < lower).any() or (arr > upper).any():
        raise ValueError(f"{field}: must be in [{lower:g}, {upper:g}], got {arr.tolist()}")
    return arr


def check_position(field: str, value) -> np.ndarray:
    """A position (3, m) within :data:`WORKSPACE_RADIUS` of the origin in every axis.

    Raises:
        ValueError: ``"<field>: <reason>"``.
    """
    return check_bounded(field, value, 3, -WORKSPACE_RADIUS, WORKSPACE_RADIUS)


def check_unit_quaternion(field: str, wxyz) -> np.ndarray:
    """A unit quaternion ``(w, x, y, z)``, normalized; refused if far from unit norm.

    Raises:
        ValueError: ``"<field>: <reason>"`` for a wrong length, non-finite entries or a
            norm further than :data:`QUATERNION_TOLERANCE` from 1.
    """
    q = check_bounded(field, wxyz, 4, -1.0 - QUATERNION_TOLERANCE, 1.0 + QUATERNION_TOLERANCE)
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise ValueError(f"{field}: must be a unit quaternion (w, x, y, z), got norm {norm:g}")
    return q / norm
