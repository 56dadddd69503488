"""Task families for any fixed-base arm of the catalog, its workspace scaled to its reach.

The humanoid families of table 4.3 (:mod:`.humanoid`) are written for g1. These
two run on any fixed-base arm given its spec: the recorded frames are the arm's
``base`` and its hands (Place Object: every driven frame, so a dual-arm robot
carries with both; Wipe: the first), and every distance of the workspace is a
fraction of the arm's *reach* ``r``, the distance from the base frame to the hand
(to the middle of the hands) in the default posture. Directions are taken from the
default posture too: *forward* is the horizontal direction from the base to the
hand, *lateral* the horizontal one across it. The hands keep their default
orientations (a hand the robot spec leaves an axis free on, ``driven_tasks``, turns
about that axis as its joints must).

* **Place Object** (P11…P25): the hand carries a box (two hands: a box held
  between them, at their default spacing) from a start near its default pose to a
  table top ahead, on the left or right of the forward direction, at a table height
  between ``0.35 r`` and ``0.05 r`` below the hand.
* **Wipe** (W11…W33): the hand wipes an inclined board ahead of it (40°–80° to
  the floor) in one circle, clockwise or anticlockwise, or one horizontal stroke.

Family names carry the robot: ``place_object@ur5``, ``wipe@so_arm``
(:func:`learning.demonstrator.family`); on a dual-arm robot, ``place_object@dual_ur5``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..context import ContextSchema, ContextVariable
from .base import Carrier, ObjectSpec, Plan, TaskFamily, interpolate_pose, wipe_path

__all__ = ["ARM_FAMILIES", "ArmPlaceObject", "ArmWipe", "ArmWorkspace", "arm_family"]

SIDE = ContextVariable("side", "categorical", categories=("left", "right"))
#: table heights below the hand (fractions of the reach) of contexts P?1…P?5
PLACE_DROPS = (0.05, 0.12, 0.20, 0.27, 0.35)
#: board angles to the floor (degrees) of contexts W11…W15
WIPE_ANGLES = (40, 50, 60, 70, 80)


@dataclass(frozen=True)
class ArmWorkspace:
    """Where a fixed-base arm works, from its default posture.

    Attributes:
        robot: catalog name.
        base: task frame of the base.
        hands: task frames of the hands.
        reach: distance from the base to the hand (the middle of the hands) in the
            default posture (m).
        home: world pose of the hand in the default posture; of several hands, the
            frame at their middle with axes ``forward``, ``lateral`` and up.
        forward: horizontal unit vector from the base towards the hand (world).
        lateral: horizontal unit vector to the left of ``forward`` (world).
        grasps: pose of each hand in the ``home`` frame (the identity for one hand).
    """

    robot: str
    base: str
    hands: tuple[str, ...]
    reach: float
    home: pin.SE3
    forward: np.ndarray
    lateral: np.ndarray
    grasps: dict[str, pin.SE3]

    @property
    def hand(self) -> str:
        """The first hand."""
        return self.hands[0]

    @classmethod
    def of(cls, robot_name: str, two_hands: bool = False) -> ArmWorkspace:
        """Measure the workspace of a catalog arm.

        Args:
            robot_name: catalog name.
            two_hands: use every driven frame of the robot (a dual-arm robot's two
                hands), not only the first.

        Raises:
            ValueError: a floating base, no ``base`` task frame, or no driven frame.
        """
        import robots

        robot = robots.load(robot_name)
        if robot.floating_base:
            raise ValueError(
                f"robot: {robot_name!r} has a floating base; arm families need a fixed one"
            )
        if "base" not in robot.frames or not robot.driven_frames:
            raise ValueError(f"robot: {robot_name!r} needs a 'base' task frame and a driven frame")
        hands = tuple(robot.driven_frames) if two_hands else (robot.driven_frames[0],)
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, robot.q0)
        base = data.oMf[robot.frame_id("base")]
        poses = {h: pin.SE3(data.oMf[robot.frame_id(h)]) for h in hands}
        home = poses[hands[0]]
        if len(hands) > 1:
            home = pin.SE3(np.eye(3), np.mean([p.translation for p in poses.values()], axis=0))
        d = home.translation - base.translation
        horizontal = np.array([d[0], d[1], 0.0])
        if np.linalg.norm(horizontal) < 1e-6:
            horizontal = base.rotation[:, 0] * np.array([1.0, 1.0, 0.0])
        forward = horizontal / np.linalg.norm(horizontal)
        lateral = np.cross([0.0, 0.0, 1.0], forward)
        if len(hands) > 1:
            home = pin.SE3(np.column_stack([forward, lateral, [0.0, 0.0, 1.0]]), home.translation)
        grasps = {h: home.actInv(p) for h, p in poses.items()} if len(hands) > 1 else {}
        grasps = grasps or {hands[0]: pin.SE3.Identity()}
        reach = float(np.linalg.norm(d))
        return cls(robot_name, "base", hands, reach, home, forward, lateral, grasps)


def _uniform(rng: np.random.Generator, half: float) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, 3) * half


class _ArmFamily(TaskFamily):
    """A family on the arm ``robot_name``; its frames, hands and sizes come from the arm."""

    family = ""
    #: whether the family uses every driven frame of the robot (a dual-arm robot's hands)
    two_handed = False

    def __init__(self, robot_name: str):
        self.ws = ArmWorkspace.of(robot_name, two_hands=self.two_handed)
        self.name = f"{self.family}@{robot_name}"
        self.robot_name = robot_name
        self.frames = (self.ws.base, *self.ws.hands)
        self.hands = self.ws.hands
        self.posture = {}

    def _start(self, rng: np.random.Generator) -> pin.SE3:
        ws = self.ws
        return pin.SE3(ws.home.rotation, ws.home.translation + _uniform(rng, 0.05 * ws.reach))


class ArmPlaceObject(_ArmFamily):
    """Carry a box onto a table ahead of the arm (table 4.3 "Place Object", any arm)."""

    family = "place_object"
    two_handed = True
    #: multiplies :data:`PLACE_DROPS` (a subclass for an arm of smaller vertical reach)
    drop_scale = 1.0

    def __init__(self, robot_name: str):
        super().__init__(robot_name)
        ws = self.ws
        z = float(ws.home.translation[2])
        heights = [round(z - self.drop_scale * f * ws.reach, 4) for f in PLACE_DROPS]
        self.box = round(0.06 * ws.reach, 4)  # half size (m)
        half = (self.box,) * 3
        if len(ws.hands) > 1:  # a box held between the hands, across the forward direction
            span = max(abs(g.translation[1]) for g in ws.grasps.values())
            half = (self.box, round(float(span), 4), self.box)
        self.schema = ContextSchema(
            (ContextVariable("table_height", "real", "m", (heights[-1], heights[0])), SIDE)
        )
        self.contexts = {
            f"P{k}{i + 1}": {"table_height": h, "side": side}
            for k, side in ((1, "left"), (2, "right"))
            for i, h in enumerate(heights)
        }
        self.descriptions = {
            cid: f"Place Object {100 * c['table_height']:.0f}cm {c['side']}"
            for cid, c in self.contexts.items()
        }
        self.objects = (ObjectSpec("box", half, 0.05, self.hands, rgba=(0.2, 0.7, 0.3, 1.0)),)

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Carry the box from a random start onto the table at the context's height and side."""
        ws = self.ws
        side = 1.0 if context["side"] == "left" else -1.0
        start = self._start(rng)
        p = ws.home.translation + 0.25 * ws.reach * (ws.forward + side * ws.lateral)
        p[2] = float(context["table_height"]) + self.box
        goal = pin.SE3(ws.home.rotation, p)

        def path(s: float) -> pin.SE3:
            return interpolate_pose(start, goal, s, lift=0.1 * ws.reach)

        return Plan([Carrier(path, dict(ws.grasps), "box", 0.7)], duration=3.0)


class ArmWipe(_ArmFamily):
    """Wipe an inclined board ahead of the arm (table 4.3 "Wipe Whiteboard", any arm)."""

    family = "wipe"

    def __init__(self, robot_name: str):
        super().__init__(robot_name)
        self.schema = ContextSchema(
            (
                ContextVariable("board_angle", "real", "rad", (0.6, 1.45)),
                ContextVariable("motion", "categorical", categories=("cw", "acw", "horizontal")),
            )
        )
        angle = round(float(np.deg2rad(40)), 4)
        self.contexts = {
            **{
                f"W1{i + 1}": {"board_angle": round(float(np.deg2rad(a)), 4), "motion": "cw"}
                for i, a in enumerate(WIPE_ANGLES)
            },
            "W21": {"board_angle": angle, "motion": "acw"},
            "W31": {"board_angle": angle, "motion": "horizontal"},
        }
        self.descriptions = {
            cid: f"Wipe Board {np.rad2deg(c['board_angle']):.0f}° {c['motion']}"
            for cid, c in self.contexts.items()
        }
        s = round(0.05 * self.ws.reach, 4)
        self.objects = (ObjectSpec("sponge", (s, s, 0.5 * s), 0.02, self.hands),)

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Approach the board from a random start, wipe one circle or stroke on it, stay."""
        ws = self.ws
        rot = home[ws.hand].rotation
        alpha = float(context["board_angle"])
        centre = home[ws.hand].translation + 0.12 * ws.reach * ws.forward
        u = ws.lateral
        v = np.cos(alpha) * ws.forward + np.sin(alpha) * np.array([0.0, 0.0, 1.0])
        r = 0.15 * ws.reach
        path = wipe_path(self._start(rng), rot, centre, u, v, context["motion"], r, r)
        return Plan([Carrier(path, {ws.hand: pin.SE3.Identity()}, "sponge", 0.7)], duration=4.0)


#: arm family name -> its class
ARM_FAMILIES: dict[str, type[_ArmFamily]] = {"place_object": ArmPlaceObject, "wipe": ArmWipe}


def arm_family(name: str) -> _ArmFamily:
    """Return the arm family ``<family>@<robot>`` (e.g. ``place_object@ur5``).

    Raises:
        KeyError: unknown family; ValueError: the robot is no fixed-base arm.
    """
    fam, _, robot = name.partition("@")
    if fam not in ARM_FAMILIES or not robot:
        raise KeyError(f"family: unknown arm family {name!r}; known: {sorted(ARM_FAMILIES)}@<arm>")
    return ARM_FAMILIES[fam](robot)
