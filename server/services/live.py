"""The live robot: its state for viewers, its targets, tasks, controller and reset."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from sessions import InvalidInput
from wbc.limits import check_position, check_unit_quaternion
from wbc.solvers import SOLVERS

from ..live import LIVE_SCENES, check_controller
from .base import Service


@dataclass(frozen=True)
class ControllerChoice:
    """One scene/solver pair of the live loop and whether it fits the live robot.

    Attributes:
        scene: scene name (``wbc.scenes.SCENES``).
        solver: solver name (``wbc.solvers.SOLVERS``).
        available: whether the pair can drive the live robot.
        reason: why not, when it cannot.
    """

    scene: str
    solver: str
    available: bool
    reason: str | None = None


@dataclass(frozen=True)
class LoopTiming:
    """How the loop kept its deadlines over recent cycles.

    Attributes:
        cycles: cycles timed since the loop started (the next ``since``).
        n: cycles summarized here.
        period_s: the control period (s).
        deadlines_kept: fraction of them that started and finished within their period.
        lateness_p50_us: median start lateness after the deadline (µs): the jitter.
        lateness_p99_us: its 99th percentile (µs).
        compute_median_us: median compute time of a cycle, physics included (µs).
        compute_p99_us: its 99th percentile (µs).
        scheduling: the loop thread's scheduling (``fifo``, ``nice`` or ``default``; see
            :func:`server.loop_process.raise_priority`).
    """

    cycles: int
    n: int
    period_s: float
    deadlines_kept: float
    lateness_p50_us: float
    lateness_p99_us: float
    compute_median_us: float
    compute_p99_us: float
    scheduling: str = "default"


def _of_loop(name: str, doc: str) -> property:
    """A read-only property: the live loop's ``name``, read from whichever loop runs now.

    The studio replaces its loop with the robot, so the service never keeps one.
    """
    return property(lambda self: getattr(self.studio.loop, name), doc=doc)


class LiveService(Service):
    """Read the live loop's latest state and change what it does."""

    # -- what viewers read -------------------------------------------------------------
    @property
    def generation(self) -> int:
        """Changes whenever the live loop is replaced (another robot or root frame)."""
        return self.studio.loop_generation

    robot = _of_loop("robot", "The live robot (:class:`robots.Robot`).")
    root = _of_loop("root", "Root frame of the end-effector tasks (str).")
    root_pose = _of_loop("root_pose", "World pose of the root frame (``pin.SE3``).")
    playing = _of_loop("playing", "Whether a trajectory (reproduction, replay) is executed.")
    scene_name = _of_loop("scene_name", "The live scene (str).")
    solver_name = _of_loop("solver_name", "The live solver (str).")
    torque_mode = _of_loop("torque_mode", "Whether the simulation takes torques (bool).")
    version = _of_loop("version", "Cycle counter of the loop; viewers redraw when it changes.")

    @property
    def frames(self) -> list[str]:
        """The driven end-effector frames."""
        return list(self.studio.loop.frames)

    def state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Latest ``(t, q, v)`` of the live robot (s, configuration, velocity)."""
        return self.studio.loop.state()

    def stats(self):
        """Counters of the loop (:class:`server.live.LoopStats`)."""
        return self.studio.loop.stats()

    def alerts_since_reset(self) -> tuple[int, int]:
        """Divergences and QP fallbacks since the last reset: what the page and scene warn of.

        The loop's counters run from its start; a reset (from the page, the scene or
        the API) acknowledges what happened before it.
        """
        s = self.studio.loop.stats()
        diverged, fallbacks = getattr(self, "_alerts_seen", (0, 0))
        return max(0, s.diverged - diverged), max(0, s.fallbacks - fallbacks)

    def targets(self) -> dict[str, pin.SE3]:
        """End-effector targets (world)."""
        return self.studio.loop.targets()

    def timing(self, since: int = 0) -> LoopTiming:
        """The loop's deadlines and jitter over the cycles numbered ``since`` and later.

        Only the last :data:`server.live.TIMING_WINDOW` cycles are kept.
        """
        loop = self.studio.loop
        raw = loop.timing()
        late, compute = np.asarray(raw["lateness_s"]), np.asarray(raw["compute_s"])
        first = raw["cycles"] - late.size
        late, compute = late[max(since - first, 0) :], compute[max(since - first, 0) :]
        period = 1.0 / loop.rate_hz
        if late.size == 0:
            return LoopTiming(raw["cycles"], 0, period, 1.0, 0.0, 0.0, 0.0, 0.0, raw["scheduling"])
        return LoopTiming(
            cycles=raw["cycles"],
            n=int(late.size),
            period_s=period,
            deadlines_kept=float(np.mean(late + compute <= period)),
            lateness_p50_us=float(np.median(late) * 1e6),
            lateness_p99_us=float(np.percentile(late, 99) * 1e6),
            compute_median_us=float(np.median(compute) * 1e6),
            compute_p99_us=float(np.percentile(compute, 99) * 1e6),
            scheduling=raw["scheduling"],
        )

    def describe_tasks(self) -> list[dict]:
        """Every task of the live scene (name, type, weights, priority, activation)."""
        return self.studio.loop.describe_tasks()

    # -- changes -----------------------------------------------------------------------
    def set_target(self, frame: str, position, wxyz=None, *, from_scene: bool = False) -> pin.SE3:
        """Move an end-effector target (world, m; quaternion w, x, y, z); the robot follows.

        Args:
            frame: a driven frame.
            position: three finite numbers (m) within ``wbc.limits.WORKSPACE_RADIUS``.
            wxyz: orientation, a unit quaternion (``wbc.limits.check_unit_quaternion``);
                the current one when None.
            from_scene: the scene's own gizmo moved it (the gizmo is already there).

        Returns:
            The new target (world).

        Raises:
            InvalidInput: field ``frame``, ``position`` or ``wxyz`` with the reason.
        """
        loop = self.studio.loop
        try:
            p = check_position("position", position)
            w = None if wxyz is None else check_unit_quaternion("wxyz", wxyz)
        except ValueError as exc:
            field, _, reason = str(exc).partition(": ")
            raise InvalidInput(field, reason) from None
        targets = loop.targets()
        if frame not in targets:
            raise InvalidInput("frame", f"{frame!r} is not driven; driven: {list(targets)}")
        if wxyz is None:
            rot = targets[frame].rotation
        else:
            rot = pin.Quaternion(w[0], w[1], w[2], w[3]).toRotationMatrix()
        loop.set_target(frame, pin.SE3(rot, p))
        scene = self._scene()
        if scene is not None and not from_scene:
            scene.target_moved(frame)
        return loop.targets()[frame]

    def set_task(self, name: str, weights=None, activation: float | None = None) -> dict:
        """Change a task's weights and/or activation while the robot runs.

        Raises:
            NotFound: no such task. InvalidInput: field ``weights`` or ``activation``.
        """
        st = self.studio
        task = st.loop.set_task(name, weights, activation)
        st.settings.remember_task(st.robot_name, task)
        return task

    def reset(self) -> None:
        """Put the robot back to its default posture, targets at its hands.

        The warnings of :meth:`alerts_since_reset` start again from zero.
        """
        self.studio.loop.reset()
        s = self.studio.loop.stats()
        self._alerts_seen = (s.diverged, s.fallbacks)
        scene = self._scene()
        if scene is not None:
            scene.targets_reset()

    def set_controller(self, scene: str | None = None, solver: str | None = None) -> None:
        """Switch the live scene and/or solver between two cycles.

        Raises:
            InvalidInput: the combination does not fit the live robot (field ``scene`` or
                ``solver``, with the reason), or the scene cannot be built in the robot's
                state (field ``scene``, e.g. a contact off the floor); nothing changes then.
        """
        st = self.studio
        try:
            st.loop.set_controller(scene, solver)
        except InvalidInput:
            raise
        except ValueError as exc:  # the scene cannot be built in the robot's state
            raise InvalidInput("scene", str(exc)) from None
        st.settings.scene, st.settings.solver = st.loop.scene_name, st.loop.solver_name
        st.settings.save()
        view = self._scene()
        if view is not None:
            view.controller_changed()

    def controller_choices(self) -> list[ControllerChoice]:
        """Every live scene with every solver, and why a pair does not fit the robot."""
        out = []
        robot = self.studio.loop.robot
        for scene in LIVE_SCENES:
            for solver in SOLVERS:
                try:
                    check_controller(robot, scene, solver)
                    out.append(ControllerChoice(scene, solver, True))
                except InvalidInput as exc:
                    out.append(ControllerChoice(scene, solver, False, exc.reason))
        return out
