"""Composition: one :func:`build` turns a :class:`~wbc.spec.ControllerSpec` into a controller.

Building is separate from solving: :func:`build` makes the robot model, the tasks,
the scene (buffers allocated once), the solver and one binding per task with a
feedback law, and checks every name against the robot (``SpecError`` naming the
field). The result, a :class:`WholeBodyController`, computes a cycle
(:meth:`WholeBodyController.compute`) or is run on a simulation by the loop of its
scene's level (:meth:`WholeBodyController.make_loop`).
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from robots import Robot

from . import controllers
from .actuation.model import ActuationModel
from .actuation.tasks import CoMTask as ActuationCoMTask
from .bindings import (
    AccelerationFieldBinding,
    AccelerationLimitBinding,
    Binding,
    CartesianBinding,
    JointBinding,
    JointLimitBinding,
    PotentialFieldBinding,
)
from .com import CoMBinding, CoMTask
from .loop import ControlLoop, Loop
from .robot_model import RobotModel
from .scenes import SCENES
from .scenes.base import Scene
from .sim import Simulation
from .solvers import SOLVERS
from .solvers.base import Solver
from .spec import ControllerSpec, SpecError, TaskSpec
from .tasks import CartesianTask, JointTask, Task
from .torque_loop import TorqueLoop

__all__ = ["WholeBodyController", "build", "build_solver", "check_frames"]

#: where a field waits until its obstacle is placed (m, root frame)
PARKED_CENTER = (0.0, 0.0, -100.0)


@dataclass
class WholeBodyController:
    """A built controller: model, tasks, scene, solver and bindings of one spec.

    Attributes:
        spec: the spec it was built from.
        robot: the catalog robot.
        model: the robot model the scene and the bindings read.
        scene: the scene (owns the tasks).
        solver: the solver.
        tasks: task name -> task, in spec order.
        bindings: task name -> binding, for the tasks with a feedback law.
    """

    spec: ControllerSpec
    robot: Robot
    model: RobotModel
    scene: Scene
    solver: Solver
    tasks: dict[str, Task]
    bindings: dict[str, Binding] = field(default_factory=dict)

    @property
    def level(self) -> str:
        """``velocity`` or ``acceleration``: what the task references mean."""
        return self.scene.level

    def task(self, name: str) -> Task:
        """The task called ``name`` (``KeyError`` listing the tasks)."""
        return self.scene.task(name)

    def binding(self, name: str) -> Binding:
        """The binding of task ``name`` (``KeyError`` listing the bound tasks)."""
        try:
            return self.bindings[name]
        except KeyError:
            bound = ", ".join(self.bindings)
            raise KeyError(f"no controller on task {name!r}; bound: {bound}") from None

    def new_solver(self) -> Solver:
        """Replace the solver by a fresh one of the spec (no warm start); return it."""
        self.solver = build_solver(self.spec)
        return self.solver

    def update_references(self) -> list[str]:
        """Run every binding on the model's current state.

        Returns:
            The tasks whose controller output was not finite (they keep their last
            reference).
        """
        model, level = self.model, self.scene.level
        return [name for name, b in self.bindings.items() if not b.update(model, level)]

    def solve(self) -> np.ndarray:
        """Build this cycle's problem from the model and the tasks and solve it."""
        return self.solver.solve(self.scene.build_problem())

    def compute(self, q: np.ndarray, qd: np.ndarray | None = None) -> np.ndarray:
        """One cycle without a simulation: update the model, the references, solve.

        Returns:
            The solution (``q̇`` on velocity level; ``(q̈, τ, f)`` on torque level).
        """
        self.model.update(q, qd)
        self.update_references()
        return self.solve()

    def make_loop(self, sim: Simulation, rate_hz: float | None = None) -> Loop:
        """The loop of the scene's level on ``sim``: joint servos or torque mode."""
        rate = self.spec.rate_hz if rate_hz is None else rate_hz
        bindings = list(self.bindings.values())
        if self.scene.level == "velocity":
            return ControlLoop(sim, self.scene, self.solver, bindings, rate=rate)
        lp = self.spec.loop
        return TorqueLoop(sim, self.scene, self.solver, bindings, rate=rate, kp=lp.kp, kd=lp.kd)


def check_frames(spec: ControllerSpec, robot: Robot) -> None:
    """Refuse task and contact frames and joints that ``robot`` does not have.

    Raises:
        SpecError: naming the field, e.g. ``tasks[1].tip``.
    """
    if spec.robot != robot.name:
        raise SpecError("robot", f"the spec is for {spec.robot!r}, the robot is {robot.name!r}")
    model = robot.model

    def frame(path: str, name: str) -> None:
        try:
            robot.frame_id(name)
        except KeyError as err:
            raise SpecError(path, str(err.args[0])) from None

    def joints(path: str, names: Sequence[str], one_dof: bool) -> None:
        for j in names:
            if not model.existJointName(j):
                raise SpecError(
                    path,
                    f"{j!r} is not a joint of {robot.name!r}; actuated joints: "
                    f"{', '.join(robot.actuated_joints)}",
                )
            if one_dof and model.joints[model.getJointId(j)].nv != 1:
                raise SpecError(path, f"{j!r} is not a one-dof joint")

    for i, t in enumerate(spec.tasks):
        if t.type == "cartesian":
            for f in ("root", "tip", "ref_frame"):
                if getattr(t, f) is not None:
                    frame(f"tasks[{i}].{f}", getattr(t, f))
        elif t.type == "joint" and isinstance(t.joints, list):
            joints(f"tasks[{i}].joints", t.joints, True)
    for i, c in enumerate(spec.contacts):
        frame(f"contacts[{i}]", c)
    joints("locked_joints", spec.locked_joints, False)


def _parameters(cls) -> list[str]:
    """Keyword arguments of ``cls``'s constructor, those it passes on to a base included."""
    names: list[str] = []
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        params = inspect.signature(init).parameters.values()
        names += [p.name for p in params if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)]
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break
    skip = ("self", "model", "tasks")
    return [n for n in dict.fromkeys(names) if n not in skip]


def _kwargs(cls, path: str, given: dict, what: str) -> None:
    known = _parameters(cls)
    for k in given:
        if k not in known:
            raise SpecError(f"{path}.{k}", f"{what} has no setting {k!r}; settings: {known}")


def build_solver(spec: ControllerSpec) -> Solver:
    """A fresh solver of the spec.

    Raises:
        SpecError: a setting the solver does not take, or a bad value.
    """
    cls = SOLVERS[spec.solver.type]
    _kwargs(cls, "solver.settings", spec.solver.settings, f"solver {spec.solver.type!r}")
    try:
        return cls(**spec.solver.settings)
    except (TypeError, ValueError) as err:
        raise SpecError("solver.settings", str(err)) from None


def _task(i: int, t: TaskSpec, robot: Robot, model: RobotModel) -> Task:
    path = f"tasks[{i}]"
    try:
        if t.type == "cartesian":
            return CartesianTask(
                t.name, t.root, t.tip, t.ref_frame, t.weights, t.priority, t.activation
            )
        if t.type == "joint":
            joints = list(robot.actuated_joints) if t.joints == "actuated" else t.joints
            if isinstance(t.weights, list) and len(t.weights) != len(joints):
                raise SpecError(
                    f"{path}.weights", f"expected {len(joints)} values, got {len(t.weights)}"
                )
            return JointTask(t.name, joints, t.weights, t.priority, t.activation)
        # On an actuation-space model the CoM drift includes the loops' acceleration.
        cls = ActuationCoMTask if isinstance(model, ActuationModel) else CoMTask
        return cls(t.name, t.weights, t.priority, t.activation)
    except SpecError:
        raise
    except ValueError as err:
        # the task's checks start their message with the argument's name
        msg = str(err)
        name = msg.split(" ", 1)[0].rstrip(":")
        sub = name if name in ("weights", "activation", "priority") else ""
        raise SpecError(f"{path}.{sub}" if sub else path, msg) from None


def _scene(spec: ControllerSpec, model: RobotModel, tasks: list[Task]) -> Scene:
    s = spec.scene
    cls = SCENES[s.type]
    what = f"scene {s.type!r}"
    _kwargs(cls, "scene.settings", s.settings, what)
    params = _parameters(cls)
    kwargs = dict(s.settings)
    if "dt" in params and "dt" not in kwargs:
        kwargs["dt"] = 1.0 / spec.rate_hz
    if spec.contacts:
        if "contacts" not in params:
            raise SpecError("contacts", f"{what} takes no contacts")
        kwargs["contacts"] = list(spec.contacts)
    lim = spec.limits
    for name, arg in (
        ("position", "position_limits"),
        ("velocity", "velocity_limits"),
        ("gain", "limit_gain"),
        ("torque", "torque_limits"),
    ):
        value = getattr(lim, name)
        if value is None:
            continue
        if arg not in params:
            raise SpecError(f"limits.{name}", f"{what} has no {arg.replace('_', ' ')}")
        kwargs[arg] = value
    if spec.locked_joints:
        jw = np.ones(model.nv)
        pm = model.model
        for name in spec.locked_joints:
            j = pm.joints[pm.getJointId(name)]
            jw[j.idx_v : j.idx_v + j.nv] = 0.0
        kwargs["joint_weights"] = jw
    try:
        return cls(model, tasks, **kwargs)
    except KeyError as err:
        where = "contacts" if "contacts" in str(err) else "tasks"
        raise SpecError(where, str(err.args[0])) from None
    except (TypeError, ValueError) as err:
        raise SpecError("scene.settings", str(err)) from None


def _binding(i: int, t: TaskSpec, task: Task, level: str, model: RobotModel) -> Binding:
    c = t.controller
    path = f"tasks[{i}].controller"
    try:
        g = c.gains(level)
    except SpecError as err:
        raise SpecError(f"{path}.{err.field}", err.reason) from None
    robot = model.robot
    path = f"{path}.{level}"
    velocity = level == "velocity"
    try:
        if c.type == "pose":
            if velocity:
                ctrl = controllers.CartesianPositionController(
                    g.kp, 0.0 if g.kd is None else g.kd, g.max_output
                )
            else:
                ctrl = controllers.CartesianAccelerationController(g.kp, g.kd, g.max_output)
            return CartesianBinding(task, ctrl, model)
        if c.type == "joint":
            n = task.dim
            if velocity:
                ctrl = controllers.JointPositionController(
                    n, g.kp, 0.0 if g.kd is None else g.kd, g.max_output
                )
            else:
                ctrl = controllers.JointAccelerationController(n, g.kp, g.kd, g.max_output)
            target = robot.q0[task.q_indices] if c.target == "default" else None
            return JointBinding(task, ctrl, model, target=target)
        if c.type == "com":
            return CoMBinding(
                task, controllers.CoMPositionController(g.kp, g.kd, g.max_output), model
            )
        if c.type == "field":
            ctrl = controllers.RadialPotentialField(
                g.kp, g.influence_distance, g.alpha, g.max_output
            )
            center = PARKED_CENTER if c.center is None else c.center
            if velocity:
                return PotentialFieldBinding(task, ctrl, model, center=center)
            return AccelerationFieldBinding(task, ctrl, model, center=center, damping=g.damping)
        lo, hi = _joint_limits(robot, task.joints)
        ctrl = controllers.JointLimitAvoidance(
            lo, hi, g.kp, g.influence_distance, g.alpha, g.max_output
        )
        if velocity:
            return JointLimitBinding(task, ctrl, model)
        return AccelerationLimitBinding(task, ctrl, model, kv=g.kv)
    except ValueError as err:
        raise SpecError(path, str(err)) from None


def _joint_limits(robot: Robot, joints: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = robot.position_limits
    index = {j: k for k, j in enumerate(robot.actuated_joints)}
    missing = [j for j in joints if j not in index]
    if missing:
        raise ValueError(f"joint_limits need actuated joints; not actuated: {missing}")
    k = [index[j] for j in joints]
    return lo[k], hi[k]


def build(
    spec: ControllerSpec,
    robot: Robot,
    model: RobotModel | None = None,
    extra_tasks: Sequence[Task] = (),
) -> WholeBodyController:
    """Build the controller of ``spec`` on ``robot``.

    Args:
        spec: the controller spec.
        robot: the catalog robot it names.
        model: the robot model to read (its state sets the bindings' initial
            setpoints and, for torque-level scenes, the contact anchors); default a new
            one at the robot's default posture.
        extra_tasks: tasks that are not data, appended to the scene after the spec's
            (e.g. :class:`~wbc.tasks.AvoidanceTask`, whose point moves every cycle);
            the caller sets their references.

    Returns:
        The built controller; nothing is solved yet.

    Raises:
        SpecError: an unknown frame or joint, a setting the scene or solver does not
            take, a missing gain block for the scene's level, a bad value — naming the
            field.
    """
    check_frames(spec, robot)
    if model is None:
        model = _model_for(spec, robot)
    tasks = [_task(i, t, robot, model) for i, t in enumerate(spec.tasks)]
    scene = _scene(spec, model, [*tasks, *extra_tasks])
    solver = build_solver(spec)
    bindings = {}
    for i, (t, task) in enumerate(zip(spec.tasks, tasks, strict=True)):
        if t.controller is not None:
            bindings[t.name] = _binding(i, t, task, scene.level, model)
    by_name = {t.name: t for t in [*tasks, *extra_tasks]}
    return WholeBodyController(spec, robot, model, scene, solver, by_name, bindings)


def _model_for(spec: ControllerSpec, robot: Robot) -> RobotModel:
    if spec.scene.type.startswith("actuation_"):
        return ActuationModel(robot)
    return RobotModel(robot)
