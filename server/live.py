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
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robots import Robot
from robots.hybrid import HybridRobot
from sessions import InvalidInput, NotFound
from wbc.actuation import ActuationModel, ClosedLoopSimulation
from wbc.actuation.loop import ActuationLoop
from wbc.actuation.torque_loop import ActuationTorqueLoop, limit_influence
from wbc.bindings import CartesianBinding, PotentialFieldBinding
from wbc.composition import WholeBodyController, build
from wbc.limits import MAX_WEIGHT, check_bounded, check_position
from wbc.loop import ControlLoop
from wbc.robot_model import RobotModel
from wbc.scenes import SCENES
from wbc.sim import Simulation, SimulationDiverged
from wbc.solvers import SOLVERS
from wbc.solvers.qp import QPSolver
from wbc.spec import SCENE_LEVELS, ControllerSpec, SpecError
from wbc.tasks import CartesianTask, Task
from wbc.torque_loop import TorqueLoop


def _checked(check, *args):
    """``check(*args)`` of :mod:`wbc.limits`, its ``"field: reason"`` as InvalidInput."""
    try:
        return check(*args)
    except ValueError as exc:
        field, _, reason = str(exc).partition(": ")
        raise InvalidInput(field, reason) from None


TASK_GAIN = 4.0  # 1/s
MAX_TWIST = [0.5, 0.5, 0.5, 1.5, 1.5, 1.5]  # m/s, rad/s
POSTURE_WEIGHT = 1e-3
AVOID_WEIGHT = 10.0  # base weight of an end effector's obstacle task, scaled by 5.3
AVOID_DISTANCE = 0.15  # influence distance d0 of the obstacle field (m)
AVOID_GAIN = 1.0  # m/s
PARKED = np.array([0.0, 0.0, -100.0])  # where the obstacle waits when removed (m, world)


DEFAULT_CONTROLLER = ("velocity_qp", "qp")
MAX_ACCEL = [5.0, 5.0, 5.0, 15.0, 15.0, 15.0]  # m/s², rad/s² (torque-level scenes)
FIELD_DAMPING = 8.0  # 1/s: a torque-level field tracks its repulsive velocity with this gain
#: scenes of the live loop: every scene; ``actuation_velocity`` needs a fixed-base
#: series-parallel hybrid robot (:class:`wbc.actuation.loop.ActuationLoop`),
#: ``actuation_tsid`` one on a floating base
#: (:class:`wbc.actuation.torque_loop.ActuationTorqueLoop`)
LIVE_SCENES = tuple(SCENES)
#: scenes whose inequalities (limits, friction, torques) only the QP enforces
_NEEDS_QP = {
    "velocity_qp": "joint position and velocity limits",
    "actuation_velocity": "actuator position and velocity limits",
    "acceleration_tsid": "friction cones and torque limits",
    "actuation_tsid": "friction cones and actuator force limits",
}
#: a floating base has fallen when its height drops below this fraction of the start's
FALL_HEIGHT_FRACTION = 0.6
#: P gain of a floating base's pose tasks on torque level (1/s²): its CoM, pelvis and
#: posture tasks are stiffer than ``TASK_GAIN²`` and would win over the hands
FLOATING_TASK_KP = 100.0
#: frame of a floating base whose world orientation the support holds; a reproduction
#: that covers the pair ``world~pelvis`` drives its whole pose
SUPPORT_FRAME = "pelvis"


def check_controller(robot: Robot, scene: str, solver: str) -> None:
    """Check that a scene and a solver can drive ``robot`` in the live loop.

    Raises:
        InvalidInput: field ``scene`` or ``solver``, with the reason.
    """
    if scene not in LIVE_SCENES:
        raise InvalidInput(
            "scene", f"{scene!r} is not a live scene; live scenes: {', '.join(LIVE_SCENES)}"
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
    if scene == "acceleration_tsid" and _closed_loops(robot):
        # its equations of motion are the spanning tree's, whose passive joints have no
        # motors and whose loops it does not know
        raise InvalidInput(
            "scene",
            f"{robot.name!r} has closed kinematic loops: its torque-level scene is "
            f"'actuation_tsid' (actuator forces through the loops)",
        )
    if _is_actuation(scene) and not _closed_loops(robot):
        raise InvalidInput(
            "scene",
            f"{scene!r} needs a series-parallel hybrid robot; {robot.name!r} has no closed loops",
        )
    # the velocity scene commands a fixed base's actuators; a floating base stands on
    # its feet with the torque-level scene
    base = {"actuation_velocity": False, "actuation_tsid": True}.get(scene)
    if base is not None and bool(robot.floating_base) != base:
        has = "a floating base" if robot.floating_base else "a fixed base"
        raise InvalidInput(
            "scene",
            f"the live loop runs {scene!r} on {'floating' if base else 'fixed'} bases only; "
            f"{robot.name!r} has {has}",
        )


def _closed_loops(robot: Robot) -> bool:
    """Whether ``robot`` is a series-parallel hybrid robot with kinematic loops."""
    return isinstance(robot, HybridRobot) and bool(robot.loops)


def _is_actuation(scene: str) -> bool:
    return scene.startswith("actuation_")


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
        impl: where the loop runs: ``thread`` (in the server) or ``process`` (its own).
        alive: whether the loop's thread or process runs.
        stalled: whether it has not finished a cycle for over ``stall_s``.
        heartbeat_age_s: seconds since the last finished cycle.
        restarts: loop processes restarted after a crash or stall.
        web_stalls: times the loop process saw the server stop beating for over 1 s.
        samples_lost: cycles whose samples the server could not hand to the hooks.
        loop_residual: loop-closure violation (m) MuJoCo left within the latest physics
            step of a hybrid robot, before the projection closed it (``None``: no loops,
            or not measured where the loop runs).
        mapping_residual: loop residual (m) of the configuration the actuation loop closed
            on the measured actuators in the last cycle (``None``: not an actuation scene).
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
    impl: str = "thread"
    alive: bool = True
    stalled: bool = False
    heartbeat_age_s: float = 0.0
    restarts: int = 0
    web_stalls: int = 0
    samples_lost: int = 0
    loop_residual: float | None = None
    mapping_residual: float | None = None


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


#: names of the tasks that keep a floating base up on torque level (:func:`support_tasks`)
SUPPORT_TASKS = ("com", pair_name("world", SUPPORT_FRAME), "limits")


def support_tasks(robot: Robot, scene: str) -> list[dict]:
    """The tasks that keep a floating base up in a torque-level scene (none otherwise).

    The live counterpart of :func:`wbc.standing.standing_spec`, beside the contacts:
    the CoM over its start (PD, weight 10 across, 1 along the vertical), the pelvis's
    world orientation (a pose task ``world~pelvis``, orientation weighted 5 while
    teaching, so a reproduction of that pair drives it) and joint-limit avoidance on
    acceleration level. Without the limits, the wrists of g1 run into their stops
    along a reproduction and the impact tips it over; without the pelvis, it leans
    and every pair rooted at the pelvis misses its prediction. On the legs of a
    series-parallel hybrid robot (``actuation_tsid``) the pelvis holds its height too
    (weight 5) and the CoM only its ground projection: a squat is taught on the pelvis,
    whose height would otherwise fight the CoM's.

    Args:
        robot: the catalog robot.
        scene: the live scene.
    """
    if not robot.floating_base or SCENE_LEVELS[scene] != "acceleration":
        return []
    # 0.15 rad on a revolute joint; on a linear actuator a share of its stroke
    influence = limit_influence(robot)
    legs = scene == "actuation_tsid"
    tasks: list[dict] = [
        {
            "name": "com",
            "type": "com",
            "weights": [10.0, 10.0, 0.0 if legs else 1.0],
            "controller": {"type": "com", "acceleration": {"kp": FLOATING_TASK_KP}},
        },
        {
            "name": "limits",
            "type": "joint",
            "joints": "actuated",
            "weights": 20.0,
            "controller": {
                "type": "joint_limits",
                "acceleration": {"kp": 1.0, "influence_distance": influence, "kv": 20.0},
            },
        },
    ]
    if SUPPORT_FRAME in robot.frames:
        tasks.insert(
            1,
            {
                "name": pair_name("world", SUPPORT_FRAME),
                "type": "cartesian",
                "root": "world",
                "tip": SUPPORT_FRAME,
                "weights": [0.0, 0.0, 5.0 if legs else 0.0, 5.0, 5.0, 5.0],
                "controller": {
                    "type": "pose",
                    "acceleration": {"kp": FLOATING_TASK_KP, "max_output": MAX_ACCEL},
                },
            },
        )
    return tasks


def live_spec(
    robot: Robot,
    frames: list[str],
    root: str = "world",
    scene: str = DEFAULT_CONTROLLER[0],
    solver: str = DEFAULT_CONTROLLER[1],
    rate_hz: float = 250.0,
) -> ControllerSpec:
    """The live loop's default controller for ``robot`` and its driven ``frames``.

    One Cartesian task per end effector (``<root>~<frame>``, weight 1), one relative
    task per pair of them (weight 0 while teaching), one radial potential field per
    end effector around the obstacle (2.19, 5.1–5.3) and a low-weight posture; a
    floating base on torque level adds its :func:`support_tasks`. The Cartesian P gain
    has the same bandwidth on both levels, critically damped on acceleration level
    (``K_p = TASK_GAIN²``, ``K_d = 2 TASK_GAIN``), except on a floating base
    (:data:`FLOATING_TASK_KP`).
    """
    accel_kp = FLOATING_TASK_KP if robot.floating_base else TASK_GAIN**2
    pose = {
        "type": "pose",
        "velocity": {"kp": TASK_GAIN, "max_output": MAX_TWIST},
        "acceleration": {"kp": accel_kp, "max_output": MAX_ACCEL},
    }
    field = {"kp": AVOID_GAIN, "influence_distance": AVOID_DISTANCE, "max_output": 0.5}
    avoid = {
        "type": "field",
        "velocity": field,
        "acceleration": {**field, "damping": FIELD_DAMPING},
    }
    # the robot's spec may hold a heavy humanoid's legs firmly on torque level
    defaults = robot.spec.controller if robot.spec is not None else None
    posture = {
        "type": "joint",
        "target": "default",
        "velocity": {"kp": 1.0},
        "acceleration": {"kp": (defaults.posture_kp if defaults else None) or 1.0},
    }
    posture_weights = (
        [defaults.posture_weight(j, POSTURE_WEIGHT) for j in robot.actuated_joints]
        if defaults and defaults.posture_weights
        else POSTURE_WEIGHT
    )

    def chain(a: str, b: str, weights, controller) -> dict:
        name = pair_name(a, b)
        return {
            "name": name,
            "type": "cartesian",
            "root": a,
            "tip": b,
            "weights": weights,
            "controller": controller,
        }

    tasks = []
    for f in frames:
        # the robot spec may leave axes of a hand free that its joints cannot control
        weights, ref = robot.driven_task(f)
        tasks.append(chain(root, f, weights, pose))
        if ref is not None:
            tasks[-1]["ref_frame"] = ref
    tasks += [chain(a, b, 0.0, pose) for a, b in itertools.combinations(frames, 2)]
    for f in frames:
        t = chain(root, f, [AVOID_WEIGHT] * 3 + [0.0] * 3, avoid)
        t["name"] = pair_name("avoid", f)
        tasks.append(t)
    tasks.append(
        {
            "name": "posture",
            "type": "joint",
            "joints": "actuated",
            "weights": posture_weights,
            "controller": posture,
        }
    )
    names = {t["name"] for t in tasks}
    tasks += [t for t in support_tasks(robot, scene) if t["name"] not in names]
    return ControllerSpec.from_dict(
        {
            "robot": robot.name,
            "rate_hz": rate_hz,
            "tasks": tasks,
            "contacts": _live_contacts(robot, scene),
            "scene": {"type": scene},
            "solver": {"type": solver},
        }
    )


def session_root(robot: Robot, task_frames: list[str]) -> str:
    """Root frame of the live end-effector tasks for a session on ``robot``.

    The session's first task frame roots them when it is fixed (``world``, ``base``)
    and not driven, so reproductions map onto live tasks pair by pair; else ``world``.
    """
    first = task_frames[0] if task_frames else "world"
    return first if first in ("world", "base") and first not in robot.driven_frames else "world"


def initial_controller(robot: Robot) -> tuple[str, str]:
    """The robot's default controller (its spec's) where the live loop runs it, else the loop's."""
    try:
        check_controller(robot, *robot.default_controller)
    except InvalidInput:  # e.g. the actuation scenes of the closed-loop robots
        return DEFAULT_CONTROLLER
    return (robot.default_controller[0], robot.default_controller[1])


def _live_contacts(robot: Robot, scene: str) -> list[str]:
    # Torque-level TSID stands on the robot's contact frames; the velocity scenes of the
    # live loop hold nothing fixed.
    return list(robot.contact_frames) if scene.endswith("_tsid") else []


#: cycles whose start lateness and compute time :meth:`LiveLoop.timing` keeps
TIMING_WINDOW = 1 << 15


@dataclass(frozen=True)
class LoopSettings:
    """How a live loop runs, in this thread or in a child process.

    Attributes:
        rate_hz: control rate (Hz), in [1, 1000]; it must divide the 1 kHz physics rate.
        root: root frame of the end-effector tasks; it must not move with the joints.
        stall_s: a running loop that has not finished a cycle for this long is stalled (s).

    Raises:
        ValueError: ``rate_hz`` outside [1, 1000], naming the field.
    """

    rate_hz: float = 250.0
    root: str = "world"
    stall_s: float = 1.0

    def __post_init__(self):
        if not np.isfinite(self.rate_hz) or not 1.0 <= self.rate_hz <= 1000.0:
            raise ValueError(f"rate_hz must be in [1, 1000], got {self.rate_hz}")
        object.__setattr__(self, "rate_hz", float(self.rate_hz))


class LoopBase:
    """What every live loop is made of: a robot, its driven frames and its settings.

    Args:
        robot: the catalog robot.
        frames: end-effector task frames the gizmos drive.
        settings: rate, root frame and stall time (default :class:`LoopSettings`).

    Attributes:
        rate_hz, root, stall_s: those of ``settings``.
    """

    #: where the loop runs: ``thread`` or ``process``
    impl: str

    def __init__(self, robot: Robot, frames: list[str], settings: LoopSettings | None = None):
        self.settings = LoopSettings() if settings is None else settings
        self.robot = robot
        self.frames = list(frames)
        self.rate_hz = self.settings.rate_hz
        self.root = self.settings.root
        self.stall_s = self.settings.stall_s


class LiveLoop(LoopBase):
    """The robot simulation under the WBC, stepped at ``rate_hz`` on a thread.

    Args:
        robot, frames, settings: as :class:`LoopBase`.
        spec: the controller (default :func:`live_spec`); see :meth:`check_spec`.
    """

    impl = "thread"

    def __init__(
        self,
        robot: Robot,
        frames: list[str],
        settings: LoopSettings | None = None,
        spec: ControllerSpec | None = None,
    ):
        super().__init__(robot, frames, settings)
        root = self.root
        # A hybrid robot's loops are projected closed after every physics step, whatever
        # the scene: MuJoCo's soft loop equalities alone leave them open under load.
        self.sim = ClosedLoopSimulation(robot) if _closed_loops(robot) else Simulation(robot)
        self.model = RobotModel(robot)
        self.model.update(self.sim.q, self.sim.v)
        if root != "world" and np.abs(self.model.frame_jacobian(root)).max() > 0.0:
            raise ValueError(f"root frame {root!r} moves with the joints")
        self._world_M_root = self.model.relative_pose("world", root).copy()
        self.world_tasks = {f: pair_name(root, f) for f in self.frames}
        self._obstacle = PARKED.copy()
        self._fallbacks_before = 0
        if spec is None:
            scene, solver = initial_controller(robot)
            spec = live_spec(robot, self.frames, root, scene, solver, rate_hz=self.rate_hz)
        self.check_spec(spec)
        self.spec = spec
        self.wbc, self.control = self._build(spec, targets=None)
        self.model = self.wbc.model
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
        self._last_end = time.monotonic()
        self._lateness = np.zeros(TIMING_WINDOW)  # s after the cycle's deadline it started
        self._compute = np.zeros(TIMING_WINDOW)  # s the cycle took
        self._timed = 0

    @property
    def root_pose(self) -> pin.SE3:
        """World pose of the root frame of the end-effector tasks."""
        return self._world_M_root.copy()

    @property
    def running(self) -> bool:
        """Whether the loop thread runs."""
        return self._thread is not None

    @property
    def controller_name(self) -> str:
        """Scene and solver of the loop."""
        return f"{type(self.control.scene).__name__} + {type(self.control.solver).__name__}"

    @property
    def scene_name(self) -> str:
        """Name of the live scene."""
        return self.spec.scene.type

    @property
    def solver_name(self) -> str:
        """Name of the live solver."""
        return self.spec.solver.type

    @property
    def torque_mode(self) -> bool:
        """Whether the scene is on acceleration level (the simulation takes torques)."""
        return isinstance(self.control, TorqueLoop)

    @property
    def tasks(self) -> dict[str, CartesianTask]:
        """The Cartesian tasks with a pose controller (targets and trajectories drive them)."""
        return {
            n: self.wbc.tasks[n]
            for n, b in self.wbc.bindings.items()
            if isinstance(b, CartesianBinding)
        }

    @property
    def posture(self) -> Task | None:
        """The posture task, if the controller has one."""
        return self.wbc.tasks.get("posture")

    @property
    def _avoid(self) -> dict[str, PotentialFieldBinding]:
        return {n: b for n, b in self.wbc.bindings.items() if isinstance(b, PotentialFieldBinding)}

    # -- controller ----------------------------------------------------------------------
    def check_spec(self, spec: ControllerSpec) -> None:
        """Check that ``spec`` can drive this loop: robot, scene and solver, rate, tasks.

        The live loop needs, for each driven frame ``f``, a Cartesian task
        ``<root>~<f>`` from the loop's root to ``f`` with a pose controller (the gizmos
        set its target).

        Raises:
            SpecError: naming the field.
        """
        if spec.robot != self.robot.name:
            raise SpecError("robot", f"the live robot is {self.robot.name!r}, not {spec.robot!r}")
        try:
            check_controller(self.robot, spec.scene.type, spec.solver.type)
        except InvalidInput as err:
            raise SpecError(f"{err.field}.type", err.reason) from None
        if spec.rate_hz != self.rate_hz:
            raise SpecError("rate_hz", f"the live loop runs at {self.rate_hz:g} Hz")
        names = [t.name for t in spec.tasks]
        for f, name in self.world_tasks.items():
            if name not in names:
                raise SpecError("tasks", f"the live loop drives {f!r} through a task {name!r}")
            i = names.index(name)
            t = spec.tasks[i]
            if t.type != "cartesian" or (t.root, t.tip) != (self.root, f):
                raise SpecError(f"tasks[{i}]", f"{name!r} must be the chain {self.root} → {f}")
            if t.controller is None or t.controller.type != "pose":
                raise SpecError(f"tasks[{i}].controller", f"{name!r} needs a pose controller")

    def _build(
        self, spec: ControllerSpec, targets: dict[str, pin.SE3] | None
    ) -> tuple[WholeBodyController, ControlLoop | TorqueLoop]:
        # The controller of the spec on the loop's model, the targets (root_M_tip per
        # pose task) carried over, the fields around the obstacle, and the loop that
        # applies the level: joint references (velocity) or torques (acceleration).
        # Nothing of the loop changes here: the caller swaps in wbc.model with the control.
        model = self._model_for(spec.scene.type)
        wbc = build(spec, self.robot, model)
        if isinstance(wbc.solver, QPSolver) and "time_limit" not in spec.solver.settings:
            # No input may hold the loop (and the GIL) for long: an overrun falls back to
            # damped least squares and is counted. The budget is one period, but never
            # below two GIL switch intervals, since another thread may take the GIL for
            # one interval in the middle of a solve without any fault of the input.
            wbc.solver.time_limit = max(1.0 / self.rate_hz, 2.0 * sys.getswitchinterval())
        for name, b in wbc.bindings.items():
            if isinstance(b, CartesianBinding) and targets and name in targets:
                b.set_target(pose=targets[name])
            elif isinstance(b, PotentialFieldBinding):
                root_M_world = model.relative_pose(b.task.root, "world")
                b.set_target(center=root_M_world.act(self._obstacle))
        if isinstance(model, ActuationModel):
            bindings = list(wbc.bindings.values())
            if wbc.scene.level == "acceleration":
                lp = spec.loop
                return wbc, ActuationTorqueLoop(
                    self.sim, wbc.scene, wbc.solver, bindings, self.rate_hz, kp=lp.kp, kd=lp.kd
                )
            return wbc, ActuationLoop(self.sim, wbc.scene, wbc.solver, bindings, self.rate_hz)
        return wbc, wbc.make_loop(self.sim, self.rate_hz)

    def _model_for(self, scene: str) -> RobotModel:
        # Actuation scenes read the actuation-space model, the others the tree's; the model
        # is kept while the level of description stays.
        actuation = _is_actuation(scene)
        if isinstance(self.model, ActuationModel) == actuation:
            return self.model
        model = ActuationModel(self.robot) if actuation else RobotModel(self.robot)
        self._update_model(model, self.sim.q, self.sim.v)
        return model

    @staticmethod
    def _update_model(model: RobotModel, q: np.ndarray, v: np.ndarray) -> None:
        # An actuation-space model closes the loops on the measured actuators and takes
        # the actuation velocities; a tree model takes the state as it is.
        if isinstance(model, ActuationModel):
            act = model.robot.actuated_q
            model.update_actuators(q[act], v[model.u_index], q_guess=q)
        else:
            model.update(q, v)

    def set_spec(self, spec: ControllerSpec) -> None:
        """Replace the controller by ``spec`` between two cycles.

        Targets of pose tasks carry over by name; weights, activations, gains, scene
        and solver are the spec's. A running trajectory goes on in a velocity scene
        and ends in a torque-level one (as :meth:`set_controller`).

        Raises:
            SpecError: naming the field; nothing changes then.
        """
        self.check_spec(spec)
        torque = SCENE_LEVELS[spec.scene.type] != "velocity"
        with self._lock:  # the cycle holds this lock: the switch falls between two cycles
            if torque and self._trajectory is not None:
                self._end_trajectory()  # see play(): trajectories run on velocity scenes only
            targets = {
                name: b.target.copy()
                for name, b in self.control.bindings.items()
                if isinstance(b, CartesianBinding)
            }
            wbc, control = self._build(spec, targets)
            old = self.control
            control.cycles = old.cycles
            self._fallbacks_before += old.fallback_count
            self.wbc, self.control, self.spec = wbc, control, spec
            self.model = wbc.model

    def set_controller(self, scene: str | None = None, solver: str | None = None) -> None:
        """Switch the scene and/or solver between two cycles; targets and tasks carry over.

        Torque-level scenes (``acceleration``, ``acceleration_tsid``) drive the simulation
        in torque mode (:class:`wbc.torque_loop.TorqueLoop`); velocity scenes through
        the joint servos. A running trajectory goes on in a new velocity scene and
        ends (the hands hold where they are) in a torque-level one. The controllers
        take the gains the spec gives for the new scene's level.

        Raises:
            InvalidInput: field ``scene`` or ``solver``, naming why the combination does
                not fit this robot, or the spec field the new scene cannot build (nothing
                changes then).
        """
        scene = self.scene_name if scene is None else scene
        solver = self.solver_name if solver is None else solver
        check_controller(self.robot, scene, solver)
        same = scene == self.spec.scene.type
        tasks = self.spec.to_dict()["tasks"]
        if not same:  # a floating base's support belongs to the torque level
            tasks = [t for t in tasks if t["name"] not in SUPPORT_TASKS]
            names = {t["name"] for t in tasks}
            tasks += [t for t in support_tasks(self.robot, scene) if t["name"] not in names]
        spec = self.spec.replace(
            tasks=tasks,
            scene=self.spec.scene if same else {"type": scene},
            solver=self.spec.solver if solver == self.solver_name else {"type": solver},
            contacts=self.spec.contacts if same else _live_contacts(self.robot, scene),
            limits=self.spec.limits if same else {},
        )
        try:
            self.set_spec(spec)
        except SpecError as err:
            raise InvalidInput(err.field, err.reason) from None

    def _frame_poses(self) -> dict[str, pin.SE3]:
        return {f: self.model.relative_pose("world", f).copy() for f in self.frames}

    # -- control inputs ----------------------------------------------------------------
    def set_target(self, frame: str, pose: pin.SE3) -> None:
        """Move one end effector's target (world frame); stops a running trajectory."""
        if frame not in self.frames:
            raise KeyError(f"frame {frame!r} is not driven; driven frames: {self.frames}")
        if not np.all(np.isfinite(pose.rotation)):
            raise ValueError(f"rotation: target of {frame!r} must be finite")
        check_position("position", pose.translation)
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

        On a fixed base, trajectories run on velocity-level scenes only: with the
        learned priorities as weights, task directions of weight near 0 are left
        undamped on acceleration level (only the low posture task acts there), and the
        arms of the example session reach several rad/s and saturate their torques. A
        floating base runs them on torque level, where its :func:`support_tasks` (CoM,
        pelvis, joint limits) keep their teaching weights unless the trajectory covers
        them, and the contacts hold the feet.

        Args:
            times: sample times (s from now), increasing, shape (n,).
            targets: task name -> n target poses (``root_M_tip``).
            weights: task name -> per-variable weights, shape (n, 6); tasks without
                an entry keep weight 1, tasks not in ``targets`` get weight 0.
        """
        if self.torque_mode and not self.robot.floating_base:
            raise InvalidInput(
                "execute",
                f"trajectories run on velocity-level scenes on a fixed base "
                f"({self.robot.name!r}); the live scene is {self.scene_name!r}",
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
            ok = name in targets and np.shape(w) == (times.size, 6) and np.isfinite(w).all()
            if not ok or (np.asarray(w) < 0).any() or (np.asarray(w) > MAX_WEIGHT).any():
                bounds = f"[0, {MAX_WEIGHT:g}]"
                raise InvalidInput(
                    f"weights.{name}", f"must be in {bounds} with shape ({times.size}, 6)"
                )
        samples = {name: _PoseSamples(times - times[0], seq) for name, seq in targets.items()}
        with self._lock:
            self._trajectory = (self.sim.time, times - times[0], samples, dict(weights))

    @property
    def playing(self) -> bool:
        """Whether a trajectory is being executed."""
        with self._lock:
            return self._trajectory is not None

    def _teach_weights(self, name: str):
        return self.spec.task(name).weights

    def _end_trajectory(self) -> None:
        # Teaching again: the hands hold where the trajectory left them.
        self._trajectory = None
        for name, task in self.tasks.items():
            task.weights = self._teach_weights(name)
            self.control.set_target(name, twist=_NO_TWIST)
        for f, name in self.world_tasks.items():
            self.control.set_target(name, pose=self.model.relative_pose(self.root, f))

    def reset(self, q: np.ndarray | None = None) -> None:
        """Put the robot back to ``q`` (default posture) at rest, targets at its hands."""
        with self._lock:
            self._trajectory = None
            self._fallen_at = None
            self.sim.reset(q)
            self._update_model(self.model, self.sim.q, self.sim.v)
            self.control.reset_reference()
            for name, task in self.tasks.items():
                task.weights = self._teach_weights(name)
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
        p = PARKED if position is None else _checked(check_position, "position", position)
        with self._lock:
            self._obstacle = p.copy()
            for b in self._avoid.values():
                root_M_world = self.model.relative_pose(b.task.root, "world")
                b.set_target(center=root_M_world.act(p))  # root coordinates

    @property
    def obstacle(self) -> np.ndarray | None:
        """World position of the obstacle (m), None when there is none."""
        with self._lock:
            return None if np.array_equal(self._obstacle, PARKED) else self._obstacle.copy()

    def describe_tasks(self) -> list[dict]:
        """Configuration of every task of the scene (name, type, weights, activation, …)."""
        with self._lock:
            return [t.describe() for t in self.wbc.tasks.values()]

    def set_task(self, name: str, weights=None, activation: float | None = None) -> dict:
        """Change a task's weights and/or activation (kept as the teaching configuration).

        Tasks of potential fields are not set: their weights follow the field (5.3).

        Raises:
            NotFound: unknown task. InvalidInput: field ``weights`` (wrong length,
                non-finite or outside ``[0, wbc.limits.MAX_WEIGHT]``) or ``activation``
                (outside [0, 1]).
        """
        with self._lock:
            fields = self._avoid
            task = None if name in fields else self.wbc.tasks.get(name)
            if task is None:
                known = [n for n in self.wbc.tasks if n not in fields]
                raise NotFound(f"no task {name!r}; tasks: {known}")
            if weights is not None:
                w = _checked(check_bounded, "weights", weights, task.dim, 0.0, MAX_WEIGHT)
            if activation is not None and not 0.0 <= float(activation) <= 1.0:
                raise InvalidInput("activation", f"must be in [0, 1], got {activation}")
            changes = {}
            if weights is not None:
                task.weights = w
                changes["weights"] = w.tolist()
            if activation is not None:
                task.activation = float(activation)
                changes["activation"] = float(activation)
            if changes:
                self.spec = self.spec.with_task(name, **changes)
            return task.describe()

    def task_weights(self) -> dict[str, list[float]]:
        """Current weights of the Cartesian tasks (obstacle tasks: as set by 5.3)."""
        with self._lock:
            tasks = [t for t in self.wbc.tasks.values() if isinstance(t, CartesianTask)]
            return {t.name: t.weights.tolist() for t in tasks}

    def stats(self) -> LoopStats:
        """Counters of the loop."""
        with self._lock:
            now = time.monotonic()
            measured = sum(1 for w in self._window if now - w <= 1.0)
            alive = self._thread is not None and self._thread.is_alive()
            age = now - self._last_end
            return LoopStats(
                self.rate_hz,
                float(measured),
                self.control.cycles,
                self._missed,
                self._last_us,
                self._state[0],
                self._diverged,
                self._fallbacks_before + self.control.fallback_count,
                impl=self.impl,
                alive=alive,
                stalled=alive and age > self.stall_s,
                heartbeat_age_s=age,
                fallen=self._fallen_at is not None,
                base_height=float(self._state[1][2]) if self.robot.floating_base else 0.0,
                **self._residuals(),
            )

    def _residuals(self) -> dict:
        # The closed-loop figures of a hybrid robot: what MuJoCo left open, what the
        # actuation loop's mapping left open.
        out = {}
        if isinstance(self.sim, ClosedLoopSimulation):
            out["loop_residual"] = self.sim.last_violation
        if isinstance(self.control, (ActuationLoop, ActuationTorqueLoop)):
            out["mapping_residual"] = self.control.mapping_residual
        return out

    def timing(self) -> dict:
        """The recent cycles' start lateness and compute time, oldest first.

        Returns:
            ``{"cycles": n, "lateness_s": (m,), "compute_s": (m,)}``: ``n`` cycles timed
            since start, the last ``m = min(n, TIMING_WINDOW)`` of them; lateness is how
            long after its deadline a cycle started (a missed deadline: over a period).
        """
        with self._lock:
            n = self._timed
            m = min(n, TIMING_WINDOW)
            idx = np.arange(n - m, n) % TIMING_WINDOW
            return {
                "cycles": n,
                "lateness_s": self._lateness[idx].copy(),
                "compute_s": self._compute[idx].copy(),
            }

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
            self._update_model(self.model, self._state[1], self._state[2])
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
            elif name not in SUPPORT_TASKS:
                task.weights = 0.0

    def _run(self) -> None:
        self.run()

    def run(self, wait: Callable[[float], object] | None = None) -> None:
        """Run cycles at the rate on the calling thread until :meth:`stop`.

        Args:
            wait: ``wait(seconds)`` between cycles, until the next deadline (0 when the
                loop is late); it may do other work meanwhile, as the loop process
                answers its commands there. Sleeping until stopped by default.
        """
        wait = self._stop.wait if wait is None else wait
        deadline = time.monotonic()
        while not self._stop.is_set():
            start = time.monotonic()
            self.cycle()
            now = time.monotonic()
            with self._lock:
                k = self._timed % TIMING_WINDOW
                self._lateness[k] = start - deadline
                self._compute[k] = now - start
                self._timed += 1
                self._last_end = now
                self._window.append(now)
                if len(self._window) > 2 * self.rate_hz:
                    del self._window[: len(self._window) - int(2 * self.rate_hz)]
            deadline += self.period
            if now > deadline + self.period:
                # More than a period late: count it and resynchronize instead of bursting.
                with self._lock:
                    self._missed += 1
                deadline = now
                wait(0.0)
                continue
            wait(max(0.0, deadline - time.monotonic()))

    def start(self) -> None:
        """Start the loop thread."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._last_end = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="live-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
