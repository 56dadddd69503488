"""``qp``: dense QPs per level, solved by daqp (default) or proxsuite, with a per-cycle budget.

A single level is one QP ``min ½ xᵀ H x + gᵀ x`` (``H``, ``g`` from
:meth:`~wbc.problem.Problem.cost`) subject to the problem's equalities,
inequalities and bounds. Strict levels are a sequence of QPs with slacks
(2.13, 2.14): after level ``k`` the achieved values of its weighted rows are
frozen as equalities of all lower levels, ``W_k A_k x = W_k A_k x*_k``. This is
the slack formulation with ``ε_k*`` eliminated (``W_k (A_k x − b_k) = ε_k*``);
rows of weight zero become ``0 = 0`` so the QP sizes, and thus the solver objects,
stay the same from cycle to cycle (``update``, never a new ``init``).

Backends:

* ``"daqp"`` (default): the dual active-set solver daqp. It ends only at a point
  that satisfies the KKT conditions to its tolerances, so a warm start (the active
  set of the previous cycle) changes how fast, never what, it answers. Two exact
  transformations come first. Variables without cost that a single equality row
  defines (the torques of a TSID problem) are substituted out, their bounds
  becoming inequality rows on the rest: the TSID reduced form (2.23), derived
  from the problem. daqp needs a positive definite Hessian; where equalities
  remain, the cost gets ``ρ ‖A x − b‖²``, which is zero on the feasible set and so
  leaves the optimum unchanged, while it makes the Hessian definite on the
  directions the equalities fix (the net contact wrench, whose cost is only
  defined through the equations of motion). A problem whose Hessian is still
  singular to daqp's tolerance (a cost that holds some directions only by a
  tiny regularization, which then picks the minimum-norm answer) is solved by
  proxsuite instead, until its structure changes.
* ``"proxsuite"``: proxsuite's dense ProxQP, warm-started from the previous result.
  Its stopping test does not include the duality gap by default, so a warm start
  from an unrelated problem can stop at a non-optimal point; the gap is checked
  here.

Budget: each QP has an iteration limit (``max_iter``; proxsuite also its inner
iterations) and the whole solve a wall-clock ``time_limit``. A QP that is not
solved (infeasible, over its budget, non-finite data) falls back to the damped
least-squares solution of the same problem clipped to the bounds;
:attr:`QPSolver.fallback_count` counts these cycles and :attr:`QPSolver.overrun_count`
those that ran out of budget. Nothing is raised.
"""

from __future__ import annotations

import math
import time

import daqp
import numpy as np
import proxsuite

from .. import kernels
from ..problem import Problem
from .base import SolveInfo, Solver
from .hls import HLSSolver

__all__ = ["BACKENDS", "QPSolver"]

#: the QP libraries a :class:`QPSolver` can use
BACKENDS = ("daqp", "proxsuite")

_dense = proxsuite.proxqp.dense
_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
_MAX_ITER = proxsuite.proxqp.QPSolverOutput.PROXQP_MAX_ITER_REACHED
_WARM = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
# proxsuite treats bounds beyond this as absent; inf itself upsets its scaling.
_BIG = 1e20
_DAQP_OPTIMAL = 1
_DAQP_ITER_LIMIT = -4
_DAQP_TIME_LIMIT = -7
_DAQP_NONCONVEX = -5  # also: a semidefinite Hessian without proximal iterations
_EQUALITY = 5  # daqp's sense flag of an equality row


def _all_finite(lb: np.ndarray, ub: np.ndarray) -> bool:
    # Absent bounds are -inf below and +inf above; min/max also propagate NaN. (A dot
    # product would be cheaper but warns on inf * 0.)
    return math.isfinite(lb.min()) and math.isfinite(ub.max())


class _Overrun(Exception):
    """A level ran out of its iteration or time budget."""


class _Semidefinite(Exception):
    """daqp cannot factor a level's Hessian (only semidefinite to its tolerance)."""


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
        res = qp.results
        status = res.info.status
        if status is _MAX_ITER:
            raise _Overrun(f"iteration limit ({res.info.iter} iterations)")
        if status is not _SOLVED:
            return None, res.info.iter, status.name
        return res.x, res.info.iter, "solved"


class _LevelDAQP:
    """The daqp workspace of one level: bounds, equality rows, inequality rows.

    daqp takes one constraint matrix; its rows here are the equalities (sense
    "equality", lower = upper = b) and then the inequalities, after the ``n``
    simple bounds (which have no row).
    """

    def __init__(self, n: int, n_eq: int, n_in: int, box: bool, settings: dict):
        self.key = (n, n_eq, n_in, box)
        self.n, self.n_eq, self.box = n, n_eq, box
        self.settings = settings
        nb = n if box else 0
        self.nb = nb
        self.M = np.zeros((n_eq + n_in, n))  # constraint rows [A; C]
        self.A = self.M[:n_eq]  # equality rows, written by the caller
        self.b = np.zeros(n_eq)
        self.upper = np.zeros(nb + n_eq + n_in)
        self.lower = np.zeros(nb + n_eq + n_in)
        self.sense = np.zeros(nb + n_eq + n_in, dtype=np.int32)
        self.sense[nb : nb + n_eq] = _EQUALITY
        self.H = np.zeros((n, n))
        self.g = np.zeros(n)
        self.model: daqp.Model | None = None
        #: eliminate variables that only one equality row defines (see _run_eliminated)
        self.eliminate = True
        self._structure: dict | None = None

    def run(self, H, g, C, l, u, lb, ub, deadline: float | None):  # noqa: E741
        n_eq, nb = self.n_eq, self.nb
        A, b = self.A, self.b
        if n_eq and self.eliminate:
            out = self._run_eliminated(H, g, C, l, u, lb, ub, deadline)
            if out is not None:
                return out
        M, upper, lower = self.M, self.upper, self.lower
        # daqp takes ±inf as absent bounds (anything beyond ±1e30 is)
        if C is not None:
            M[n_eq:] = C
            lower[nb + n_eq :] = l
            upper[nb + n_eq :] = u
        if nb:
            lower[:nb] = lb
            upper[:nb] = ub
        if n_eq:
            lower[nb : nb + n_eq] = b
            upper[nb : nb + n_eq] = b
            # + ρ‖A x − b‖²: zero on the feasible set, definite where A fixes x. ρ is
            # scaled to the cost so that neither term swamps the other.
            AtA = np.matmul(A.T, A, out=self.H)
            scale = AtA.trace()  # the ndarray method: no Python-level wrapper
            rho = H.trace() / scale if scale > 0 else 0.0
            AtA *= rho
            self.H += H
            np.matmul(A.T, b, out=self.g)
            self.g *= -rho
            self.g += g
            H, g = self.H, self.g
        if not upper.size:
            # No constraints: the stationary point of the cost. Directions the cost
            # only holds by a tiny regularization are left at zero (the minimum-norm
            # answer the regularization asks for) rather than amplified rounding.
            return np.linalg.lstsq(H, -g, rcond=1e-10)[0], 0, "solved"
        settings = self.settings
        if deadline is not None:
            left = deadline - time.perf_counter()
            if left <= 0:
                raise _Overrun("time limit")
            settings = {**settings, "time_limit": left}
        if self.model is None:
            self.model = daqp.Model()
            self.model.settings = settings
            flag, _ = self.model.setup(H, g, M, upper, lower, self.sense)
            if flag < 0:
                return self._failed(flag, 0, "setup", (H, g, C, l, u, lb, ub, deadline))
        else:
            if deadline is not None:
                self.model.settings = settings
            flag = self.model.update(
                H=H, f=g, A=M if M.shape[0] else None, bupper=upper, blower=lower
            )
            if flag < 0:
                return self._failed(flag, 0, "update", (H, g, C, l, u, lb, ub, deadline))
        x, _, flag, info = self.model.solve()
        iters = int(info["iterations"])
        if flag in (_DAQP_ITER_LIMIT, _DAQP_TIME_LIMIT):
            self.model = None  # start the next cycle from scratch
            raise _Overrun(f"{'iteration' if flag == _DAQP_ITER_LIMIT else 'time'} limit")
        if flag != _DAQP_OPTIMAL:
            return self._failed(flag, iters, "solve", (H, g, C, l, u, lb, ub, deadline))
        return x, iters, "solved"

    def _run_eliminated(self, H, g, C, l, u, lb, ub, deadline):  # noqa: E741
        """Solve with the variables that one equality row defines substituted out.

        A variable ``x_j`` without cost (zero column of ``H``, ``g_j = 0``), absent
        from the inequalities and present in exactly one equality row ``i`` is defined
        by that row: ``x_j = (b_i − Σ_{k≠j} A_ik x_k) / A_ij``. Substituting it drops
        the row and the variable, and turns its bounds into an inequality row on the
        others. The optimum is the same; the QP is smaller. (The torques of a TSID
        problem are such variables: this is its reduced form, 2.23.) Returns None
        when no variable qualifies.
        """
        A, b, n = self.A, self.b, self.n
        st = self._structure
        if st is None:
            st = self._find_structure(H, g, C)
            if st is None:
                return None
        inner = st["inner"]
        holds = kernels.eliminate_defined_variables(
            A,
            b,
            H,
            g,
            st["C0"] if C is None else C,
            st["empty"] if C is None else l,
            st["empty"] if C is None else u,
            lb if self.box else st["empty"],
            ub if self.box else st["empty"],
            st["E"],
            st["rows"],
            st["K"],
            st["keep"],
            inner.A,
            inner.b,
            st["HK"],
            st["gK"],
            st["C2"],
            st["l2"],
            st["u2"],
            st["lbK"],
            st["ubK"],
            st["G"],
            st["h"],
        )
        if not holds:  # the pattern changed: find it again next cycle
            self._structure = None
            return self._run_eliminated(H, g, C, l, u, lb, ub, deadline)
        box = self.box
        xK, iters, status = inner.run(
            st["HK"],
            st["gK"],
            st["C2"],
            st["l2"],
            st["u2"],
            st["lbK"] if box else None,
            st["ubK"] if box else None,
            deadline,
        )
        if xK is None:
            return None, iters, status
        x = np.empty(n)
        x[st["K"]] = xK
        x[st["E"]] = st["h"] + st["G"] @ xK
        return x, iters, status

    def _find_structure(self, H, g, C):
        A, n = self.A, self.n
        nz = A != 0
        candidates = nz.sum(axis=0) == 1
        candidates &= ~(H != 0).any(axis=0)
        candidates &= g == 0
        if C is not None:
            candidates &= ~(C != 0).any(axis=0)
        E = np.flatnonzero(candidates)
        if not E.size:
            # nothing to eliminate in this level's structure: stop looking
            self._structure, self.eliminate = None, False
            return None
        rows, first = np.unique(nz[:, E].argmax(axis=0), return_index=True)
        E = E[first]  # one variable per row
        K = np.setdiff1d(np.arange(n), E, assume_unique=True)
        keep = np.setdiff1d(np.arange(self.n_eq), rows, assume_unique=True)
        n_c = 0 if C is None else C.shape[0]
        inner = _LevelDAQP(len(K), len(keep), n_c + len(E), self.box, self.settings)
        inner.eliminate = False
        nk, ne = len(K), len(E)
        self._structure = st = {
            "E": E,
            "rows": rows,
            "K": K,
            "keep": keep,
            "inner": inner,
            "HK": np.zeros((nk, nk)),
            "gK": np.zeros(nk),
            "C2": np.zeros((n_c + ne, nk)),
            "l2": np.zeros(n_c + ne),
            "u2": np.zeros(n_c + ne),
            "lbK": np.zeros(nk),
            "ubK": np.zeros(nk),
            "G": np.zeros((ne, nk)),
            "h": np.zeros(ne),
            "C0": np.zeros((0, n)),
            "empty": np.zeros(0),
        }
        return st

    def _failed(self, flag: int, iters: int, stage: str, args):
        self.model = None  # start the next cycle from scratch
        if flag == _DAQP_NONCONVEX:
            raise _Semidefinite(f"daqp {stage}: exit flag {flag}")
        return None, iters, f"daqp {stage}: exit flag {flag}"


class QPSolver(Solver):
    """Sequential dense QPs for strict levels, with a budget and a least-squares fallback.

    Args:
        eps_abs: accuracy: proxsuite's absolute primal/dual residual; for daqp the
            primal feasibility tolerance (its answers are exact up to rounding
            otherwise). 1e-6 is plenty for control; tests of exactness pass 1e-12.
        eps_rel: proxsuite relative accuracy.
        max_iter: iteration limit per QP (daqp active-set changes, proxsuite outer
            iterations; proxsuite's inner iterations per outer one are limited to
            the same number).
        eps_primal_inf: proxsuite's primal infeasibility threshold. Its default (1e-4)
            declares feasible but badly scaled QPs infeasible (actuator columns of a
            parallel mechanism are ~20x the base columns), so it is tightened here.
        eps_dual_inf: proxsuite's dual infeasibility threshold.
        fallback: least-squares solver used when a QP fails (default ``HLSSolver()``).
        backend: ``"daqp"`` or ``"proxsuite"`` (see the module docstring).
        time_limit: wall-clock budget of one :meth:`solve` over all its levels (s);
            ``None`` for none (the iteration limit still bounds the work). A control
            loop passes (a share of) its period.

    Raises:
        ValueError: non-positive ``eps_abs``, ``max_iter`` or ``time_limit``, negative
            ``eps_rel``, unknown ``backend``.
    """

    def __init__(
        self,
        eps_abs: float = 1e-6,
        eps_rel: float = 0.0,
        max_iter: int = 1000,
        eps_primal_inf: float = 1e-9,
        eps_dual_inf: float = 1e-9,
        fallback: HLSSolver | None = None,
        backend: str = "daqp",
        time_limit: float | None = None,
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
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        if time_limit is not None and (not np.isfinite(time_limit) or time_limit <= 0):
            raise ValueError(f"time_limit must be positive seconds or None, got {time_limit!r}")
        self.backend = backend
        self.time_limit = None if time_limit is None else float(time_limit)
        self._options = {
            "eps_abs": eps_abs,
            "eps_rel": eps_rel,
            "max_iter": max_iter,
            "eps_primal_inf": eps_primal_inf,
            "eps_dual_inf": eps_dual_inf,
        }
        # structure of the problem daqp could not factor (solved by proxsuite), if any
        self._semidefinite: tuple | None = None
        self._proxsuite: QPSolver | None = None
        if backend == "proxsuite":
            self._settings = {
                "eps_abs": float(eps_abs),
                "eps_rel": float(eps_rel),
                "max_iter": int(max_iter),
                "max_iter_in": int(max_iter),
                "eps_primal_inf": float(eps_primal_inf),
                "eps_dual_inf": float(eps_dual_inf),
                # without the gap a warm start can stop at a feasible, non-optimal point
                "check_duality_gap": True,
                "eps_duality_gap_abs": float(eps_abs),
                "eps_duality_gap_rel": float(eps_rel),
            }
        else:
            self._settings = {
                "primal_tol": float(eps_abs),
                "iter_limit": int(max_iter),
                # No proximal regularization: it would let the warm start pick among
                # near-optimal points where the cost is held only by a tiny ε.
                "eps_prox": 0.0,
                "time_limit": 0.0,  # daqp's "none"; set per solve from time_limit
            }
        self.fallback = fallback if fallback is not None else HLSSolver()
        #: solves that ran out of their iteration or time budget (a subset of fallbacks)
        self.overrun_count = 0
        self._levels: list = []
        self._x = np.zeros(0)

    def _level_qp(self, k: int, n: int, n_eq: int, n_in: int, box: bool):
        key = (n, n_eq, n_in, box)
        cls = _LevelDAQP if self.backend == "daqp" else _LevelQP
        while len(self._levels) <= k:
            self._levels.append(cls(n, n_eq, n_in, box, self._settings))
        if self._levels[k].key != key:
            self._levels[k] = cls(n, n_eq, n_in, box, self._settings)
        return self._levels[k]

    def solve(self, problem: Problem) -> np.ndarray:
        """Solve level by level; on failure or overrun use the clipped least-squares fallback."""
        t0 = time.perf_counter()
        deadline = None if self.time_limit is None else t0 + self.time_limit
        overrun = False
        try:
            x, iters, status = self._solve_any(problem, deadline)
        except _Overrun as err:
            x, iters, status, overrun = None, 0, f"over budget: {err}", True
        except (ValueError, RuntimeError, TypeError, np.linalg.LinAlgError) as err:
            x, iters, status = None, 0, f"error: {err}"
        if x is not None and math.isfinite(x @ x):
            info = self.info
            info.status, info.iterations, info.fallback = "solved", iters, False
            info.levels, info.overrun = len(problem.levels), False
            info.solve_time = time.perf_counter() - t0
            return x
        self.fallback_count += 1
        self.overrun_count += overrun
        # A failed solve leaves a warm start that makes the next solves fail too
        # (proxsuite: spurious infeasibility for tens of cycles): start cold after one.
        self._levels.clear()
        if self._proxsuite is not None:
            self._proxsuite._levels.clear()
        x = self.fallback.solve(problem)
        if problem.lb is not None:
            np.clip(x, problem.lb, problem.ub, out=x)
        self.info = SolveInfo(
            status, iters, True, len(problem.levels), overrun, time.perf_counter() - t0
        )
        return x

    def _solve_any(self, problem: Problem, deadline: float | None):
        key = (problem.n, len(problem.levels), problem.A.shape[0], problem.C.shape[0])
        if self.backend == "daqp" and self._semidefinite != key:
            try:
                return self._solve(problem, deadline)
            except _Semidefinite:
                self._semidefinite = key
                self._levels.clear()
        if self._semidefinite == key:
            if self._proxsuite is None:
                self._proxsuite = QPSolver(backend="proxsuite", **self._options)
            return self._proxsuite._solve(problem, deadline)
        return self._solve(problem, deadline)

    def _solve(self, problem: Problem, deadline: float | None):
        n = problem.n
        box = problem.lb is not None
        p = problem.A.shape[0]
        C = problem.C if problem.C.shape[0] else None
        l_in = problem.l if C is not None else None
        u_in = problem.u if C is not None else None
        daqp_backend = self.backend == "daqp"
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
            H, g = problem.cost(k)
            if daqp_backend:
                x, it, status = lqp.run(H, g, C, l_in, u_in, problem.lb, problem.ub, deadline)
            else:
                if deadline is not None and time.perf_counter() > deadline:
                    raise _Overrun("time limit")
                if box:
                    lb, ub = problem.lb, problem.ub
                    # inf only where a bound is absent; checking costs less than clipping
                    if _all_finite(lb, ub):
                        lqp.lb, lqp.ub = lb, ub
                    else:
                        lqp.lb, lqp.ub = lqp.lb_buf, lqp.ub_buf
                        np.clip(lb, -_BIG, _BIG, out=lqp.lb)
                        np.clip(ub, -_BIG, _BIG, out=lqp.ub)
                x, it, status = lqp.run(H, g, C, l_in, u_in)
            iters += it
            if x is None:
                return None, iters, f"level {k}: {status}"
            frozen += level.m
        if x is None:  # no task levels: only constraints
            return np.zeros(n), 0, "solved"
        return x.copy(), iters, "solved"
