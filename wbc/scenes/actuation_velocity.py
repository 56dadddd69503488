"""``actuation_velocity`` scene: velocity-level WBC in actuation space (thesis 6.1, 6.2).

Per level, ``min Σ_i ‖W_i (J_u,i ũ̇ − v_d,i)‖² + ε‖ũ̇‖²`` over the actuation
velocities ``ũ̇ = (v_b, u̇)`` subject to

* rigid contacts ``J_cu ũ̇ = 0`` (6 rows per contact frame, world-fixed),
* actuator velocity limits ``u̇_m ≤ u̇ ≤ u̇_M`` (6.1),
* actuator position limits as velocity bounds for one control period ``dt``,
  ``γ (u_m − u)/dt ≤ u̇ ≤ γ (u_M − u)/dt``.

``u`` is the model's (measured) actuator position unless the integrated position
command is given with :meth:`ActuationVelocityScene.set_command_positions`: with a
servo in the loop the measurement lags and sags behind the command, and a bound
relative to it can push the command outside the box, or, once the measurement
sits beyond a limit, leave no feasible ``ũ̇`` at all with the contact equalities.
Relative to the command, ``ũ̇ = 0`` is always feasible and every command
``u + u̇ dt`` stays inside the box.

All Jacobians come from an :class:`~wbc.actuation.ActuationModel`
(``J_u = J G G_u⁻¹``), so box constraints act on the real actuators of the parallel
mechanisms rather than on a serial abstraction. Solve with the library's ``qp``
solver (``hls`` ignores the boxes).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..actuation.model import ActuationModel
from ..problem import Problem
from ..tasks import Task
from .base import ContactVelocityScene

__all__ = ["ActuationVelocityScene"]


class ActuationVelocityScene(ContactVelocityScene):
    """Weighted tasks over ``ũ̇``; contacts and actuator boxes as constraints (6.1).

    Args (all but ``model`` and ``tasks`` by keyword):
        model: actuation-space robot model (update it each cycle first).
        tasks: tasks; their references are desired task velocities.
        dt: control period (s) turning position limits into velocity bounds.
        position_limits: bound ``u̇`` so that ``u + u̇ dt`` stays inside the stroke.
        velocity_limits: bound ``|u̇|`` by the actuators' velocity limits.
        limit_gain: fraction γ of the distance to a position limit allowed per period.
        contacts: frames held fixed in the world (``J_cu ũ̇ = 0``).
        regularization: ε of the ``ε‖ũ̇‖²`` term on every level.
        joint_weights: least-squares weights per actuation dof (fallback solver).
        limit_margin: distance (m or rad, scalar or per actuator) the position bounds keep
            from the stroke ends: room for the servo's tracking error when the bounds
            refer to the command (:meth:`set_command_positions`).
        velocity_margin: amount (m/s or rad/s, scalar or per actuator) the commanded
            velocity box stays below the actuators' limits: room for the servo's
            overshoot of the commanded velocity.
        acceleration_limit: largest change of the commanded ``u̇`` per second (m/s² or
            rad/s², scalar or per actuator), relative to the previous command given with
            :meth:`set_command_velocities`; ``None`` for no limit. A servo tracks a
            velocity step only with overshoot; a bounded rate keeps it on the command.

    Raises:
        ValueError: ``model`` is not an ActuationModel, non-positive ``dt``,
            ``limit_gain`` outside (0, 1], negative ``regularization``, ``limit_margin``
            negative or not below half a stroke, ``velocity_margin`` negative or not below
            the velocity limits, non-positive ``acceleration_limit``.
        KeyError: unknown contact frame or task frame/joint.
    """

    def __init__(
        self,
        model: ActuationModel,
        tasks: Sequence[Task],
        *,
        regularization: float = 1e-9,
        limit_margin=0.0,
        velocity_margin=0.0,
        acceleration_limit=None,
        **options,
    ):
        if not isinstance(model, ActuationModel):
            raise ValueError(f"model must be an ActuationModel, got {type(model).__name__}")
        self._margins = (limit_margin, velocity_margin, acceleration_limit)
        super().__init__(model, tasks, regularization=regularization, **options)

    def _init_bounds(self, model: ActuationModel) -> None:
        limit_margin, velocity_margin, acceleration_limit = self._margins
        robot = model.robot
        self._act = model.n_base + np.arange(len(robot.actuated_joints))
        lo, hi = robot.position_limits
        margin = np.broadcast_to(np.asarray(limit_margin, dtype=float), lo.shape)
        if not np.isfinite(margin).all() or np.any(margin < 0) or np.any(2 * margin >= hi - lo):
            raise ValueError(
                f"limit_margin must be non-negative and below half the stroke, got {limit_margin!r}"
            )
        self._umin, self._umax = lo + margin, hi - margin
        vmargin = np.broadcast_to(np.asarray(velocity_margin, dtype=float), lo.shape)
        if (
            not np.isfinite(vmargin).all()
            or np.any(vmargin < 0)
            or np.any(vmargin >= robot.velocity_limit)
        ):
            raise ValueError(
                f"velocity_margin must be non-negative and below the velocity "
                f"limits, got {velocity_margin!r}"
            )
        self._vmax = robot.velocity_limit - vmargin
        if acceleration_limit is None:
            self._amax = None
        else:
            amax = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), lo.shape)
            if not np.isfinite(amax).all() or np.any(amax <= 0):
                raise ValueError(f"acceleration_limit must be positive, got {acceleration_limit!r}")
            self._amax = amax.copy()
        self._previous = np.zeros(len(lo))
        self._scratch = np.empty(len(self._act))
        self._command: np.ndarray | None = None

    def set_command_positions(self, u: np.ndarray | None) -> None:
        """Refer the position bounds to the commanded actuator positions ``u`` (m or rad).

        Args:
            u: the position command of the actuator servos (size ``N_p``), or ``None`` to
                use the model's actuator positions again.

        Raises:
            ValueError: wrong size or non-finite values, naming ``u``.
        """
        if u is None:
            self._command = None
            return
        u = np.asarray(u, dtype=float)
        if u.shape != (len(self._act),) or not np.isfinite(u).all():
            raise ValueError(
                f"u must be a finite vector of size {len(self._act)}, got shape {u.shape}"
            )
        self._command = u.copy()

    def set_command_velocities(self, ud: np.ndarray) -> None:
        """Previous commanded actuator velocities ``u̇`` (the reference of ``acceleration_limit``).

        Raises:
            ValueError: wrong size or non-finite values, naming ``ud``.
        """
        ud = np.asarray(ud, dtype=float)
        if ud.shape != self._previous.shape or not np.isfinite(ud).all():
            raise ValueError(
                f"ud must be a finite vector of size {len(self._previous)}, got shape {ud.shape}"
            )
        self._previous[:] = ud

    def _variables(self) -> tuple[tuple[str, slice], ...]:
        return (("ud", slice(0, self.nv)),)

    def _build_bounds(self, problem: Problem) -> None:
        model = self.model
        lb, ub, act = problem.lb, problem.ub, self._act
        if self.velocity_limits:
            lb[act] = -self._vmax
            ub[act] = self._vmax
        else:
            lb[act] = -np.inf
            ub[act] = np.inf
        if self.position_limits:
            u = model.actuator_positions if self._command is None else self._command
            k = self.limit_gain / self.dt
            s = self._scratch
            np.subtract(self._umin, u, out=s)
            s *= k
            lb[act] = np.maximum(lb[act], s)
            np.subtract(self._umax, u, out=s)
            s *= k
            ub[act] = np.minimum(ub[act], s)
            # Outside a limit the interval may be empty: return at the velocity bound.
            np.maximum(ub, lb, out=ub)
        if self._amax is not None:
            step = self._amax * self.dt
            lb[act] = np.clip(self._previous - step, lb[act], ub[act])
            ub[act] = np.clip(self._previous + step, lb[act], ub[act])

    def describe(self) -> dict:
        """Scene configuration as plain data."""
        d = super().describe()
        d.update(
            dt=self.dt,
            contacts=list(self.contacts),
            robot=self.model.robot.name,
            hybrid=self.model.hybrid,
        )
        return d
