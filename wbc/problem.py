"""The optimization problem a scene builds and a solver solves.

A :class:`Problem` is a (hierarchical) least-squares QP over a decision vector
``x`` of size ``n`` (joint velocities q̇ for velocity scenes):

* ``levels``: strict priority levels, highest first. Level ``k`` asks for
  ``A_k x = b_k`` in the weighted least-squares sense ``min ‖W_k (A_k x − b_k)‖²``
  with ``W_k = diag(w_k)`` (soft priorities, 2.7/2.15); lower levels act only in
  what higher levels leave free (2.6, 2.13–2.14).
* hard constraints (QP solvers only): equalities ``A x = b`` (rigid contacts),
  inequalities ``l ≤ C x ≤ u`` and bounds ``lb ≤ x ≤ ub``.
* ``regularization``: ``ε`` in ``+ ε‖x‖²`` on every level, so the QP of a level
  has a unique solution; ``joint_weights``: how freely each variable is used by
  the least-squares solver (0 locks it).

Level ``k`` as a QP ``min ½ xᵀ H x + gᵀ x`` has ``H = A_kᵀ W_k² A_k + diag(ε)``
and ``g = −A_kᵀ W_k² b_k`` (:meth:`Problem.cost`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import kernels

__all__ = ["Level", "Problem"]


@dataclass(eq=False)
class Level:
    """One strict priority level: weighted equality tasks stacked row-wise.

    Attributes:
        priority: the tasks' priority value (0 highest).
        A: task Jacobians stacked (m×n).
        b: desired task values stacked (m).
        w: row weights ``activation · weights`` (m, non-negative).
        tasks: ``(task name, row slice)`` of each task in this level.
    """

    priority: int
    A: np.ndarray
    b: np.ndarray
    w: np.ndarray
    tasks: tuple[tuple[str, slice], ...] = ()
    _Aw: np.ndarray | None = field(default=None, repr=False)
    _wcol: np.ndarray | None = field(default=None, repr=False)

    _Ab: np.ndarray | None = field(default=None, repr=False)
    _Abw: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def allocate(cls, priority: int, m: int, n: int) -> Level:
        """A zero level whose ``A`` and ``b`` share one ``m×(n+1)`` buffer ``[A | b]``.

        The QP cost then comes from a single product (see :meth:`Problem.cost`).
        """
        Ab = np.zeros((m, n + 1))
        level = cls(priority, Ab[:, :n], Ab[:, n], np.zeros(m))
        level._Ab = Ab
        return level

    @property
    def m(self) -> int:
        """Number of rows."""
        return self.A.shape[0]

    def weighted(self) -> np.ndarray:
        """``W A`` (m×n), written into a buffer owned by the level."""
        if self._Aw is None or self._Aw.shape != self.A.shape or self._wcol.base is not self.w:
            self._Aw = np.empty_like(self.A)
            self._wcol = self.w[:, None]
        return np.multiply(self.A, self._wcol, out=self._Aw)


@dataclass(eq=False)
class Problem:
    """A hierarchical least-squares QP (see the module docstring).

    Attributes:
        n: number of decision variables.
        levels: strict levels, highest priority first.
        A, b: hard equality constraints ``A x = b`` (p×n, p); p may be 0.
        C, l, u: hard inequality constraints ``l ≤ C x ≤ u`` (r×n); r may be 0.
        lb, ub: bounds on ``x`` (n each) or ``None`` for none.
        regularization: ``ε`` per variable (n).
        joint_weights: least-squares joint weights (n, non-negative).
        variables: ``(name, slice)`` blocks of ``x`` (``("qd", slice(0, nv))``).
    """

    n: int
    levels: list[Level]
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741 - proxsuite's name
    u: np.ndarray
    lb: np.ndarray | None
    ub: np.ndarray | None
    regularization: np.ndarray
    joint_weights: np.ndarray
    variables: tuple[tuple[str, slice], ...] = ()
    _H: list[np.ndarray] = field(default_factory=list, repr=False)
    _g: list[np.ndarray] = field(default_factory=list, repr=False)
    _wb: list[np.ndarray] = field(default_factory=list, repr=False)
    _diag: list[np.ndarray] = field(default_factory=list, repr=False)

    @classmethod
    def empty(cls, n: int, levels: list[Level], bounds: bool = False) -> Problem:
        """A problem without hard constraints (bounds ±inf when ``bounds``)."""
        return cls(
            n=n,
            levels=levels,
            A=np.zeros((0, n)),
            b=np.zeros(0),
            C=np.zeros((0, n)),
            l=np.zeros(0),
            u=np.zeros(0),
            lb=np.full(n, -np.inf) if bounds else None,
            ub=np.full(n, np.inf) if bounds else None,
            regularization=np.zeros(n),
            joint_weights=np.ones(n),
            variables=(("x", slice(0, n)),),
        )

    def cost(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(H, g)`` of level ``k`` as a QP (buffers owned by the problem)."""
        level = self.levels[k]
        if level._Ab is not None and level.A.base is level._Ab and level.b.base is level._Ab:
            return self._stacked_cost(k, level)
        while len(self._H) <= k:
            self._H.append(None)
            self._g.append(None)
            self._diag.append(None)
            self._wb.append(None)
        if self._H[k] is None or self._H[k].shape[0] != self.n:
            H = np.empty((self.n, self.n))
            self._H[k] = H
            self._diag[k] = H.reshape(-1)[:: self.n + 1]  # a view of H's diagonal
            self._g[k] = np.empty(self.n)
            self._wb[k] = np.empty(level.m)
        H, g, wb, diag = self._H[k], self._g[k], self._wb[k], self._diag[k]
        Aw = level.weighted()
        np.matmul(Aw.T, Aw, out=H)
        np.add(diag, self.regularization, out=diag)
        np.multiply(level.w, level.b, out=wb)
        np.negative(wb, out=wb)
        np.matmul(Aw.T, wb, out=g)
        return H, g

    def _stacked_cost(self, k: int, level: Level) -> tuple[np.ndarray, np.ndarray]:
        # [A | b]ᵀ W² [A | b] = [[AᵀW²A, AᵀW²b], [., .]]: H and −g from one product.
        while len(self._H) <= k:
            self._H.append(None)
            self._g.append(None)
            self._diag.append(None)
            self._wb.append(None)
        if (
            self._H[k] is None
            or self._H[k].shape[0] != self.n
            or level._Abw is None
            or level._Abw.shape != level._Ab.shape
        ):
            self._H[k] = np.empty((self.n, self.n))
            self._g[k] = np.empty(self.n)
            level._Abw = np.empty_like(level._Ab)
        H, g = self._H[k], self._g[k]
        kernels.stacked_cost(level._Ab, level.w, level._Abw, self.regularization, H, g)
        return H, g

    @property
    def H(self) -> np.ndarray:
        """Hessian of the first (highest-priority) level's QP (a copy)."""
        return self.cost(0)[0].copy() if self.levels else np.zeros((self.n, self.n))

    @property
    def g(self) -> np.ndarray:
        """Gradient of the first level's QP (a copy)."""
        return self.cost(0)[1].copy() if self.levels else np.zeros(self.n)

    def residuals(self, x: np.ndarray) -> list[np.ndarray]:
        """Unweighted task residuals ``A_k x − b_k`` of every level."""
        return [lvl.A @ x - lvl.b for lvl in self.levels]

    def to_dict(self) -> dict:
        """Plain-data view for the studio: levels, cost of each level, constraints."""
        blocks = [[k, s.start, s.stop] for k, s in self.variables]
        out = {"n": self.n, "levels": [], "variables": blocks}
        for k, lvl in enumerate(self.levels):
            H, g = self.cost(k)
            out["levels"].append(
                {
                    "priority": lvl.priority,
                    "tasks": [[name, s.start, s.stop] for name, s in lvl.tasks],
                    "A": lvl.A.tolist(),
                    "b": lvl.b.tolist(),
                    "w": lvl.w.tolist(),
                    "H": H.tolist(),
                    "g": g.tolist(),
                }
            )
        out.update(
            A_eq=self.A.tolist(),
            b_eq=self.b.tolist(),
            C=self.C.tolist(),
            l=self.l.tolist(),
            u=self.u.tolist(),
            lb=None if self.lb is None else self.lb.tolist(),
            ub=None if self.ub is None else self.ub.tolist(),
        )
        return out
