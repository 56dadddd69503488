"""The live control loop: the robot in simulation under the WBC, at a fixed rate on a thread.

The loop is :class:`wbc.loop.ControlLoop` on the ``velocity_qp`` scene with the
proxsuite solver by default; :meth:`LiveLoop.set_controller` switches, between two
cycles, to any scene of :data:`LIVE_SCENES` that fits the robot and either solver
(torque-level scenes run :class:`wbc.torque_loop.TorqueLoop`, the simulation in
torque mode). The tasks are: one Cartesian task per driven end effector (``<root>~<frame>``, the
root a fixed frame: ``world`` or the session's first task frame such as ``base``),
one relative task per pair of driven frames (``<a>~<b>``, weight 0 while
teaching) and a low-weight posture task. While teaching, the gizmos set the
targets of the root tasks (given in world, converted into the root frame) and the
hands follow. A reproduction plays a
trajectory: targets of every task it covers, and per-variable weights from the
learned priorities (the soft priorities of 4.10 used as task weights, ch. 4).
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robots import Robot
from sessions import InvalidInput, NotFound
from wbc.bindings import CartesianBinding, JointBinding, PotentialFieldBinding
from wbc.controllers import (
    CartesianAccelerationController,
    CartesianPositionController,
    JointAccelerationController,
    JointPositionController,
    RadialPotentialField,
)
from wbc.loop import ControlLoop
from wbc.robot_model import RobotModel
from wbc.scenes import SCENES
from wbc.sim import Simulation, SimulationDiverged
from wbc.solvers import SOLVERS
from wbc.tasks import CartesianTask, JointTask
from wbc.torque_loop import TorqueLoop

TASK_GAIN = 4.0  # 1/s
MAX_TWIST = [0.5, 0.5, 0.5, 1.5, 1.5, 1.5]  # m/s, rad/s
POSTURE_WEIGHT = 1e-3
AVOID_WEIGHT = 10.0  # base weight of an end effector's obstacle task, scaled by 5.3
AVOID_DISTANCE = 0.15  # influence distance d0 of the obstacle field (m)
AVOID_GAIN = 1.0  # m/s
PARKED = np.array([0.0, 0.0, -100.0])  # where the obstacle waits when removed (m, world)


DEFAULT_CONTROLLER = ("velocity_qp", "qp")
#: the default of a floating base: torque-level TSID with the feet as contacts keeps it up
FLOATING_BASE_CONTROLLER = ("acceleration_tsid", "qp")
#: a floating base has fallen when its height drops below this fraction of the start's
FALL_HEIGHT_FRACTION = 0.6


def default_controller(robot: Robot) -> tuple[str, str]:
    """Scene and solver the live loop starts with for ``robot``.

    A robot whose spec names a default controller (``default_controller``: scene and
    solver) gets it; otherwise floating bases get :data:`FLOATING_BASE_CONTROLLER`
    (velocity scenes hold the joints on their servos and the unactuated base falls)
    and fixed bases :data:`DEFAULT_CONTROLLER`.
    """
    named = getattr(robot, "default_controller", None)
    if named:
        scene, solver = named
        return str(scene), str(solver)
    return FLOATING_BASE_CONTROLLER if robot.floating_base else DEFAULT_CONTROLLER


MAX_ACCEL = [5.0, 5.0, 5.0, 15.0, 15.0, 15.0]  # m/s², rad/s² (torque-level scenes)
FIELD_DAMPING = 8.0  # 1/s: a torque-level field tracks its repulsive velocity with this gain
#: scenes of the live loop; the actuation scenes need a series-parallel hybrid robot
LIVE_SCENES = ("velocity", "velocity_qp", "acceleration", "acceleration_tsid")
#: scenes whose inequalities (limits, friction, torques) only the QP enforces
_NEEDS_QP = {
    "velocity_qp": "joint position and velocity limits",
    "acceleration_tsid": "friction cones and torque limits",
}


def check_controller(robot: Robot, scene: str, solver: str) -> None:
    """Check that a scene and a solver can drive ``robot`` in the live loop.

    Raises:
        InvalidInput: field ``scene`` or ``solver``, with the reason.
    """
    if scene not in LIVE_SCENES:
        extra = " (actuation scenes need a series-parallel hybrid robot)" if scene in SCENES else ""
        raise InvalidInput(
            "scene", f"{scene!r} is not a live scene{extra}; live scenes: {', '.join(LIVE_SCENES)}"
        )
    if solver not in SOLVERS:
        raise InvalidInput("solver", f"unknown solver {solver!r}; solvers: {', '.join(SOLVERS)}")
    if solver != "qp" and scene in _NEEDS_QP:
        raise InvalidInput(
            "solver",
            f"{solver!r} ignores the inequalities of {scene!r} ({_NEEDS_QP[scene]}); use 'qp'",
        )
    if scene == "acceleration" and robot.floating_base:
        raise InvalidInput(
            "scene",
            f"'acceleration' gives no torques for the floating base of "
            f"{robot.name!r}; use 'acceleration_tsid' (contacts)",
        )


class AccelerationFieldBinding(PotentialFieldBinding):
    """A potential field on acceleration level: the repulsive velocity of 5.1–5.2 tracked.

    The field gives a task velocity ``v_f``; the task acceleration is
    ``K_d (v_f − v)`` with ``v`` the tip's velocity (root axes), so the hand moves
    away as on velocity level, at the rate ``K_d`` (:data:`FIELD_DAMPING`, 1/s).
    """

    def _compute(self, model: RobotModel, level: str) -> np.ndarray:
        u = super()._compute(model, "velocity").copy()
        if level == "velocity":
            return u
        rid, tid, _ = self.task._ids
        twist = self._rot.apply(model, model._relative_jacobian(rid, tid, rid) @ model.qd)
        u[:3] = FIELD_DAMPING * (u[:3] - twist[:3])
        u[3:] = 0.0
        return u


@dataclass(frozen=True)
class LoopStats:
    """Counters of the live loop.

    Attributes:
        rate_hz: nominal control rate (Hz).
        measured_hz: cycles in the last second of wall time.
        cycles: cycles run since start.
        missed_deadlines: cycles that started more than one period late.
        last_cycle_us: compute time of the last cycle, physics included (µs).
        sim_time: simulated time (s).
        diverged: simulation divergences caught (state restored each time).
        fallbacks: QP solves that fell back to damped least squares.
        fallen: a floating base dropped below :data:`FALL_HEIGHT_FRACTION` of its start
            height (cleared by :meth:`LiveLoop.reset`).
        base_height: height of a floating base (m; 0 for fixed bases).
    """

    rate_hz: float
    measured_hz: float
    cycles: int
    missed_deadlines: int
    last_cycle_us: float
    sim_time: float
    diverged: int
    fallbacks: int
    fallen: bool = False
    base_height: float = 0.0


_NO_TWIST = np.zeros(6)


class _PoseSamples:
    """Poses of one task over time, interpolated on SE(3) with the segment twists.

    Args:
        times: sample times (s), increasing, shape (n,).
        poses: n poses ``root_M_tip``.
    """

    def __init__(self, times: np.ndarray, poses: list[pin.SE3]):
        self.p = np.array([m.translation for m in poses])
        self.R = np.array([m.rotation for m in poses])
        dt = np.diff(times)[:, None]
        # log of R_k⁻¹ R_{k+1} (tip axes) and the segment's twist in root axes (m/s, rad/s)
        self.log = np.array(
            [pin.log3(a.T @ b) for a, b in zip(self.R[:-1], self.R[1:], strict=True)]
        )
        self.twist = np.hstack(
            [np.diff(self.p, axis=0) / dt, np.einsum("kij,kj->ki", self.R[:-1], self.log) / dt]
        )

    def at(self, k: int, s: float) -> tuple[pin.SE3, np.ndarray]:
        """Pose at fraction ``s`` of segment ``k`` and the segment's twist."""
        p = (1.0 - s) * self.p[k] + s * self.p[k + 1]
        R = self.R[k] @ pin.exp3(s * self.log[k])
        return pin.SE3(R, p), self.twist[k]


def pair_name(root: str, tip: str) -> str:
    """Task name of the virtual chain ``root → tip``."""
    return f"{root}~{tip}"


class LiveLoop:
    """The robot simulation under the WBC, stepped at ``rate_hz`` on a thread.

    Args:
        robot: the catalog robot.
        frames: end-effector task frames the gizmos drive.
        rate_hz: control rate (Hz); it must divide the 1 kHz physics rate.
        root: root frame of the end-effector tasks; it must not move with the joints.
    """

    def __init__(
        self, robot: Robot, frames: list[str], rate_hz: float = 250.0, root: str = "world"
    ):
        if not np.isfinite(rate_hz) or not 1.0 <= rate_hz <= 1000.0:
            raise ValueError(f"rate_hz must be in [1, 1000], got {rate_hz}")
        self.robot = robot
        self.frames = list(frames)
        self.rate_hz = float(rate_hz)
        self.sim = Simulation(robot)
        self.model = RobotModel(robot)
        self.model.update(self.sim.q, self.sim.v)
        self.root = root
        if root != "world" and np.abs(self.model.frame_jacobian(root)).max() > 0.0:
            raise ValueError(f"root frame {root!r} moves with the joints")
        self._world_M_root = self.model.relative_pose("world", root).copy()
        self.world_tasks = {f: pair_name(root, f) for f in self.frames}
        self.tasks: dict[str, CartesianTask] = {}
        for f in self.frames:
            self.tasks[self.world_tasks[f]] = CartesianTask(self.world_tasks[f], root, f)
        for a, b in itertools.combinations(self.frames, 2):
            self.tasks[pair_name(a, b)] = CartesianTask(pair_name(a, b), a, b, weights=0.0)
        # One radial potential field per end effector (2.19, 5.1–5.3) around the obstacle.
        self.avoid_tasks = {
            f: CartesianTask(pair_name("avoid", f), root, f, weights=[AVOID_WEIGHT] * 3 + [0] * 3)
            for f in self.frames
        }
        posture = JointTask("posture", robot.actuated_joints, weights=POSTURE_WEIGHT)
        self.posture = posture
        self._teach_weights = {n: t.weights.copy() for n, t in self.tasks.items()}
        self._obstacle = PARKED.copy()
        self._avoid: dict[str, PotentialFieldBinding] = {}
        self.scene_name, self.solver_name = default_controller(robot)
        self._fallbacks_before = 0
        self.control = self._build_control(self.scene_name, self.solver_name, targets=None)
        self._start_height = float(self.sim.q[2]) if robot.floating_base else 0.0
        self._fallen_at: float | None = None
        self.period = self.control.dt
        self._lock = threading.Lock()
        self._trajectory = None
        self._state = (self.sim.time, self.sim.q, self.sim.v)
        self._poses = self._frame_poses()
        self._hooks: list[Callable[[float, np.ndarray, np.ndarray], None]] = []
        self._missed = 0
        self._diverged = 0
        self._last_us = 0.0
        self._window: list[float] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.version = 0  # increases every cycle; viewers redraw when it changes

    @property
    def root_pose(self) -> pin.SE3:
        """World pose of the root frame of the end-effector tasks."""
        return self._world_M_root.copy()

    @property
    def controller_name(self) -> str:
        """Scene and solver of the loop."""
        return f"{type(self.control.scene).__name__} + {type(self.control.solver).__name__}"

    @property
    def torque_mode(self) -> bool:
        """Whether the scene is on acceleration level (the simulation takes torques)."""
        return isinstance(self.control, TorqueLoop)

    # -- scene and solver --------------------------------------------------------------
    def _build_control(
        self, scene_name: str, solver_name: str, targets: dict[str, pin.SE3] | None
    ) -> ControlLoop | TorqueLoop:
        # One scene over the loop's tasks, bindings with the level's controllers, the
        # targets (root_M_tip per bound task) carried over, and the loop that applies
        # the level: joint references (velocity) or torques (acceleration).
        check_controller(self.robot, scene_name, solver_name)
        tasks = [*self.tasks.values(), *self.avoid_tasks.values(), self.posture]
        cls = SCENES[scene_name]
        dt = 1.0 / self.rate_hz
        if scene_name == "velocity_qp":
            scene = cls(self.model, tasks, dt=dt)
        elif scene_name == "acceleration_tsid":
            scene = cls(self.model, tasks, contacts=list(self.robot.contact_frames))
        else:
            scene = cls(self.model, tasks)
        level = scene.level
        bindings: list = []
        for name, t in self.tasks.items():
            if level == "velocity":
                ctrl = CartesianPositionController(kp=TASK_GAIN, max_output=MAX_TWIST)
            else:  # the same bandwidth, critically damped: kp = TASK_GAIN², kd = 2 TASK_GAIN
                ctrl = CartesianAccelerationController(kp=TASK_GAIN**2, max_output=MAX_ACCEL)
            target = None if targets is None else targets.get(name)
            bindings.append(CartesianBinding(t, ctrl, self.model, target=target))
        centre = self._world_M_root.actInv(self._obstacle)
        field_cls = PotentialFieldBinding if level == "velocity" else AccelerationFieldBinding
        self._avoid = {}
        for f, t in self.avoid_tasks.items():
            # The field binding takes its base weights from the task, which the last
            # scene's field left scaled by 5.3: start again from the configured ones.
            t.weights = [AVOID_WEIGHT] * 3 + [0] * 3
            field = RadialPotentialField(
                kp=AVOID_GAIN, influence_distance=AVOID_DISTANCE, max_output=0.5
            )
            self._avoid[f] = field_cls(t, field, self.model, center=centre)
            bindings.append(self._avoid[f])
        n = len(self.robot.actuated_joints)
        posture_ctrl = (
            JointPositionController(n, kp=1.0)
            if level == "velocity"
            else JointAccelerationController(n, kp=1.0)
        )
        bindings.append(
            JointBinding(
                self.posture, posture_ctrl, self.model, target=self.robot.q0[self.robot.actuated_q]
            )
        )
        solver = SOLVERS[solver_name]()
        if level == "velocity":
            return ControlLoop(self.sim, scene, solver, bindings, rate=self.rate_hz)
        return TorqueLoop(self.sim, scene, solver, bindings, rate=self.rate_hz)

    def set_controller(self, scene: str | None = None, solver: str | None = None) -> None:
        """Switch the scene and/or solver between two cycles; targets and tasks carry over.

        Torque-level scenes (``acceleration``, ``acceleration_tsid``) drive the simulation
        in torque mode (:class:`wbc.torque_loop.TorqueLoop`); velocity scenes through
        the joint servos. A running trajectory goes on in a new velocity scene and
        ends (the hands hold where they are) in a torque-level one.

        Raises:
            InvalidInput: field ``scene`` or ``solver``, naming why the combination does
                not fit this robot (nothing changes then).
        """
        scene = self.scene_name if scene is None else scene
        solver = self.solver_name if solver is None else solver
        check_controller(self.robot, scene, solver)
        torque = SCENES[scene].level != "velocity"
        with self._lock:  # the cycle holds this lock: the switch falls between two cycles
            if torque and self._trajectory is not None:
                self._end_trajectory()  # see play(): trajectories run on velocity scenes only
            targets = {
                name: b.target.copy()
                for name, b in self.control.bindings.items()
                if name in self.tasks
            }
            old = self.control
            self.control = self._build_control(scene, solver, targets)
            self.control.cycles = old.cycles
            self._fallbacks_before += old.fallback_count
            self.scene_name, self.solver_name = scene, solver

    def _frame_poses(self) -> dict[str, pin.SE3]:
        return {f: self.model.relative_pose("world", f).copy() for f in self.frames}

    # -- control inputs ----------------------------------------------------------------
    def set_target(self, frame: str, pose: pin.SE3) -> None:
        """Move one end effector's target (world frame); stops a running trajectory."""
        if frame not in self.frames:
            raise KeyError(f"frame {frame!r} is not driven; driven frames: {self.frames}")
        if not (np.all(np.isfinite(pose.translation)) and np.all(np.isfinite(pose.rotation))):
            raise ValueError(f"target of {frame!r} must be finite")
        with self._lock:
            if self._trajectory is not None:
                self._end_trajectory()
            self.control.set_target(self.world_tasks[frame], pose=self._world_M_root.actInv(pose))

    def targets(self) -> dict[str, pin.SE3]:
        """Current end-effector targets (world)."""
        with self._lock:
            return {
                f: self._world_M_root * self.control.bindings[t].target
                for f, t in self.world_tasks.items()
            }

    def play(
        self,
        times: np.ndarray,
        targets: dict[str, list[pin.SE3]],
        weights: dict[str, np.ndarray] | None = None,
    ) -> None:
        """Execute a trajectory: task targets (and weights) over time.

        Trajectories run on velocity-level scenes only: with the learned priorities as
        weights, task directions of weight near 0 are left undamped on acceleration
        level (only the low posture task acts there), and the arms of the example
        session reach several rad/s and saturate their torques.

        Args:
            times: sample times (s from now), increasing, shape (n,).
            targets: task name -> n target poses (``root_M_tip``).
            weights: task name -> per-variable weights, shape (n, 6); tasks without
                an entry keep weight 1, tasks not in ``targets`` get weight 0.
        """
        if self.torque_mode:
            raise InvalidInput(
                "execute",
                f"trajectories run on velocity-level scenes; the live scene is {self.scene_name!r}",
            )
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or times.size < 2 or np.any(np.diff(times) <= 0):
            raise InvalidInput("times", "must be increasing with at least two samples")
        weights = weights or {}
        for name, seq in targets.items():
            if name not in self.tasks or len(seq) != times.size:
                raise InvalidInput(
                    f"targets.{name}", f"must be a live task with {times.size} poses"
                )
        for name, w in weights.items():
            if name not in targets or np.shape(w) != (times.size, 6) or not np.isfinite(w).all():
                raise InvalidInput(
                    f"weights.{name}", f"must be finite with shape ({times.size}, 6)"
                )
        samples = {name: _PoseSamples(times - times[0], seq) for name, seq in targets.items()}
        with self._lock:
            self._trajectory = (self.sim.time, times - times[0], samples, dict(weights))

    @property
    def playing(self) -> bool:
        """Whether a trajectory is being executed."""
        with self._lock:
            return self._trajectory is not None

    def _end_trajectory(self) -> None:
        # Teaching again: the hands hold where the trajectory left them.
        self._trajectory = None
        for name, task in self.tasks.items():
            task.weights = self._teach_weights[name]
            self.control.set_target(name, twist=_NO_TWIST)
        for f, name in self.world_tasks.items():
            self.control.set_target(name, pose=self.model.relative_pose(self.root, f))

    def reset(self, q: np.ndarray | None = None) -> None:
        """Put the robot back to ``q`` (default posture) at rest, targets at its hands."""
        with self._lock:
            self._trajectory = None
            self._fallen_at = None
            self.sim.reset(q)
            self.model.update(self.sim.q, self.sim.v)
            self.control.reset_reference()
            for name, task in self.tasks.items():
                task.weights = self._teach_weights[name]
                root, tip = task.root, task.tip
                pose = self.model.relative_pose(root, tip)
                self.control.set_target(name, pose=pose, twist=_NO_TWIST)
            self._state = (self.sim.time, self.sim.q, self.sim.v)
            self._poses = self._frame_poses()

    def add_hook(self, hook: Callable[[float, np.ndarray, np.ndarray], None]) -> None:
        """Call ``hook(t, q, v)`` after every cycle on the loop thread (keep it short)."""
        with self._lock:
            self._hooks.append(hook)

    def remove_hook(self, hook) -> None:
        """Stop calling ``hook``."""
        with self._lock:
            if hook in self._hooks:
                self._hooks.remove(hook)

    def state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Latest ``(t, q, v)`` (copies)."""
        with self._lock:
            t, q, v = self._state
        return t, q.copy(), v.copy()

    def poses(self) -> dict[str, pin.SE3]:
        """World poses of the driven frames after the last cycle."""
        with self._lock:
            return {f: p.copy() for f, p in self._poses.items()}

    def set_obstacle(self, position: np.ndarray | None) -> None:
        """Put the spherical obstacle at ``position`` (world, m), or remove it (None)."""
        p = PARKED if position is None else np.asarray(position, dtype=float)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise InvalidInput("position", "needs three finite numbers")
        with self._lock:
            self._obstacle = p.copy()
            centre = self._world_M_root.actInv(p)  # SE3 acting on a point: root coordinates
            for b in self._avoid.values():
                b.set_target(center=centre)

    @property
    def obstacle(self) -> np.ndarray | None:
        """World position of the obstacle (m), None when there is none."""
        with self._lock:
            return None if np.array_equal(self._obstacle, PARKED) else self._obstacle.copy()

    def describe_tasks(self) -> list[dict]:
        """Configuration of every task of the scene (name, type, weights, activation, …)."""
        with self._lock:
            tasks = [*self.tasks.values(), *self.avoid_tasks.values(), self.posture]
            return [t.describe() for t in tasks]

    def set_task(self, name: str, weights=None, activation: float | None = None) -> dict:
        """Change a task's weights and/or activation (kept as the teaching configuration).

        Raises:
            NotFound: unknown task. InvalidInput: field ``weights`` (wrong length,
                negative or non-finite) or ``activation`` (outside [0, 1]).
        """
        with self._lock:
            task = self.posture if name == "posture" else self.tasks.get(name)
            if task is None:
                known = [*self.tasks, "posture"]
                raise NotFound(f"no task {name!r}; tasks: {known}")
            if weights is not None:
                w = np.asarray(weights, dtype=float)
                if w.shape != (task.dim,) or not np.isfinite(w).all() or (w < 0).any():
                    raise InvalidInput("weights", f"need {task.dim} finite non-negative values")
            if activation is not None and not 0.0 <= float(activation) <= 1.0:
                raise InvalidInput("activation", f"must be in [0, 1], got {activation}")
            if weights is not None:
                task.weights = w
                if name in self._teach_weights:
                    self._teach_weights[name] = w.copy()
            if activation is not None:
                task.activation = float(activation)
            return task.describe()

    def task_weights(self) -> dict[str, list[float]]:
        """Current weights of the Cartesian tasks (obstacle tasks: as set by 5.3)."""
        with self._lock:
            tasks = [*self.tasks.values(), *self.avoid_tasks.values()]
            return {t.name: t.weights.tolist() for t in tasks}

    def stats(self) -> LoopStats:
        """Counters of the loop."""
        with self._lock:
            now = time.monotonic()
            measured = sum(1 for w in self._window if now - w <= 1.0)
            return LoopStats(
                self.rate_hz,
                float(measured),
                self.control.cycles,
                self._missed,
                self._last_us,
                self._state[0],
                self._diverged,
                self._fallbacks_before + self.control.fallback_count,
                self._fallen_at is not None,
                float(self._state[1][2]) if self.robot.floating_base else 0.0,
            )

    # -- the loop ----------------------------------------------------------------------
    def cycle(self) -> None:
        """Run one control cycle (the thread calls this every period)."""
        start = time.perf_counter()
        with self._lock:
            if self._trajectory is not None:
                self._apply_trajectory()
            try:
                self.control.step()
            except SimulationDiverged:
                self._diverged += 1
                self.control.reset_reference()
            self._state = (self.sim.time, self.sim.q, self.sim.v)
            self.model.update(self._state[1], self._state[2])
            self._poses = self._frame_poses()
            if (
                self.robot.floating_base
                and self._fallen_at is None
                and self._state[1][2] < FALL_HEIGHT_FRACTION * self._start_height
            ):
                self._fallen_at = self.sim.time
            hooks = list(self._hooks)
            self.version += 1
        t, q, v = self._state
        for hook in hooks:
            hook(t, q, v)
        self._last_us = (time.perf_counter() - start) * 1e6

    def _apply_trajectory(self) -> None:
        # The pose between two samples, interpolated on SE(3), with the segment's twist as
        # feed-forward: a P controller on the next sample alone lags the motion by v/K_p.
        t0, times, samples, weights = self._trajectory
        elapsed = self.sim.time - t0
        if elapsed > times[-1] + 1.0:  # one second to settle on the last sample
            self._end_trajectory()
            return
        k = min(max(int(np.searchsorted(times, elapsed, side="right")) - 1, 0), times.size - 2)
        s = float(np.clip((elapsed - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0))
        moving = elapsed < times[-1]
        for name, task in self.tasks.items():
            if name in samples:
                pose, twist = samples[name].at(k, s)
                self.control.set_target(name, pose=pose, twist=twist if moving else _NO_TWIST)
                w = weights.get(name)
                task.weights = 1.0 if w is None else (1.0 - s) * w[k] + s * w[k + 1]
            else:
                task.weights = 0.0

    def _run(self) -> None:
        deadline = time.monotonic()
        while not self._stop.is_set():
            self.cycle()
            now = time.monotonic()
            with self._lock:
                self._window.append(now)
                if len(self._window) > 2 * self.rate_hz:
                    del self._window[: len(self._window) - int(2 * self.rate_hz)]
            deadline += self.period
            if now > deadline + self.period:
                # More than a period late: count it and resynchronize instead of bursting.
                with self._lock:
                    self._missed += 1
                deadline = now
                continue
            self._stop.wait(max(0.0, deadline - time.monotonic()))

    def start(self) -> None:
        """Start the loop thread."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="live-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
