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

    @property
    def m(self) -> int:
        """Number of rows."""
        return self.A.shape[0]

    def weighted(self) -> np.ndarray:
        """``W A`` (m×n), written into a buffer owned by the level."""
        if self._Aw is None or self._Aw.shape != self.A.shape:
            self._Aw = np.empty_like(self.A)
        return np.multiply(self.A, self.w[:, None], out=self._Aw)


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
        while len(self._H) < len(self.levels):
            self._H.append(np.empty((self.n, self.n)))
            self._g.append(np.empty(self.n))
        level = self.levels[k]
        H, g = self._H[k], self._g[k]
        Aw = level.weighted()
        np.matmul(Aw.T, Aw, out=H)
        H.flat[:: self.n + 1] += self.regularization
        np.matmul(Aw.T, level.w * level.b, out=g)
        np.negative(g, out=g)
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
