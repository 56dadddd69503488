"""``hls``: hierarchical damped least squares (2.6, 2.7, A.12–A.14).

Strict levels are solved by null-space recursion (2.6): level ``k`` gets
``q̇_k = q̇_{k−1} + Z_{k−1} (M_k)^+ W_k (b_k − A_k q̇_{k−1})`` with
``M_k = W_k A_k Z_{k−1}`` and ``Z_k = Z_{k−1} (I − V_k V_kᵀ)``, ``V_k`` the right
singular vectors of ``M_k`` with non-zero singular values. Inside a level the row
weights ``W_k`` trade tasks off (soft priorities, 2.7). Joint weights enter as
``Z_0 = diag(w_q)``: the solution minimizes ``Σ_j (q̇_j / w_q,j)²`` among the
optimal ones, and ``w_q,j = 0`` locks dof ``j``. The pseudo-inverse is damped,
``s/(s² + λ²)`` (A.13), with a fixed ``λ`` or the adaptive ``λ`` of A.14, computed
from the smallest singular value a level can use; projections use the undamped
rank, so damping a lower level never disturbs a higher one.

Hard equalities ``A x = b`` of the problem become the highest level; inequalities
and bounds are not representable in least squares and are ignored (the QP
solver enforces them). The solver never fails: it returns the best least-squares
answer even for infeasible or singular levels.
"""

from __future__ import annotations

import numpy as np

from ..problem import Problem
from .base import SolveInfo, Solver

__all__ = ["HLSSolver", "adaptive_damping"]


def adaptive_damping(s_min: float, max_solution_norm: float) -> float:
    """Damping factor λ of A.14 from the smallest singular value ``s_min``.

    Args:
        s_min: smallest singular value of the (projected, weighted) level matrix.
        max_solution_norm: q_max, the largest solution norm the inverse may produce.

    Returns:
        0 far from singularities (``s_min ≥ 1/q_max``), ``1/(2 q_max)`` close to them,
        ``sqrt(s_min (1/q_max − s_min))`` in between (continuous).
    """
    inv = 1.0 / max_solution_norm
    if s_min >= inv:
        return 0.0
    if s_min <= 0.5 * inv:
        return 0.5 * inv
    return float(np.sqrt(s_min * (inv - s_min)))


class HLSSolver(Solver):
    """Hierarchical damped least squares with soft weights and joint weights.

    Args:
        damping: ``"adaptive"`` for A.14, or a fixed λ ≥ 0 (0: plain pseudo-inverse).
        max_solution_norm: q_max of A.14 (rad/s), > 0.
        rank_tolerance: singular values below ``rank_tolerance · max(1, s_max)`` count
            as zero.

    Raises:
        ValueError: bad ``damping``, ``max_solution_norm`` or ``rank_tolerance``.
    """

    def __init__(
        self,
        damping: float | str = "adaptive",
        max_solution_norm: float = 10.0,
        rank_tolerance: float = 1e-10,
    ):
        super().__init__()
        if isinstance(damping, str):
            if damping != "adaptive":
                raise ValueError(f"damping must be 'adaptive' or a number >= 0, got {damping!r}")
        elif not np.isfinite(damping) or damping < 0:
            raise ValueError(f"damping must be 'adaptive' or a number >= 0, got {damping!r}")
        if not np.isfinite(max_solution_norm) or max_solution_norm <= 0:
            raise ValueError(f"max_solution_norm must be positive, got {max_solution_norm!r}")
        if not np.isfinite(rank_tolerance) or rank_tolerance <= 0:
            raise ValueError(f"rank_tolerance must be positive, got {rank_tolerance!r}")
        self.damping = damping
        self.max_solution_norm = float(max_solution_norm)
        self.rank_tolerance = float(rank_tolerance)
        #: damping λ used on each level in the last solve
        self.last_damping: list[float] = []

    def _rows(self, problem: Problem):
        if problem.A.shape[0]:
            yield problem.A, problem.b, np.ones(problem.A.shape[0])
        for level in problem.levels:
            yield level.A, level.b, level.w

    def solve(self, problem: Problem) -> np.ndarray:
        """Solve all levels in order of priority; see the module docstring."""
        n = problem.n
        x = np.zeros(n)
        try:
            # overflow (absurd weights) gives non-finite values, handled below
            with np.errstate(all="ignore"):
                x = self._solve(problem, x)
            status = "solved"
        except (np.linalg.LinAlgError, ValueError, FloatingPointError) as err:
            x[:] = 0.0
            status = f"failed: {err}"
        if not np.isfinite(x).all():
            x[:] = 0.0
            status = "failed: non-finite solution"
        failed = status != "solved"
        if failed:
            self.fallback_count += 1
        self.info = SolveInfo(status, 0, failed, len(problem.levels))
        return x

    def _solve(self, problem: Problem, x: np.ndarray) -> np.ndarray:
        d = problem.joint_weights
        Z = np.diag(d)
        free = int(np.count_nonzero(d))
        self.last_damping = []
        for A, b, w in self._rows(problem):
            if free == 0:
                break
            k = int(np.count_nonzero(w))
            if k == 0:
                self.last_damping.append(0.0)
                continue
            Aw = A * w[:, None]
            r = w * (b - A @ x)
            M = Aw @ Z
            U, s, Vt = np.linalg.svd(M, full_matrices=False)
            tol = self.rank_tolerance * max(1.0, s[0])
            rank = int(np.count_nonzero(s > tol))
            if rank == 0:
                self.last_damping.append(0.0)
                continue
            if self.damping == "adaptive":
                # The smallest singular value this level can use: k weighted rows, `free`
                # remaining dofs. Zero weights and used-up dofs are not singularities.
                s_m = s[min(k, free, len(s)) - 1]
                lam = adaptive_damping(float(s_m), self.max_solution_norm)
            else:
                lam = float(self.damping)
            self.last_damping.append(lam)
            s_r = s[:rank]
            inv = s_r / (s_r * s_r + lam * lam)
            x += Z @ (Vt[:rank].T @ (inv * (U[:, :rank].T @ r)))
            V = Vt[:rank]
            Z -= (Z @ V.T) @ V
            free -= rank
        return x
