"""Rotate Panel on any humanoid of the catalog, its workspace scaled to the robot.

The humanoid families of table 4.3 (:mod:`.humanoid`) are written for g1. This one
runs Rotate Panel on another standing humanoid given its spec (the task frames
``world``, ``pelvis``, ``left_hand``, ``right_hand`` and the sole and torso frames
of the standing controller): every distance is g1's scaled by the robot's pelvis
height, and the grasps' half distance is a fraction of the hands' half distance in
the default posture. As on g1 the forearms point forward, along the turning axis, so
the turn is mostly a forearm roll: each grasp is the default hand orientation turned
by the smallest rotation that takes its forearm (elbow to hand) onto the forward
axis. A grasp in the panel's axes alone, as g1's, would twist another robot's wrists
into their limits, since hand frames differ from robot to robot (Talos's grippers
are not even mirror images). The turning angles are the robot's own: Talos's
shoulders do not roll inwards past the vertical: past 30° the upper hand is at the
edge of its reach, and its demonstrations end centimetres apart.

Family names carry the robot: ``rotate_panel@talos`` (:func:`learning.demonstrator.family`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from ..context import ContextSchema, ContextVariable
from .base import Carrier, ObjectSpec, Plan, interpolate_pose, rotx
from .humanoid import RotatePanel

__all__ = ["HUMANOID_FAMILIES", "ScaledRotatePanel", "humanoid_family"]

#: g1's pelvis height in its default posture (m): the unit of :mod:`.humanoid`'s distances
G1_PELVIS_HEIGHT = 0.783
#: half distance between the grasps, as a fraction of the default hands' half distance
GRIP_FRACTION = 0.5
#: the elbow of a hand: the first joint up its chain this far from the hand (m)
FOREARM_LENGTH = 0.15
#: turning angles (rad) of the contexts R?1 and R?2 per robot (g1's in :mod:`.humanoid`)
ANGLES = {"talos": (0.2618, 0.5236)}


def _forward_grasp(robot, data, hand: str) -> np.ndarray:
    """The hand's default orientation turned so its forearm points forward (world x)."""
    model = robot.model
    fid = robot.frame_id(hand)
    p = data.oMf[fid].translation
    j = model.frames[fid].parentJoint
    while j > 0 and np.linalg.norm(data.oMi[j].translation - p) < FOREARM_LENGTH:
        j = model.parents[j]
    axis = (p - data.oMi[j].translation) / np.linalg.norm(p - data.oMi[j].translation)
    normal = np.cross(axis, [1.0, 0.0, 0.0])
    sin, cos = float(np.linalg.norm(normal)), float(axis[0])
    turn = pin.exp3(normal / sin * np.arctan2(sin, cos)) if sin > 1e-9 else np.eye(3)
    return turn @ data.oMf[fid].rotation


class ScaledRotatePanel(RotatePanel):
    """Rotate Panel (table 4.3, C = 3) on the humanoid ``robot_name``, scaled to it.

    Args:
        robot_name: a floating-base catalog robot with g1's task frame names.

    Raises:
        ValueError: a fixed base, or a task frame missing.
    """

    def __init__(self, robot_name: str):
        import robots

        robot = robots.load(robot_name)
        missing = [
            f for f in (*self.frames, "torso", "left_foot", "right_foot") if f not in robot.frames
        ]
        if not robot.floating_base or missing:
            raise ValueError(
                f"robot: {robot_name!r} needs a floating base and the frames "
                f"{sorted(missing) or list(self.frames)}"
            )
        self.name = f"{RotatePanel.name}@{robot_name}"
        self.robot_name = robot_name
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, robot.q0)
        home = {h: data.oMf[robot.frame_id(h)] for h in self.hands}
        self.grasp_rotations = {h: _forward_grasp(robot, data, h) for h in self.hands}
        small, large = ANGLES.get(robot_name, (0.5236, 1.0472))
        self.schema = ContextSchema(
            (
                ContextVariable("angle", "real", "rad", (0.5 * small, 1.5 * large)),
                RotatePanel.schema.variables[1],
            )
        )
        # R?3 turn halfway between R?1 and R?2: contexts to reproduce, not to teach
        middle = round(0.5 * (small + large), 4)
        self.contexts = {
            **{
                cid: {**c, "angle": small if c["angle"] < 0.8 else large}
                for cid, c in RotatePanel.contexts.items()
            },
            "R13": {"angle": middle, "direction": "cw"},
            "R23": {"angle": middle, "direction": "acw"},
        }
        self.descriptions = {
            cid: f"Rotate Panel {np.rad2deg(c['angle']):.0f}° "
            + ("clockwise" if c["direction"] == "cw" else "anticlockwise")
            for cid, c in self.contexts.items()
        }
        self.scale = round(
            float(data.oMf[robot.frame_id("pelvis")].translation[2]) / G1_PELVIS_HEIGHT, 4
        )
        half = 0.5 * abs(home["left_hand"].translation[1] - home["right_hand"].translation[1])
        self.grip = round(GRIP_FRACTION * float(half), 4)
        self.objects = (
            ObjectSpec(
                "panel",
                (0.01, self.grip + 0.01, 0.10 * self.scale),
                0.4,
                self.hands,
                rgba=(0.2, 0.3, 0.7, 1.0),
            ),
        )

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Lift the panel to the chest and turn it about the forward axis."""
        k = self.scale
        sign = -1.0 if context["direction"] == "cw" else 1.0
        angle = float(context["angle"])
        centre = 0.5 * (home["left_hand"].translation + home["right_hand"].translation)
        # The start varies forward and up, not sideways: the grasps already hold the
        # elbows at the shoulders' roll limit, and a sideways shift pushes one past it.
        spread = k * rng.uniform(-1.0, 1.0, 3) * np.array([0.03, 0.0, 0.03])
        start_c = centre + k * np.array([0.10, 0.0, 0.12]) + spread
        goal_c = centre + k * np.array([0.15, 0.0, 0.20])
        start = pin.SE3(np.eye(3), start_c)
        goal = pin.SE3(rotx(sign * angle), goal_c)
        grasps = {
            h: pin.SE3(self.grasp_rotations[h], np.array([0.0, side * self.grip, 0.0]))
            for h, side in (("left_hand", 1.0), ("right_hand", -1.0))
        }

        def path(s: float) -> pin.SE3:
            return interpolate_pose(start, goal, s)

        return Plan([Carrier(path, grasps, "panel", 0.7)], duration=3.0)


#: humanoid family name -> its class
HUMANOID_FAMILIES: dict[str, type[ScaledRotatePanel]] = {RotatePanel.name: ScaledRotatePanel}


def humanoid_family(name: str) -> ScaledRotatePanel:
    """Return the humanoid family ``<family>@<robot>`` (e.g. ``rotate_panel@talos``).

    Raises:
        KeyError: unknown family; ValueError: the robot is no humanoid of that kind.
    """
    fam, _, robot = name.partition("@")
    if fam not in HUMANOID_FAMILIES or not robot:
        raise KeyError(
            f"family: unknown humanoid family {name!r}; "
            f"known: {sorted(HUMANOID_FAMILIES)}@<humanoid>"
        )
    return HUMANOID_FAMILIES[fam](robot)
