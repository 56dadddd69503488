"""Dual-arm task families on ``dual_panda`` (section 4.5.3, table 4.2).

Task frames ``base``, ``left_hand``, ``right_hand`` (thesis: Base, Left EE,
Right EE; three pairs, M = 18). Every held object is a free MuJoCo body welded to
the hands that grasp it. The hands grasp with their approach axis pointing
forward (``R_y(90°)``): a hand pointing straight down is a rotation by π relative
to the base, where the so(3) vector of (4.3) flips sign. A resting arm holds its
hand at a rest pose with the same orientation.

* **Rotate Object** (R11…R42): the object (width 0.30–0.50 m) is carried from a
  random start near the robot to a fixed goal and turned by 90° about the
  forward axis like a steering wheel, clockwise (seen by the robot) or
  anticlockwise, with both hands at its ends or one hand at one end while the
  other arm rests.
* **Human-Robot Collaboration** (H11…H32): a bulky board is carried sideways and
  up together with a person; with *allow tilt* the person rolls it by a random
  angle of up to ±20° on the way, otherwise it stays level.
* **Assembly** (A11…A31): the left hand brings a tube, the right hand a connector
  from random starts to the joining pose in front of the robot; with one arm the
  other part waits in a fixture at that pose.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from ..context import ContextSchema, ContextVariable
from .base import Carrier, ObjectSpec, Plan, TaskFamily, interpolate_pose, rotx, roty, rotz

__all__ = ["Assembly", "HumanRobotCollaboration", "RotateObject"]

FRAMES = ("base", "left_hand", "right_hand")
HANDS = ("left_hand", "right_hand")
#: hand orientation in a grasped object's frame (approach axis forward)
GRASP = roty(np.pi / 2)
#: world poses of resting hands
REST = {
    "left_hand": pin.SE3(GRASP, np.array([0.30, 0.32, 0.98])),
    "right_hand": pin.SE3(GRASP, np.array([0.30, -0.32, 0.98])),
}
ARMS = ContextVariable("arms", "categorical", categories=("both", "left", "right"))


def _uniform(rng: np.random.Generator, half: tuple[float, ...]) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, len(half)) * np.asarray(half)


def _arm_flags(arms: str) -> tuple[int, int]:
    return {"both": (1, 1), "left": (1, 0), "right": (0, 1)}[arms]


class RotateObject(TaskFamily):
    """Rotate an object by 90° (table 4.2, R11…R42; C = 4 with the arm one-hot of 3).

    Context: ``width`` (m, 0.30–0.50), ``direction`` (cw | acw), ``arms``
    (both | left | right).
    """

    name = "rotate_object"
    robot_name = "dual_panda"
    frames = FRAMES
    hands = HANDS
    schema = ContextSchema(
        (
            ContextVariable("width", "real", "m", (0.25, 0.55)),
            ContextVariable("direction", "categorical", categories=("cw", "acw")),
            ARMS,
        )
    )
    contexts = {
        **{f"R1{i + 1}": {"width": w, "direction": "cw", "arms": "both"}
           for i, w in enumerate((0.30, 0.35, 0.40, 0.45, 0.50))},
        **{f"R2{i + 1}": {"width": w, "direction": "acw", "arms": "both"}
           for i, w in enumerate((0.30, 0.35, 0.40, 0.45, 0.50))},
        "R31": {"width": 0.50, "direction": "acw", "arms": "left"},
        "R32": {"width": 0.50, "direction": "cw", "arms": "left"},
        "R41": {"width": 0.50, "direction": "cw", "arms": "right"},
        "R42": {"width": 0.50, "direction": "acw", "arms": "right"},
    }  # fmt: skip
    descriptions = {
        cid: (f"Rotate obj. {c['width']:.2f}m "
              + ("" if c["arms"] == "both" else f"{c['arms']} arm ")
              + ("clockwise" if c["direction"] == "cw" else "anticlockwise"))
        for cid, c in contexts.items()
    }  # fmt: skip
    objects = tuple(
        ObjectSpec(f"object_{int(round(w * 100))}", (0.03, w / 2, 0.03), 0.4, HANDS)
        for w in (0.30, 0.35, 0.40, 0.45, 0.50)
    )

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Carry the object from a random start to the goal, turning it by ±90°."""
        w = float(context["width"])
        sign = -1.0 if context["direction"] == "cw" else 1.0
        arms = context["arms"]
        # One arm does its half of the two-arm motion: it holds the object at its
        # end, the object turns about its centre as before, the other arm rests.
        goal_c = np.array([0.45, 0.0, 1.10])
        start_c = np.array([0.36, 0.0, 0.98]) + _uniform(rng, (0.05, 0.05, 0.03))
        ends = {"left_hand": pin.SE3(GRASP, np.array([0.0, w / 2, 0.0])),
                "right_hand": pin.SE3(GRASP, np.array([0.0, -w / 2, 0.0]))}
        if arms == "both":
            grasps, holds = ends, {}
        else:
            hand = f"{arms}_hand"
            other = "right_hand" if arms == "left" else "left_hand"
            grasps, holds = {hand: ends[hand]}, {other: REST[other]}
        yaw0 = float(rng.uniform(-0.12, 0.12))
        start = pin.SE3(rotz(yaw0), start_c)
        goal = pin.SE3(rotx(sign * np.pi / 2), goal_c)
        body = self.object_for_width(w)

        def path(s: float) -> pin.SE3:
            return interpolate_pose(start, goal, s, lift=0.05)

        return Plan([Carrier(path, grasps, body)], holds, duration=3.0)

    def object_for_width(self, width: float) -> str:
        """Return the name of the object body closest to ``width`` (m)."""
        return min(self.objects, key=lambda o: abs(2 * o.half_size[1] - width)).name


class HumanRobotCollaboration(TaskFamily):
    """Carry a bulky board together with a person (table 4.2, H11…H32).

    Context: ``tilt`` (no | yes; thesis "allow tilt"), ``arms`` (both | left | right).
    """

    name = "hrc_carry"
    robot_name = "dual_panda"
    frames = FRAMES
    hands = HANDS
    schema = ContextSchema(
        (
            ContextVariable("tilt", "categorical", categories=("no", "yes")),
            ARMS,
        )
    )
    contexts = {
        "H11": {"tilt": "no", "arms": "both"},
        "H12": {"tilt": "yes", "arms": "both"},
        "H21": {"tilt": "no", "arms": "left"},
        "H22": {"tilt": "yes", "arms": "left"},
        "H31": {"tilt": "no", "arms": "right"},
        "H32": {"tilt": "yes", "arms": "right"},
    }
    descriptions = {
        "H11": "HRC no tilt", "H12": "HRC with tilt",
        "H21": "HRC no tilt left arm", "H22": "HRC with tilt left arm",
        "H31": "HRC no tilt right arm", "H32": "HRC with tilt right arm",
    }  # fmt: skip
    objects = (ObjectSpec("board", (0.30, 0.22, 0.01), 1.0, HANDS, rgba=(0.6, 0.6, 0.7, 1.0)),)

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Carry the board sideways and up; roll it by a random angle when allowed."""
        arms = context["arms"]
        # Board centre ahead of the hands: the robot holds the near edge at arm's length.
        start_c = np.array([0.62, -0.10, 0.96]) + _uniform(rng, (0.05, 0.05, 0.03))
        goal_c = np.array([0.64, 0.12, 1.04])
        yaw0 = float(rng.uniform(-0.1, 0.1))
        roll = float(rng.uniform(-0.35, 0.35)) if context["tilt"] == "yes" else 0.0
        start = pin.SE3(rotz(yaw0), start_c)
        goal = pin.SE3(np.eye(3), goal_c)

        def path(s: float) -> pin.SE3:
            base = interpolate_pose(start, goal, s, lift=0.03)
            # The person rolls the board about its long (x) axis while walking.
            tilt = roll * s * s * (3.0 - 2.0 * s)
            c, sn = np.cos(tilt), np.sin(tilt)
            rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -sn], [0.0, sn, c]])
            return pin.SE3(base.rotation @ rx, base.translation)

        edge = np.array([-0.28, 0.0, 0.0])  # the robot holds the near edge
        if arms == "both":
            grasps = {
                "left_hand": pin.SE3(GRASP, edge + [0.0, 0.18, 0.0]),
                "right_hand": pin.SE3(GRASP, edge + [0.0, -0.18, 0.0]),
            }
            holds = {}
        else:
            hand = f"{arms}_hand"
            grasps = {hand: pin.SE3(GRASP, edge)}
            other = "right_hand" if arms == "left" else "left_hand"
            holds = {other: REST[other]}
        return Plan([Carrier(path, grasps, "board")], holds, duration=3.0)


class Assembly(TaskFamily):
    """Join a tube and a connector (table 4.2, A11…A31). Context: ``arms``."""

    name = "assembly"
    robot_name = "dual_panda"
    frames = FRAMES
    hands = HANDS
    schema = ContextSchema((ARMS,))
    contexts = {
        "A11": {"arms": "both"},
        "A21": {"arms": "left"},
        "A31": {"arms": "right"},
    }
    descriptions = {"A11": "Assembly", "A21": "Assembly left arm", "A31": "Assembly right arm"}
    objects = (
        ObjectSpec("tube", (0.12, 0.02, 0.02), 0.3, ("left_hand",), rgba=(0.3, 0.6, 0.9, 1.0)),
        ObjectSpec(
            "connector", (0.04, 0.03, 0.03), 0.2, ("right_hand",), rgba=(0.9, 0.3, 0.3, 1.0)
        ),
    )

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Bring both parts from random starts to the joining pose."""
        arms = context["arms"]
        joint = np.array([0.45, 0.0, 1.00])
        # Tube axis along y: the tube's right end enters the connector.
        left_goal = pin.SE3(rotz(-np.pi / 2), joint + [0.0, 0.10, 0.0])
        right_goal = pin.SE3(rotz(np.pi / 2), joint + [0.0, -0.06, 0.0])
        carriers = []
        holds = {}
        for hand, goal, body, y in (
            ("left_hand", left_goal, "tube", 0.28),
            ("right_hand", right_goal, "connector", -0.28),
        ):
            active = arms == "both" or hand.startswith(arms)
            if not active:
                holds[hand] = REST[hand]
                continue
            start = pin.SE3(
                rotz(float(rng.uniform(-0.25, 0.25))) @ goal.rotation,
                np.array([0.36, y, 0.93]) + _uniform(rng, (0.05, 0.05, 0.04)),
            )

            def path(s: float, start=start, goal=goal) -> pin.SE3:
                return interpolate_pose(start, goal, s, lift=0.04)

            grasp = pin.SE3(goal.rotation.T @ GRASP, np.zeros(3))
            carriers.append(Carrier(path, {hand: grasp}, body))
        return Plan(carriers, holds, duration=2.5)
