"""Task families and demonstration plans of the scripted demonstrator.

A *task family* (Rotate Object, HRC carry, …) owns the robot, the recorded
task frames, the context schema, the named contexts of the thesis tables and
the objects that live in the MuJoCo scene. For one context and one random
draw it produces a :class:`Plan`: rigid *carriers* (a held object, or a hand on
its own) that move along a path ``s ∈ [0, 1] → SE3`` and carry one or more
hands at fixed grasp offsets, plus hands that hold still. The demonstrator
(:mod:`learning.demonstrator.runner`) executes the plan through the WBC.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..context import ContextSchema

__all__ = [
    "Carrier",
    "ObjectSpec",
    "Plan",
    "TaskFamily",
    "interpolate_pose",
    "rotz",
    "wipe_path",
]

PosePath = Callable[[float], pin.SE3]


def rotz(angle: float) -> np.ndarray:
    """Rotation matrix about z by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotx(angle: float) -> np.ndarray:
    """Rotation matrix about x by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def roty(angle: float) -> np.ndarray:
    """Rotation matrix about y by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def interpolate_pose(
    start: pin.SE3, goal: pin.SE3, s: float, lift: float = 0.0, lift_axis=(0.0, 0.0, 1.0)
) -> pin.SE3:
    """Geodesic interpolation ``start → goal`` at ``s`` plus an arc ``lift · sin(π s)`` (m)."""
    p = (1.0 - s) * start.translation + s * goal.translation
    p = p + lift * np.sin(np.pi * s) * np.asarray(lift_axis, dtype=float)
    r = start.rotation @ pin.exp3(s * pin.log3(start.rotation.T @ goal.rotation))
    return pin.SE3(r, p)


def wipe_path(
    start: pin.SE3,
    rotation: np.ndarray,
    centre: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    motion: str,
    radius: float,
    sweep: float,
    lead: float = 0.3,
) -> PosePath:
    """The hand's path of one wipe: approach the board, then one circle or stroke on it.

    Args:
        start: the hand's pose at ``s = 0``.
        rotation: the hand's orientation on the board.
        centre: the stroke's start on the board (m, world).
        u: in-plane lateral axis of the board (unit).
        v: in-plane up-slope axis of the board (unit).
        motion: ``cw`` or ``acw`` (a circle of ``radius`` through ``centre`` whose
            centre lies up-slope) or ``horizontal`` (side to side along ``u``).
        radius: the circle's radius (m).
        sweep: half width of the horizontal stroke (m).
        lead: share of the path spent approaching the board.
    """

    def stroke(phase: float) -> np.ndarray:
        if motion == "horizontal":
            return centre + sweep * np.sin(2 * np.pi * phase) * u
        turn = -1.0 if motion == "cw" else 1.0
        a = 2 * np.pi * phase
        return centre + radius * (np.sin(turn * a) * u + (1.0 - np.cos(a)) * v)

    on_board = pin.SE3(rotation, stroke(0.0))

    def path(s: float) -> pin.SE3:
        if s < lead:
            return interpolate_pose(start, on_board, s / lead, lift=0.0)
        return pin.SE3(rotation, stroke((s - lead) / (1.0 - lead)))

    return path


@dataclass(frozen=True)
class ObjectSpec:
    """A rigid box added to the MuJoCo scene of a family.

    Attributes:
        name: body name.
        half_size: box half extents (m).
        mass: mass (kg).
        hands: hand task frames that may grasp it (one weld each).
        fixed: a static body (a bar, a board) instead of a free one.
        rgba: colour.
        rigid: weld it to the hands with the stiff grasp of
            :data:`~learning.demonstrator.runner.WELD_SOLREF` instead of MuJoCo's
            default softness.
    """

    name: str
    half_size: tuple[float, float, float]
    mass: float = 0.5
    hands: tuple[str, ...] = ()
    fixed: bool = False
    rgba: tuple[float, float, float, float] = (0.8, 0.5, 0.2, 1.0)
    rigid: bool = False


@dataclass
class Carrier:
    """A rigid body moved by the teacher, carrying hands at fixed offsets.

    Attributes:
        path: world pose of the carrier at progress ``s ∈ [0, 1]``.
        grasps: hand task frame → pose of the hand in the carrier frame.
        body: MuJoCo object welded to the grasping hands (``None``: a bare hand).
        noise_scale: multiplier of the teacher's noise on this carrier.
    """

    path: PosePath
    grasps: dict[str, pin.SE3]
    body: str | None = None
    noise_scale: float = 1.0


@dataclass
class Plan:
    """What the teacher does in one demonstration.

    Attributes:
        carriers: moving bodies and the hands they carry.
        holds: hand task frame → world pose it holds during the demonstration.
        duration: nominal motion time (s) before the teacher's timing spread.
        fixed_bodies: static objects welded to a holding hand (hand → body).
        com: CoM target (m, world; only x, y are used) for floating-base robots.
        static_poses: world pose of each static object (board, bar) in this demonstration.
    """

    carriers: list[Carrier]
    holds: dict[str, pin.SE3] = field(default_factory=dict)
    duration: float = 3.0
    fixed_bodies: dict[str, str] = field(default_factory=dict)
    com: np.ndarray | None = None
    static_poses: dict[str, pin.SE3] = field(default_factory=dict)

    def hand_targets(self, s: float, noise=None) -> dict[str, pin.SE3]:
        """Return the world target of every hand at progress ``s`` (noise per carrier)."""
        out: dict[str, pin.SE3] = dict(self.holds)
        for i, c in enumerate(self.carriers):
            pose = c.path(s)
            if noise is not None:
                pose = noise(i, pose, c.noise_scale)
            for hand, offset in c.grasps.items():
                out[hand] = pose * offset
        return out


class TaskFamily(abc.ABC):
    """A family of tasks demonstrated in named contexts (tables 4.2 and 4.3).

    Attributes:
        name: identifier used in caches and sessions.
        robot_name: catalog robot.
        frames: recorded task frames (their pairs are the candidate constraints).
        hands: task frames driven by the teacher (one Cartesian task each).
        schema: the context schema.
        contexts: context id → context values (thesis ids, e.g. ``"R11"``).
        objects: bodies added to the MuJoCo scene.
        descriptions: context id → human-readable description.
        posture: joint name → angle (rad) of the ready posture the teacher puts
            the arms in before grasping; the start pose is reached from it, and
            joints not named keep the robot's default posture.
    """

    name: str = ""
    robot_name: str = ""
    frames: tuple[str, ...] = ()
    hands: tuple[str, ...] = ()
    schema: ContextSchema = ContextSchema()
    contexts: dict[str, dict[str, Any]] = {}
    descriptions: dict[str, str] = {}
    objects: tuple[ObjectSpec, ...] = ()
    posture: dict[str, float] = {}

    def context(self, cid: str) -> dict[str, Any]:
        """Return the values of context ``cid``.

        Raises:
            KeyError: unknown context id; the message lists the known ones.
        """
        if cid not in self.contexts:
            raise KeyError(
                f"context: {self.name} has no context {cid!r}; known: {list(self.contexts)}"
            )
        return dict(self.contexts[cid])

    @abc.abstractmethod
    def plan(
        self, context: Mapping[str, Any], home: Mapping[str, pin.SE3], rng: np.random.Generator
    ) -> Plan:
        """Return the plan of one demonstration.

        Args:
            context: validated context values.
            home: world pose of every hand in the robot's default posture.
            rng: the random source of this demonstration (start pose, etc.).
        """
