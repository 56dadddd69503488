"""Humanoid task families on ``g1``, standing (section 4.6.2, table 4.3).

Task frames ``world``, ``pelvis``, ``left_hand``, ``right_hand`` (thesis: world,
base, left, right; six pairs, M = 36). The robot stands freely on both feet:
its floating base is free in MuJoCo and nothing but the feet touches the world.
Balance comes from the :class:`wbc.standing.StandingController`, a CoM task and the two soles
as rigid contacts with friction, centre-of-pressure and torque limits, solved as
task-space inverse dynamics and sent as joint torques (2.16; the acceleration
form of 4.13). Hands keep the orientation of the default posture unless the
task turns them.

* **Rotate Panel** (R11…R22): both hands hold a panel in front of the chest and
  turn it by 30° or 60° about the forward axis, clockwise or anticlockwise.
* **Wipe Whiteboard** (W11…W33): one hand wipes a board inclined by 40°–80° to
  the floor, in a circle (clockwise or anticlockwise) or side to side.
* **Place Object** (P11…P25): one hand puts a box on a table 0.77–0.87 m high
  while the other hand holds on to a vertical bar. The bar is not welded to the
  hand: a weld lets the robot lean on it with the CoM outside the feet.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from wbc.standing import FEET

from ..context import ContextSchema, ContextVariable
from .base import Carrier, ObjectSpec, Plan, TaskFamily, interpolate_pose, rotx, roty, wipe_path

__all__ = ["FEET", "PlaceObject", "RotatePanel", "WipeWhiteboard"]

FRAMES = ("world", "pelvis", "left_hand", "right_hand")
HANDS = ("left_hand", "right_hand")
ARM = ContextVariable("arm", "categorical", categories=("left", "right"))


def _uniform(rng: np.random.Generator, half: tuple[float, ...]) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, len(half)) * np.asarray(half)


def _rest(home: Mapping[str, pin.SE3], hand: str) -> pin.SE3:
    """A relaxed hand pose slightly in front of the default posture."""
    h = home[hand]
    return pin.SE3(h.rotation, h.translation + np.array([0.08, 0.0, 0.06]))


class RotatePanel(TaskFamily):
    """Turn a panel held with both hands (table 4.3 "Rotate Panel"; C = 3)."""

    name = "rotate_panel"
    robot_name = "g1"
    frames = FRAMES
    hands = HANDS
    schema = ContextSchema(
        (
            ContextVariable("angle", "real", "rad", (0.3, 1.2)),
            ContextVariable("direction", "categorical", categories=("cw", "acw")),
        )
    )
    contexts = {
        "R11": {"angle": 0.5236, "direction": "cw"},
        "R12": {"angle": 1.0472, "direction": "cw"},
        "R21": {"angle": 0.5236, "direction": "acw"},
        "R22": {"angle": 1.0472, "direction": "acw"},
    }
    descriptions = {
        "R11": "Rotate Panel 30° clockwise",
        "R12": "Rotate Panel 60° clockwise",
        "R21": "Rotate Panel 30° anticlockwise",
        "R22": "Rotate Panel 60° anticlockwise",
    }
    #: half distance between the grasps (m): the panel's side edges
    GRIP = 0.12
    objects = (ObjectSpec("panel", (0.01, 0.13, 0.10), 0.4, HANDS, rgba=(0.2, 0.3, 0.7, 1.0)),)

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Lift the panel to the chest and turn it about the forward axis."""
        sign = -1.0 if context["direction"] == "cw" else 1.0
        angle = float(context["angle"])
        centre = 0.5 * (home["left_hand"].translation + home["right_hand"].translation)
        # g1's arm reaches 0.42 m from the shoulder, stretched and singular. The
        # panel turns 0.18 m below the shoulders and 0.22 m in front of them: at 60°
        # the lower hand is 0.36 m from its shoulder and every arm joint stays
        # 0.3 rad or more inside its limits.
        start_c = centre + np.array([0.10, 0.0, 0.12]) + _uniform(rng, (0.03, 0.03, 0.03))
        goal_c = centre + np.array([0.15, 0.0, 0.20])
        start = pin.SE3(np.eye(3), start_c)
        goal = pin.SE3(rotx(sign * angle), goal_c)
        # Forearms point forward, along the turning axis: the turn is mostly a wrist
        # roll (±1.97 rad), not a pitch or yaw of the wrist (±1.61 rad) across the
        # forearm, which the default hand orientation (pointing down) would need.
        grasps = {
            "left_hand": pin.SE3(np.eye(3), np.array([0.0, self.GRIP, 0.0])),
            "right_hand": pin.SE3(np.eye(3), np.array([0.0, -self.GRIP, 0.0])),
        }

        def path(s: float) -> pin.SE3:
            return interpolate_pose(start, goal, s)

        return Plan([Carrier(path, grasps, "panel", 0.7)], duration=3.0)


class WipeWhiteboard(TaskFamily):
    """Wipe an inclined board with one hand (table 4.3 "Wipe Whiteboard"; C = 6)."""

    name = "wipe_whiteboard"
    robot_name = "g1"
    frames = FRAMES
    hands = HANDS
    schema = ContextSchema(
        (
            ContextVariable("board_angle", "real", "rad", (0.6, 1.45)),
            ContextVariable("motion", "categorical", categories=("cw", "acw", "horizontal")),
            ARM,
        )
    )
    contexts = {
        **{
            f"W1{i + 1}": {
                "board_angle": round(float(np.deg2rad(a)), 4),
                "motion": "cw",
                "arm": "left",
            }
            for i, a in enumerate((40, 50, 60, 70, 80))
        },
        "W21": {"board_angle": 0.6981, "motion": "acw", "arm": "left"},
        "W22": {"board_angle": 0.6981, "motion": "horizontal", "arm": "left"},
        "W31": {"board_angle": 0.6981, "motion": "cw", "arm": "right"},
        "W32": {"board_angle": 0.6981, "motion": "acw", "arm": "right"},
        "W33": {"board_angle": 0.6981, "motion": "horizontal", "arm": "right"},
    }
    descriptions = {
        cid: (
            f"Wipe Board {np.rad2deg(c['board_angle']):.0f}° "
            + {"cw": "clockwise", "acw": "anticlockwise", "horizontal": "horizontal"}[c["motion"]]
            + f" {c['arm']}"
        )
        for cid, c in contexts.items()
    }
    objects = (ObjectSpec("sponge", (0.03, 0.05, 0.02), 0.1, HANDS, rgba=(0.9, 0.8, 0.2, 1.0)),)

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Approach the board from a random start, wipe one circle or stroke, stay."""
        hand = f"{context['arm']}_hand"
        other = "right_hand" if hand == "left_hand" else "left_hand"
        alpha = float(context["board_angle"])
        side = 1.0 if hand == "left_hand" else -1.0
        # Board through a point in front of the shoulder, inclined by alpha to the floor,
        # its top leaning away from the robot: in-plane axes u (lateral) and v (up-slope).
        # g1's arm reaches 0.42 m from the shoulder, stretched and singular: the
        # board's lowest wiping point is 0.10 m ahead of and 0.10 m above the
        # default hand, so the far end of every stroke stays within 0.38 m.
        centre = home[hand].translation + np.array([0.10, -side * 0.04, 0.10])
        u = np.array([0.0, 1.0, 0.0])
        v = np.array([np.cos(alpha), 0.0, np.sin(alpha)])
        # The palm follows the board: the forearm, pointing down in the default
        # posture, is raised by 0.6 rad and by 3/4 of the slope beyond 60°. With
        # the default orientation the wrist pitch reaches its limit on the board.
        rot = roty(0.75 * (np.deg2rad(60.0) - alpha) - 0.6) @ home[hand].rotation
        start = pin.SE3(
            rot,
            home[hand].translation
            + np.array([0.08, 0.0, 0.08])
            + _uniform(rng, (0.03, 0.03, 0.03)),
        )
        path = wipe_path(start, rot, centre, u, v, context["motion"], radius=0.06, sweep=0.08)
        return Plan(
            [Carrier(path, {hand: pin.SE3.Identity()}, "sponge", 0.7)],
            {other: _rest(home, other)},
            duration=4.0,
        )


class PlaceObject(TaskFamily):
    """Place a box on a table while holding a bar (table 4.3 "Place Object"; C = 3)."""

    name = "place_object"
    robot_name = "g1"
    frames = FRAMES
    hands = HANDS
    schema = ContextSchema((ContextVariable("table_height", "real", "m", (0.7, 0.95)), ARM))
    contexts = {
        **{
            f"P1{i + 1}": {"table_height": h, "arm": "left"}
            for i, h in enumerate((0.77, 0.80, 0.83, 0.85, 0.87))
        },
        **{
            f"P2{i + 1}": {"table_height": h, "arm": "right"}
            for i, h in enumerate((0.77, 0.80, 0.83, 0.85, 0.87))
        },
    }
    descriptions = {
        cid: f"Place Object {100 * c['table_height']:.0f}cm {c['arm']}"
        for cid, c in contexts.items()
    }
    objects = (
        ObjectSpec("box", (0.04, 0.04, 0.05), 0.3, HANDS, rgba=(0.2, 0.7, 0.3, 1.0)),
        ObjectSpec("bar", (0.015, 0.015, 0.4), 1.0, HANDS, fixed=True, rgba=(0.5, 0.5, 0.5, 1.0)),
    )

    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Carry the box from a random start onto the table top at the context's height."""
        hand = f"{context['arm']}_hand"
        other = "right_hand" if hand == "left_hand" else "left_hand"
        side = 1.0 if hand == "left_hand" else -1.0
        h = float(context["table_height"])
        rot = home[hand].rotation
        start = pin.SE3(
            rot,
            home[hand].translation
            + np.array([0.06, 0.0, 0.04])
            + _uniform(rng, (0.03, 0.03, 0.03)),
        )
        # The box (5 cm half height) sits on the table top; the hand holds its centre.
        # On the way the forearm, pointing down in the default posture, is raised by
        # 0.6 rad: kept as it is, the wrist pitch reaches its limit above the table.
        # The table top lies 0.26 m ahead, where the arm keeps 0.3 rad or more
        # inside its limits at every height.
        goal = pin.SE3(roty(-0.6) @ rot, np.array([0.26, side * 0.22, h + 0.05]))
        bar = _rest(home, other)

        def path(s: float) -> pin.SE3:
            return interpolate_pose(start, goal, s, lift=0.06)

        return Plan(
            [Carrier(path, {hand: pin.SE3.Identity()}, "box", 0.7)],
            {other: bar},
            duration=3.0,
            static_poses={"bar": pin.SE3(np.eye(3), bar.translation)},
        )
