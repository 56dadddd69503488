"""Scene interface: turns tasks and the robot model into a :class:`~wbc.problem.Problem`.

A scene (thesis 6.2.1, "Scene") owns the task configurations of one controller,
groups them into strict priority levels (equal ``priority`` values share a
level, 0 first) and, every cycle, fills the problem from the current robot model,
task references, weights and activations. Buffers are allocated once in the
constructor; :meth:`Scene.build_problem` only writes into them.

Subclasses choose the decision variables (:meth:`Scene._variables`), the right
hand side of the task rows (:meth:`Scene._task_rhs`, e.g. ``v̇_d − J̇ q̇`` on
acceleration level) and the hard constraints (:meth:`Scene._build_constraints`).
:class:`ContactVelocityScene` is the common part of the velocity scenes with rigid
contacts and bounds (``velocity_qp``, ``actuation_velocity``).
"""

from __future__ import annotations

import weakref
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from ..problem import Level, Problem
from ..robot_model import RobotModel
from ..tasks import Task

__all__ = ["ContactVelocityScene", "Scene", "check_nonnegative", "contact_frame_ids"]


class Scene(ABC):
    """Base of all scenes.

    Args:
        model: the robot model the tasks read from (updated by the caller each cycle).
        tasks: task configurations; names must be unique.
        joint_weights: least-squares joint weights per dof (nv), default ones; 0 locks
            a dof in the ``hls`` solver.

    Raises:
        ValueError: duplicate task names, no tasks, bad joint weights.
        KeyError: a task names an unknown frame or joint.
    """

    #: what the task references mean: ``"velocity"`` or ``"acceleration"``
    level: ClassVar[str] = "velocity"

    def __init__(
        self,
        model: RobotModel,
        tasks: Sequence[Task],
        joint_weights: Sequence[float] | np.ndarray | None = None,
    ):
        if not isinstance(model, RobotModel):
            raise ValueError(f"model must be a RobotModel, got {type(model).__name__}")
        tasks = tuple(tasks)
        if not tasks:
            raise ValueError("tasks must contain at least one task")
        names = set()
        for t in tasks:
            if not isinstance(t, Task):
                raise ValueError(f"tasks must be Task instances, got {type(t).__name__}")
            if t.name in names:
                raise ValueError(f"duplicate task name {t.name!r}")
            names.add(t.name)
        for t in tasks:
            t.bind(model)
        self.model = model
        self.tasks = tasks
        self._by_name = {t.name: t for t in tasks}
        self.nv = model.nv
        self.variables = self._variables()
        self.n = max(s.stop for _, s in self.variables)
        jw = np.ones(self.nv) if joint_weights is None else np.asarray(joint_weights, float)
        if jw.shape != (self.nv,) or not np.isfinite(jw).all() or (jw < 0).any():
            raise ValueError(f"joint_weights must be {self.nv} finite non-negative values")

        levels: list[Level] = []
        self._rows: list[tuple[Task, Level, slice]] = []
        for prio in sorted({t.priority for t in tasks}):
            members = [t for t in tasks if t.priority == prio]
            level = Level.allocate(prio, sum(t.dim for t in members), self.n)
            row, spans = 0, []
            for t in members:
                rows = slice(row, row + t.dim)
                spans.append((t.name, rows))
                self._rows.append((t, level, rows))
                if t.constant_jacobian:
                    t.compute_jacobian(model, level.A[rows, : self.nv])
                row += t.dim
            level.tasks = tuple(spans)
            levels.append(level)
        self.problem = self._make_problem(levels)
        self.problem.variables = self.variables
        self.problem.joint_weights[: self.nv] = jw
        # Row views made once: slicing every cycle costs more than the copies.
        self._views = [
            (t, level.A[rows, : self.nv], level.b[rows], level.w[rows], t.compute_jacobian)
            for t, level, rows in self._rows
        ]
        # When the right-hand side is the reference itself, the first scene that takes a
        # task makes task.reference a view of its rows: controllers then write straight
        # into the problem. Tasks shared with a live scene are copied every cycle.
        plain_rhs = type(self)._task_rhs is Scene._task_rhs
        self._copy_rhs = []
        for t, _, b, _, _ in self._views:
            owner = t.reference_owner() if t.reference_owner is not None else None
            if plain_rhs and owner is None:
                b[:] = t.reference
                t.reference = b
                t.reference_owner = weakref.ref(self)
                self._copy_rhs.append(False)
            else:
                self._copy_rhs.append(True)
        self._weights_seen = [-1] * len(self._views)

    # -- hooks --------------------------------------------------------------------------
    def _variables(self) -> tuple[tuple[str, slice], ...]:
        """Blocks of the decision vector; task Jacobians act on the first ``nv``."""
        return (("qd", slice(0, self.nv)),)

    def _make_problem(self, levels: list[Level]) -> Problem:
        """Allocate the problem (constraint buffers included); called once."""
        return Problem.empty(self.n, levels)

    def _task_rhs(self, task: Task, out: np.ndarray) -> None:
        """Write the right-hand side of a task's rows (default: its reference)."""
        np.copyto(out, task.reference)

    @abstractmethod
    def _build_constraints(self, problem: Problem) -> None:
        """Fill the hard constraints and bounds of this cycle."""

    # -- per cycle ---------------------------------------------------------------------
    def task(self, name: str) -> Task:
        """The task called ``name``.

        Raises:
            KeyError: no such task; the message lists the task names.
        """
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no task {name!r}; tasks: {', '.join(self._by_name)}") from None

    def build_problem(self) -> Problem:
        """Fill the problem from the model's current state and the tasks (once per cycle).

        Call ``model.update(q, qd)`` first. Returns the scene's problem object,
        reused from cycle to cycle.
        """
        model = self.model
        rhs = self._task_rhs
        versions, copy_rhs = self._weights_seen, self._copy_rhs
        for i, (task, A, b, w, jacobian) in enumerate(self._views):
            if not task.constant_jacobian:
                jacobian(model, A)
            if copy_rhs[i]:
                rhs(task, b)
            if versions[i] != task.weights_version:
                task.effective_weights(out=w)
                versions[i] = task.weights_version
        self._build_constraints(self.problem)
        return self.problem

    def task_residuals(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Per task ``J x − b`` of the last built problem (unweighted)."""
        out = {}
        for task, level, rows in self._rows:
            out[task.name] = level.A[rows] @ x - level.b[rows]
        return out

    def describe(self) -> dict:
        """Scene configuration as plain data."""
        return {
            "scene": type(self).__name__,
            "level": self.level,
            "n": self.n,
            "tasks": [t.describe() for t in self.tasks],
        }


def check_nonnegative(field: str, value: float) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming ``field``."""
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"{field} must be non-negative, got {value!r}")
    return float(value)


def contact_frame_ids(model: RobotModel, contacts: Sequence[str]) -> list[int]:
    """Pinocchio frame ids of contact frames.

    Raises:
        KeyError: unknown frame, the message prefixed with ``contacts:``.
    """
    ids = []
    for c in contacts:
        try:
            ids.append(model.frame_index(c))
        except KeyError as err:
            raise KeyError(f"contacts: {err.args[0]}") from None
    return ids


class ContactVelocityScene(Scene):
    """Weighted velocity tasks with rigid world contacts and bounds on the variables.

    Per level ``min Σ_i ‖W_i (J_i q̇ − v_i)‖² + ε‖q̇‖²`` (2.15) subject to
    ``J_c q̇ = 0`` (6 rows per contact frame, world-fixed) and bounds that the
    subclass prepares in :meth:`_init_bounds` and fills in :meth:`_build_bounds`
    (velocity limits, position limits over one control period ``dt`` with gain ``γ``).

    Args:
        model: robot model (update it each cycle before :meth:`build_problem`).
        tasks: tasks; their references are desired task velocities.
        dt: control period (s) used to turn position limits into velocity bounds.
        position_limits: bound q̇ so that ``q + q̇ dt`` stays inside the position limits.
        velocity_limits: bound ``|q̇|`` by the velocity limits.
        limit_gain: fraction γ of the distance to a position limit allowed per period.
        contacts: frames held fixed in the world (rigid contacts, ``J_c q̇ = 0``).
        regularization: ε of the ``ε‖q̇‖²`` term on every level.
        joint_weights: least-squares weights per dof (used by the fallback solver).

    Raises:
        ValueError: non-positive ``dt``, ``limit_gain`` outside (0, 1], negative
            ``regularization``.
        KeyError: unknown contact frame or task frame/joint.
    """

    level: ClassVar[str] = "velocity"

    def __init__(
        self,
        model: RobotModel,
        tasks: Sequence[Task],
        dt: float = 0.002,
        position_limits: bool = True,
        velocity_limits: bool = True,
        limit_gain: float = 0.5,
        contacts: Sequence[str] = (),
        regularization: float = 1e-12,
        joint_weights=None,
    ):
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        if not 0.0 < limit_gain <= 1.0:
            raise ValueError(f"limit_gain must be in (0, 1], got {limit_gain!r}")
        self._reg = check_nonnegative("regularization", regularization)
        self.dt = float(dt)
        self.position_limits = bool(position_limits)
        self.velocity_limits = bool(velocity_limits)
        self.limit_gain = float(limit_gain)
        self.contacts = tuple(contacts)
        self._contact_ids = contact_frame_ids(model, self.contacts)
        self._init_bounds(model)
        super().__init__(model, tasks, joint_weights)

    @abstractmethod
    def _init_bounds(self, model: RobotModel) -> None:
        """Prepare what :meth:`_build_bounds` needs (limits, gains); called once."""

    def _make_problem(self, levels: list[Level]) -> Problem:
        p = Problem.empty(self.n, levels, bounds=True)
        p.A = np.zeros((6 * len(self._contact_ids), self.n))
        p.b = np.zeros(6 * len(self._contact_ids))
        p.regularization[:] = self._reg
        return p

    def _build_constraints(self, problem: Problem) -> None:
        model = self.model
        for i, fid in enumerate(self._contact_ids):
            model.relative_jacobian_by_id(0, fid, 0, problem.A[6 * i : 6 * i + 6, : self.nv])
        self._build_bounds(problem)

    @abstractmethod
    def _build_bounds(self, problem: Problem) -> None:
        """Fill ``problem.lb``, ``problem.ub`` of this cycle."""
