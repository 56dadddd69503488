"""Dual-arm task families on ``dual_panda`` (section 4.5.3, table 4.2).

Task frames ``base``, ``left_hand``, ``right_hand`` (thesis: Base, Left EE,
Right EE; three pairs, M = 18). Every held object is a free MuJoCo body welded to
the hands that grasp it.

Grasp orientations follow the Panda's wrist. Its joint 6 bends the hand
only one way (range −0.02…3.75 rad), so a hand pointing straight forward at
table height needs joint 6 past its limit, unless the forearm comes in from the
side with joint 5 twisted. A hand pointing straight down is no option either: it
is a rotation by π relative to the base, where the so(3) vector of (4.3) flips
sign. Hence:

* Rotate Object grasps with the approach axis forward (:data:`FORWARD`). That
  is the axis the object turns about, so the 90° turn is a roll of the last
  joint. The object is held at chest height (1.30–1.33 m, 0.22–0.25 m above the
  shoulders), where a forward-pointing hand keeps every joint ≥ 0.3 rad inside
  its range, wherever it is across the robot's width.
* HRC holds the board's near corners with the approach axes inward and 45° down
  (:data:`SIDE`), Assembly its parts with the approach axis forward and 45° down
  (:data:`GRASP`), both at table height 0.45–0.5 m ahead of the shoulders.

A resting arm holds its hand still with its family's grasp orientation
(:data:`FORWARD_REST`, :data:`SIDE_REST`, :data:`REST`). Each family starts from
a ready posture of the arms near its starts (``posture``).

* **Rotate Object** (R11…R42): the object (width 0.30–0.50 m) is carried from a
  random start in front of the robot to a fixed goal and turned by 90° about
  the forward axis like a steering wheel, clockwise (seen by the robot) or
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
#: hand orientation in the frame of a turned object, per turning direction (approach axis
#: forward, along the turn). Rolled about the approach axis, the base→hand rotation
#: could near π during the turn, where its so(3) vector flips sign; unrolled, the left
#: hand's last joint would leave its range in a clockwise turn. So the left hand is
#: rolled by −90° for an anticlockwise turn and by −0.5 rad for a clockwise one: both
#: last joints stay ≥ 0.2 rad inside their ±2.90 rad range, and the rotation from the
#: base at most 2.17 rad (acw) and 2.48 rad (cw) away from the identity.
FORWARD = {
    "cw": {"left_hand": roty(np.pi / 2) @ rotz(-0.5), "right_hand": roty(np.pi / 2)},
    "acw": {"left_hand": roty(np.pi / 2) @ rotz(-np.pi / 2), "right_hand": roty(np.pi / 2)},
}
#: hand orientation in a carried object's frame (approach axis forward and 45° down; a
#: rotation by 2.36 rad from the base, 2.42 at most with the tilts and turns drawn)
GRASP = roty(3 * np.pi / 4)
#: hand orientation in the board's frame (HRC): the approach axis inward and 45° down,
#: a rotation about the forward axis only, so the person's roll of the board adds to the
#: roll of the base→hand rotation vector alone (2.36 rad from the identity, ±0.35 with
#: the tilt; π/2 between the hands)
SIDE = {"left_hand": rotx(3 * np.pi / 4), "right_hand": rotx(-3 * np.pi / 4)}
#: world poses of resting hands in HRC (every joint can be ≥ 0.89 rad inside its range)
SIDE_REST = {
    "left_hand": pin.SE3(SIDE["left_hand"], np.array([0.50, 0.30, 1.05])),
    "right_hand": pin.SE3(SIDE["right_hand"], np.array([0.50, -0.30, 1.05])),
}
#: world poses of resting hands (Assembly)
REST = {
    "left_hand": pin.SE3(GRASP, np.array([0.50, 0.30, 1.05])),
    "right_hand": pin.SE3(GRASP, np.array([0.50, -0.30, 1.05])),
}
#: world poses of resting hands in Rotate Object: forward and unrolled, 0.15 m outside the
#: widest object's end; the rotation between the hands then stays ≤ 2.07 rad while the
#: other hand turns
FORWARD_REST = {
    "left_hand": pin.SE3(roty(np.pi / 2), np.array([0.40, 0.45, 1.35])),
    "right_hand": pin.SE3(roty(np.pi / 2), np.array([0.40, -0.45, 1.35])),
}


def _arm_posture(left: tuple[float, ...], right: tuple[float, ...]) -> dict[str, float]:
    """Return the ready posture of both Panda arms (joints 1…7 of each, rad)."""
    return {
        **{f"left_panda_joint{i + 1}": a for i, a in enumerate(left)},
        **{f"right_panda_joint{i + 1}": a for i, a in enumerate(right)},
    }


# Ready postures, near each family's starts. Rotate Object's maximizes the smallest
# distance of the seven arm joints to their limits with the hand at the middle of the
# starts (SLSQP from 40 random seeds; the right arm mirrors the left). The others are
# where the reach ends when it goes back along the path of a mean demonstration
# from its goal to its start: a branch of the arms' inverse kinematics (elbow swivel,
# wrist flip) that the whole motion can follow. From the default posture (hand pointing
# down), or from a posture good at the start only, the reach lands on a branch where the
# motion runs joint 2, 4, 5 or 6 into its limit.
#: hands forward at (0.52, ±0.20, 1.30) m, the left one rolled by −90°: every joint ≥ 0.59
#: rad inside, the last ones ≥ 2.6
FORWARD_POSTURE = _arm_posture(
    (-1.00, -0.59, 0.58, -2.41, 2.31, 2.48, 0.28), (1.00, -0.59, -0.58, -2.41, -2.31, 2.48, -0.28)
)
#: hands at the near edge of the board at its mean start: every joint ≥ 0.66 rad inside
HRC_POSTURE = _arm_posture(
    (1.33, -1.10, -1.26, -2.29, -1.71, 1.28, 1.24), (-1.53, -0.64, 1.20, -2.30, 1.23, 1.42, 0.03)
)
#: hands at the mean starts of tube and connector: every joint ≥ 0.39 rad inside
ASSEMBLY_POSTURE = _arm_posture(
    (0.85, -0.83, -1.16, -2.67, -1.53, 2.73, -1.47), (1.41, -1.24, -1.16, -2.69, -1.80, 2.06, -1.13)
)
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
        **{
            f"R1{i + 1}": {"width": w, "direction": "cw", "arms": "both"}
            for i, w in enumerate((0.30, 0.35, 0.40, 0.45, 0.50))
        },
        **{
            f"R2{i + 1}": {"width": w, "direction": "acw", "arms": "both"}
            for i, w in enumerate((0.30, 0.35, 0.40, 0.45, 0.50))
        },
        "R31": {"width": 0.50, "direction": "acw", "arms": "left"},
        "R32": {"width": 0.50, "direction": "cw", "arms": "left"},
        "R41": {"width": 0.50, "direction": "cw", "arms": "right"},
        "R42": {"width": 0.50, "direction": "acw", "arms": "right"},
    }
    descriptions = {
        cid: (
            f"Rotate obj. {c['width']:.2f}m "
            + ("" if c["arms"] == "both" else f"{c['arms']} arm ")
            + ("clockwise" if c["direction"] == "cw" else "anticlockwise")
        )
        for cid, c in contexts.items()
    }
    posture = FORWARD_POSTURE
    objects = tuple(
        ObjectSpec(f"object_{int(round(w * 100))}", (0.03, w / 2, 0.03), 0.4, HANDS, rigid=True)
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
        goal_c = np.array([0.58, 0.0, 1.33])
        start_c = np.array([0.52, 0.0, 1.30]) + _uniform(rng, (0.05, 0.05, 0.03))
        grip = FORWARD[context["direction"]]
        ends = {
            "left_hand": pin.SE3(grip["left_hand"], np.array([0.0, w / 2, 0.0])),
            "right_hand": pin.SE3(grip["right_hand"], np.array([0.0, -w / 2, 0.0])),
        }
        if arms == "both":
            grasps, holds = ends, {}
        else:
            hand = f"{arms}_hand"
            other = "right_hand" if arms == "left" else "left_hand"
            grasps, holds = {hand: ends[hand]}, {other: FORWARD_REST[other]}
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
        "H11": "HRC no tilt",
        "H12": "HRC with tilt",
        "H21": "HRC no tilt left arm",
        "H22": "HRC with tilt left arm",
        "H31": "HRC no tilt right arm",
        "H32": "HRC with tilt right arm",
    }
    posture = HRC_POSTURE
    objects = (
        ObjectSpec("board", (0.30, 0.22, 0.01), 1.0, HANDS, rgba=(0.6, 0.6, 0.7, 1.0), rigid=True),
    )

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Carry the board sideways and up; roll it by a random angle when allowed."""
        arms = context["arms"]
        # Board centre ahead of the hands: the robot holds the near edge at arm's length.
        start_c = np.array([0.74, -0.10, 1.08]) + _uniform(rng, (0.05, 0.05, 0.03))
        goal_c = np.array([0.76, 0.12, 1.16])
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
        sides = {
            "left_hand": pin.SE3(SIDE["left_hand"], edge + [0.0, 0.18, 0.0]),
            "right_hand": pin.SE3(SIDE["right_hand"], edge + [0.0, -0.18, 0.0]),
        }
        if arms == "both":
            grasps, holds = sides, {}
        else:
            # One arm holds its own side of the edge: reaching for the middle would
            # take the hand 0.45 m across, past the wrist's range.
            hand = f"{arms}_hand"
            other = "right_hand" if arms == "left" else "left_hand"
            grasps, holds = {hand: sides[hand]}, {other: SIDE_REST[other]}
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
    posture = ASSEMBLY_POSTURE
    objects = (
        ObjectSpec(
            "tube", (0.12, 0.02, 0.02), 0.3, ("left_hand",), rgba=(0.3, 0.6, 0.9, 1.0), rigid=True
        ),
        ObjectSpec(
            "connector",
            (0.04, 0.03, 0.03),
            0.2,
            ("right_hand",),
            rgba=(0.9, 0.3, 0.3, 1.0),
            rigid=True,
        ),
    )

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Bring both parts from random starts to the joining pose."""
        arms = context["arms"]
        joint = np.array([0.45, 0.0, 1.12])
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
                np.array([0.47, y, 1.08]) + _uniform(rng, (0.05, 0.05, 0.04)),
            )

            def path(s: float, start=start, goal=goal) -> pin.SE3:
                return interpolate_pose(start, goal, s, lift=0.04)

            grasp = pin.SE3(goal.rotation.T @ GRASP, np.zeros(3))
            carriers.append(Carrier(path, {hand: grasp}, body))
        return Plan(carriers, holds, duration=2.5)
