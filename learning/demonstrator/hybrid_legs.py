"""Squat on a floating-base series-parallel hybrid robot, demonstrated with torque-level TSID.

The teacher lowers the pelvis of ``hybrid_ankle_legs`` (two legs on RH5-like parallel
ankles, thesis fig. 6.6) by a depth, the context, and holds it there; the feet stay on
the floor. :class:`HybridLegsDemonstrator` performs it with the controller the live
studio runs on this robot: the ``actuation_tsid`` scene (6.3, 6.5) on actuator
forces through the closed loops (:class:`~wbc.actuation.torque_loop.ActuationTorqueLoop`),
on MuJoCo with the loops projected closed after every step
(:class:`~wbc.actuation.ClosedLoopSimulation`). The CoM holds its ground projection
over the feet, the pelvis task takes the teacher's height (and holds its orientation),
the soles are rigid contacts with friction.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

import robots
from robots.hybrid import ClosedLoopKinematics, HybridRobot
from wbc.actuation import ClosedLoopSimulation
from wbc.actuation.torque_loop import ActuationTorqueLoop, limit_influence
from wbc.composition import build
from wbc.spec import ControllerSpec

from ..context import ContextSchema, ContextVariable
from .base import Carrier, Plan, TaskFamily, interpolate_pose
from .runner import CONTROL_HZ, Demonstrator, build_world
from .teacher import Teacher

__all__ = ["HybridLegsDemonstrator", "HybridLegsSquat", "is_hybrid_legs", "legs_spec"]

#: squat depths of the named contexts (m below the standing pelvis)
DEPTHS = (0.02, 0.035, 0.05, 0.065, 0.08)
#: P gain of the pelvis and CoM tasks (1/s²), as the live loop's support tasks
KP = 100.0
#: weight of the faint posture (P gain 1/s²), as the live loop's: it only resolves the
#: legs' redundancy (at 0.1 it held a 10 cm squat 4 cm short of its depth)
POSTURE_WEIGHT = 1e-3


def is_hybrid_legs(robot_name: str) -> bool:
    """Whether ``robot_name`` is a floating-base catalog robot with kinematic loops.

    Raises:
        KeyError: unknown robot.
    """
    robot = robots.load(robot_name)
    return isinstance(robot, HybridRobot) and bool(robot.loops) and bool(robot.floating_base)


def legs_spec(robot, rate_hz: float = CONTROL_HZ) -> ControllerSpec:
    """The squat controller of the demonstrator (``actuation_tsid`` + ``qp``).

    The pelvis (``pelvis``: height and orientation, weight 5, as the live loop holds it)
    follows the teacher; the CoM keeps its ground projection (weight 10); a faint
    posture resolves the legs' redundancy, and joint-limit avoidance keeps the
    ankle actuators inside their strokes (influence
    :data:`~wbc.actuation.torque_loop.STROKE_INFLUENCE` of the stroke, 0.15 rad on the
    revolute joints). The soles are rigid contacts with friction.
    """
    limits = {"kp": 1.0, "influence_distance": limit_influence(robot), "kv": 20.0}
    actuated = {"joints": "actuated"}
    pelvis = {"root": "world", "tip": "pelvis", "ref_frame": "world"}
    tasks = [
        _task("pelvis", "cartesian", [0.0, 0.0, 5.0, 5.0, 5.0, 5.0], "pose", {"kp": KP}, pelvis),
        _task("com", "com", [10.0, 10.0, 0.0], "com", {"kp": KP}),
        _task("posture", "joint", POSTURE_WEIGHT, "joint", {"kp": 1.0}, actuated, "default"),
        _task("limits", "joint", 20.0, "joint_limits", limits, actuated),
    ]
    return ControllerSpec.from_dict(
        {
            "robot": robot.name,
            "rate_hz": rate_hz,
            "tasks": tasks,
            "contacts": list(robot.contact_frames),
            "scene": {"type": "actuation_tsid"},
            "solver": {"type": "qp"},
        }
    )


def _task(name, kind, weights, controller, gains, fields=None, target=None) -> dict:
    """One task of a spec with an acceleration-level controller of ``gains``."""
    ctrl = {"type": controller, "acceleration": gains}
    if target is not None:
        ctrl["target"] = target
    return {"name": name, "type": kind, "weights": weights, "controller": ctrl, **(fields or {})}


class HybridLegsSquat(TaskFamily):
    """Squat: lower the pelvis by ``depth`` and hold it, feet flat on the floor.

    The recorded pair is ``world → pelvis``; contexts S1–S5 are depths of 2–8 cm (with
    the pelvis upright the ankle actuators reach the end of their strokes near 14 cm,
    and their limit avoidance acts in the last few millimetres).
    """

    frames = ("world", "pelvis")
    hands = ("pelvis",)

    def __init__(self, robot_name: str = "hybrid_ankle_legs"):
        if not is_hybrid_legs(robot_name):
            raise ValueError(f"robot: {robot_name!r} is not a floating-base hybrid robot")
        self.name = f"squat@{robot_name}"
        self.robot_name = robot_name
        self.schema = ContextSchema(
            (ContextVariable("depth", "real", "m", (DEPTHS[0], DEPTHS[-1])),)
        )
        self.contexts = {f"S{i + 1}": {"depth": d} for i, d in enumerate(DEPTHS)}
        self.descriptions = {
            cid: f"Squat {100 * c['depth']:.0f}cm" for cid, c in self.contexts.items()
        }

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """The pelvis from standing straight down by ``depth`` (m); 1.6–2.4 s."""
        start = home["pelvis"]
        goal = pin.SE3(start.rotation, start.translation - [0.0, 0.0, float(context["depth"])])
        return Plan(
            [Carrier(lambda s: interpolate_pose(start, goal, s), {"pelvis": pin.SE3.Identity()})],
            duration=float(rng.uniform(1.6, 2.4)),
        )


class _Standing:
    """What :meth:`Demonstrator.perform` asks of a floating base's standing controller."""

    def __init__(self, demonstrator: HybridLegsDemonstrator):
        self._d = demonstrator
        self.hand_bindings = demonstrator.bindings

    def hold(self, q: np.ndarray, com_xy) -> None:
        """Hold the pelvis pose and posture of ``q`` and the CoM over ``com_xy`` (m, world)."""
        d = self._d
        model = d.model
        model.update_actuators(q[d.robot.actuated_q], q_guess=q)
        com = model.com().copy()
        com[:2] = com_xy
        d.com_binding.set_target(position=com, velocity=np.zeros(3))
        d.bindings["pelvis"].set_target(pose=model.frame_pose("pelvis"), twist=np.zeros(6))
        d.posture.set_target(q=q[d.robot.actuated_q])


class HybridLegsDemonstrator(Demonstrator):
    """A :class:`~.runner.Demonstrator` that stands a hybrid robot with actuation-space TSID.

    Args:
        family: a :class:`HybridLegsSquat`.
        teacher: as :class:`~.runner.Demonstrator`.

    Raises:
        ValueError: the family's robot is not a floating-base hybrid robot.
    """

    def __init__(self, family: HybridLegsSquat, teacher: Teacher | None = None):
        if not is_hybrid_legs(family.robot_name):
            raise ValueError(f"robot: {family.robot_name!r} is not a floating-base hybrid robot")
        # Not the base initializer: its velocity-level start-pose controller and the
        # humanoid standing controller need frames and joints these legs lack.
        self.family = family
        self.teacher = teacher or Teacher()
        self.robot = robot = robots.load(family.robot_name)
        self.floating = True
        self.world = build_world(robot, family)
        self.sim = ClosedLoopSimulation(robot, model=self.world)
        self.kin = ClosedLoopKinematics(robot)
        self.wbc = build(legs_spec(robot), robot)
        self.model = self.wbc.model
        self.scene = self.wbc.scene
        b = self.wbc.bindings
        self.hand_tasks = {"pelvis": self.wbc.tasks["pelvis"]}
        self.bindings = {"pelvis": b["pelvis"]}
        self.track = self.bindings
        self.posture = b["posture"]
        self.limits = b["limits"]
        self.com_task = self.wbc.tasks["com"]
        self.com_binding = b["com"]
        self.standing = _Standing(self)
        self.q_ready = self.kin.forward(robot.q0[robot.actuated_q], robot.q0).q
        self.home = self.hand_poses(self.q_ready)
        self.home_com = self._com(self.q_ready)
        self.loop = self.make_loop()

    def make_loop(self) -> ActuationTorqueLoop:
        """The actuation torque loop with a fresh solver (see :meth:`Demonstrator.make_loop`)."""
        self.wbc.new_solver()
        bindings = list(self.wbc.bindings.values())
        return ActuationTorqueLoop(self.sim, self.scene, self.wbc.solver, bindings, CONTROL_HZ)

    def reach(self, targets: dict[str, pin.SE3], iterations: int = 0, tol: float = 1e-9):
        """The start configuration: the squat starts standing in the default posture.

        Raises:
            ValueError: a plan whose pelvis does not start at the standing pose.
        """
        err = pin.log6(self.home["pelvis"].actInv(targets["pelvis"])).vector
        if float(np.abs(err).max()) > tol:
            raise ValueError("plan: the squat starts from the standing pelvis pose")
        return self.q_ready.copy()

    def attach_objects(self, plan: Plan) -> None:
        """Nothing to attach; MuJoCo's loop equalities stay active (they carry the ankles)."""
