"""``qp``: proxsuite dense QPs, one reused and warm-started solver object per level.

A single level is one QP ``min ½ xᵀ H x + gᵀ x`` (``H``, ``g`` from
:meth:`~wbc.problem.Problem.cost`) subject to the problem's equalities,
inequalities and bounds. Strict levels are a sequence of QPs with slacks
(2.13, 2.14): after level ``k`` the achieved values of its weighted rows are
frozen as equalities of all lower levels, ``W_k A_k x = W_k A_k x*_k``. This is
the slack formulation with ``ε_k*`` eliminated (``W_k (A_k x − b_k) = ε_k*``);
rows of weight zero become ``0 = 0`` so the QP sizes, and thus the solver objects,
stay the same from cycle to cycle (``update``, never a new ``init``).

A QP that is not solved (infeasible, iteration limit, non-finite data) falls back
to the damped least-squares solution of the same problem clipped to the bounds;
:attr:`QPSolver.fallback_count` counts these cycles. Nothing is raised.
"""

from __future__ import annotations

import math

import numpy as np
import proxsuite

from ..problem import Problem
from .base import SolveInfo, Solver
from .hls import HLSSolver

__all__ = ["QPSolver"]

_dense = proxsuite.proxqp.dense
_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
_WARM = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
# proxsuite treats bounds beyond this as absent; inf itself upsets its scaling.
_BIG = 1e20


def _all_finite(lb: np.ndarray, ub: np.ndarray) -> bool:
    # Absent bounds are -inf below and +inf above; min/max also propagate NaN. (A dot
    # product would be cheaper but warns on inf * 0.)
    return math.isfinite(lb.min()) and math.isfinite(ub.max())


class _LevelQP:
    """The proxsuite object of one level plus its constraint buffers."""

    def __init__(self, n: int, n_eq: int, n_in: int, box: bool, settings: dict):
        self.key = (n, n_eq, n_in, box)
        self.qp = _dense.QP(n, n_eq, n_in, box, _dense.HessianType.Dense)
        for name, value in settings.items():
            setattr(self.qp.settings, name, value)
        self.qp.settings.initial_guess = _WARM
        self.A = np.zeros((n_eq, n))
        self.b = np.zeros(n_eq)
        self.lb_buf = np.zeros(n) if box else None
        self.ub_buf = np.zeros(n) if box else None
        self.lb, self.ub = self.lb_buf, self.ub_buf
        self.initialized = False

    def run(self, H, g, C, l, u):  # noqa: E741 - proxsuite's name
        qp = self.qp
        if not self.initialized:
            A = self.A if self.A.shape[0] else None
            b = self.b if self.A.shape[0] else None
            qp.init(H, g, A, b, C, l, u, self.lb, self.ub)
            self.initialized = True
        elif self.A.shape[0] or C is not None:
            A = self.A if self.A.shape[0] else None
            b = self.b if self.A.shape[0] else None
            qp.update(H=H, g=g, A=A, b=b, C=C, l=l, u=u, l_box=self.lb, u_box=self.ub)
        elif self.lb is not None:
            qp.update(H=H, g=g, l_box=self.lb, u_box=self.ub)
        else:
            qp.update(H=H, g=g)
        qp.solve()
        return qp.results


class QPSolver(Solver):
    """Sequential proxsuite QPs for strict levels, with a least-squares fallback.

    Args:
        eps_abs: proxsuite absolute accuracy (primal and dual residuals); 1e-6 is
            plenty for control, tests of exactness pass 1e-12.
        eps_rel: proxsuite relative accuracy.
        max_iter: proxsuite iteration limit per QP.
        eps_primal_inf: proxsuite's primal infeasibility threshold. Its default (1e-4)
            declares feasible but badly scaled QPs infeasible (actuator columns of a
            parallel mechanism are ~20x the base columns), so it is tightened here.
        eps_dual_inf: proxsuite's dual infeasibility threshold.
        fallback: least-squares solver used when a QP fails (default ``HLSSolver()``).

    Raises:
        ValueError: non-positive ``eps_abs`` or ``max_iter``, negative ``eps_rel``.
    """

    def __init__(
        self,
        eps_abs: float = 1e-6,
        eps_rel: float = 0.0,
        max_iter: int = 1000,
        eps_primal_inf: float = 1e-9,
        eps_dual_inf: float = 1e-9,
        fallback: HLSSolver | None = None,
    ):
        super().__init__()
        if not np.isfinite(eps_abs) or eps_abs <= 0:
            raise ValueError(f"eps_abs must be positive, got {eps_abs!r}")
        if not np.isfinite(eps_rel) or eps_rel < 0:
            raise ValueError(f"eps_rel must be non-negative, got {eps_rel!r}")
        if int(max_iter) <= 0:
            raise ValueError(f"max_iter must be positive, got {max_iter!r}")
        for name, value in (("eps_primal_inf", eps_primal_inf), ("eps_dual_inf", eps_dual_inf)):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be positive, got {value!r}")
        self._settings = {
            "eps_abs": float(eps_abs),
            "eps_rel": float(eps_rel),
            "max_iter": int(max_iter),
            "eps_primal_inf": float(eps_primal_inf),
            "eps_dual_inf": float(eps_dual_inf),
        }
        self.fallback = fallback if fallback is not None else HLSSolver()
        self._levels: list[_LevelQP] = []
        self._x = np.zeros(0)

    def _level_qp(self, k: int, n: int, n_eq: int, n_in: int, box: bool) -> _LevelQP:
        key = (n, n_eq, n_in, box)
        while len(self._levels) <= k:
            self._levels.append(_LevelQP(n, n_eq, n_in, box, self._settings))
        if self._levels[k].key != key:
            self._levels[k] = _LevelQP(n, n_eq, n_in, box, self._settings)
        return self._levels[k]

    def solve(self, problem: Problem) -> np.ndarray:
        """Solve level by level; on failure use the clipped least-squares fallback."""
        if (
            len(problem.levels) == 1
            and problem.lb is not None
            and not problem.A.shape[0]
            and not problem.C.shape[0]
            and self._levels
            and self._levels[0].initialized
            and self._levels[0].key == (problem.n, 0, 0, True)
        ):
            x = self._solve_single(problem)
            if x is not None:
                return x
        try:
            x, iters, status = self._solve(problem)
        except (ValueError, RuntimeError, TypeError, np.linalg.LinAlgError) as err:
            x, iters, status = None, 0, f"error: {err}"
        if x is not None and math.isfinite(x @ x):
            info = self.info
            info.status, info.iterations, info.fallback = "solved", iters, False
            info.levels = len(problem.levels)
            return x
        self.fallback_count += 1
        # A failed proxsuite solve leaves a warm start that makes the next solves fail
        # too (spurious infeasibility for tens of cycles): start cold after a failure.
        self._levels.clear()
        x = self.fallback.solve(problem)
        if problem.lb is not None:
            np.clip(x, problem.lb, problem.ub, out=x)
        self.info = SolveInfo(status, iters, True, len(problem.levels))
        return x

    def _solve_single(self, problem: Problem) -> np.ndarray | None:
        # The common case (one level, bounds only, solver already initialized) without
        # the bookkeeping of the general path; None sends the caller to that path.
        lqp = self._levels[0]
        lb, ub = problem.lb, problem.ub
        if not _all_finite(lb, ub):
            return None
        try:
            H, g = problem.cost(0)
            qp = lqp.qp
            qp.update(H=H, g=g, l_box=lb, u_box=ub)
            qp.solve()
        except (ValueError, RuntimeError, TypeError):
            return None
        res = qp.results
        info = res.info
        if info.status is not _SOLVED:
            return None
        x = res.x
        if not math.isfinite(x @ x):
            return None
        out = self.info
        out.status, out.iterations, out.fallback, out.levels = "solved", info.iter, False, 1
        return x.copy()

    def _solve(self, problem: Problem):
        n = problem.n
        box = problem.lb is not None
        p = problem.A.shape[0]
        C = problem.C if problem.C.shape[0] else None
        l_in = problem.l if C is not None else None
        u_in = problem.u if C is not None else None
        x = None
        iters = 0
        frozen = 0
        for k, level in enumerate(problem.levels):
            lqp = self._level_qp(k, n, p + frozen, 0 if C is None else C.shape[0], box)
            if p:
                lqp.A[:p] = problem.A
                lqp.b[:p] = problem.b
            row = p
            for j in range(k):
                # Freeze the weighted rows of the higher levels at the achieved values.
                prev = problem.levels[j]
                Aw = prev.weighted()
                lqp.A[row : row + prev.m] = Aw
                np.matmul(Aw, x, out=lqp.b[row : row + prev.m])
                row += prev.m
            if box:
                lb, ub = problem.lb, problem.ub
                # inf only where a bound is absent; checking costs less than clipping
                if _all_finite(lb, ub):
                    lqp.lb, lqp.ub = lb, ub
                else:
                    lqp.lb, lqp.ub = lqp.lb_buf, lqp.ub_buf
                    np.clip(lb, -_BIG, _BIG, out=lqp.lb)
                    np.clip(ub, -_BIG, _BIG, out=lqp.ub)
            H, g = problem.cost(k)
            res = lqp.run(H, g, C, l_in, u_in)
            iters += res.info.iter
            if res.info.status is not _SOLVED:
                return None, iters, f"level {k}: {res.info.status.name}"
            x = res.x
            frozen += level.m
        if x is None:  # no task levels: only constraints
            return np.zeros(n), 0, "solved"
        return x.copy(), iters, "solved"
