"""Robot specs: what a catalog robot is, as data (YAML files beside the package).

A spec names the description (an example-robot-data URDF, a URDF of the spec's own
folder, a composition of several mounted on fixed links, or a project builder for
the closed-loop robots of :mod:`robots.hybrid`), and everything the studio needs on
top: floating base, task frames (links or offset frames on links), the axes the task
of a driven frame controls (a 5-dof arm cannot turn its hand about all three), contact
frames with their sizes, default posture, servo gains, armature and damping, the links whose
collision geometry the avoidance tasks use, and the default controller.

Example (``robots/specs/panda.yaml``)::

    name: panda
    description: one 7-dof Franka Emika Panda arm with its parallel gripper
    urdf: {example_robot_data: panda_description/urdf/panda.urdf}
    frames: {world: universe, base: panda_link0, hand: panda_hand_tcp}
    posture: {joints: {panda_joint4: -2.35619, ...}}
    controller: {scene: velocity_qp, solver: qp}

Errors name the field: ``RobotSpecError("frames.hand: ...")``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

Vec3 = tuple[float, float, float]
Name = Annotated[str, Field(min_length=1, max_length=128)]
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]{0,63}$")
_NAMED = re.compile(r"^([a-z_][a-z_.]*): (.*)$", re.S)


class RobotSpecError(ValueError):
    """A robot spec is invalid; the message starts with the field (``frames.hand: …``).

    Attributes:
        field: dotted path of the offending field (``""`` for the whole file).
        reason: what is wrong with it.
    """

    def __init__(self, field: str, reason: str):
        self.field, self.reason = field, reason
        super().__init__(f"{field}: {reason}" if field else reason)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class UrdfSource(_Strict):
    """One URDF: a file of example-robot-data, or a file beside the spec.

    Attributes:
        example_robot_data: path below example-robot-data's ``robots/`` folder.
        path: path relative to the spec's folder (its meshes as ``package://`` or
            relative URIs inside that folder).
    """

    example_robot_data: str | None = None
    path: str | None = None

    @model_validator(mode="after")
    def _one_of(self) -> UrdfSource:
        if (self.example_robot_data is None) == (self.path is None):
            raise ValueError("give exactly one of example_robot_data or path")
        return self


class BoxLink(_Strict):
    """A box-shaped link (visual and collision), e.g. a table.

    Attributes:
        size: full extents (m).
        xyz: box centre in the link frame (m).
        mass: mass (kg); the inertia is the uniform box's.
        rgba: colour.
    """

    size: Vec3
    xyz: Vec3 = (0.0, 0.0, 0.0)
    mass: float = Field(gt=0)
    rgba: tuple[float, float, float, float] = (0.6, 0.5, 0.4, 1.0)


class ExtraLink(_Strict):
    """A link added by a composition: a pure frame, or a box."""

    name: Name
    box: BoxLink | None = None


class FixedJoint(_Strict):
    """A fixed joint added by a composition (placement of ``child`` in ``parent``, m and rad)."""

    name: Name
    parent: Name
    child: Name
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


class Mount(_Strict):
    """One robot of a composition, its links and joints prefixed, fixed on ``parent``.

    Attributes:
        urdf: the robot's description.
        prefix: prepended to every link and joint name of that robot.
        parent: link of the composition the robot's root link is fixed to.
        joint: name of the fixed mounting joint.
        xyz: root link position in ``parent`` (m).
        rpy: root link orientation in ``parent`` (rad).
    """

    urdf: UrdfSource
    prefix: str = ""
    parent: Name
    joint: Name
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


class Composition(_Strict):
    """Several robots mounted on a base or table (in this order: links, joints, mounts)."""

    links: list[ExtraLink] = Field(default_factory=list)
    joints: list[FixedJoint] = Field(default_factory=list)
    mounts: list[Mount] = Field(min_length=1)


class OffsetFrame(_Strict):
    """A frame fixed on a link (an operational frame of pinocchio, a MuJoCo site).

    Attributes:
        link: pinocchio frame (link) it is attached to.
        xyz: position in that link (m).
        rpy: orientation in that link (rad).
    """

    link: Name
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


class Contact(_Strict):
    """A surface contact (a foot sole): rectangle half sizes (m) along the frame's x and y."""

    half_size: tuple[Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)]]


class Posture(_Strict):
    """The default posture: pinocchio's neutral configuration with some joints set.

    Attributes:
        joints: joint name -> position (rad or m).
        rest_on: frames (soles) whose lowest one is put ``clearance`` above the floor by
            moving the floating base vertically.
        clearance: height (m) of the lowest ``rest_on`` frame.
    """

    joints: dict[str, float] = Field(default_factory=dict)
    rest_on: list[str] = Field(default_factory=list)
    clearance: float = 0.0005


class GainGroup(_Strict):
    """Servo gains of the joints whose name contains one of ``joints_containing``."""

    joints_containing: list[Name] = Field(min_length=1)
    kp: float = Field(ge=0)
    kv: float = Field(ge=0)


class Gains(_Strict):
    """Joint servo gains (N·m/rad, N·m·s/rad): the first matching group, else the default."""

    kp: float = Field(default=400.0, ge=0)
    kv: float = Field(default=40.0, ge=0)
    groups: list[GainGroup] = Field(default_factory=list)

    def of(self, joint: str) -> tuple[float, float]:
        """Return ``(kp, kv)`` of ``joint``."""
        for g in self.groups:
            if any(part in joint for part in g.joints_containing):
                return g.kp, g.kv
        return self.kp, self.kv


class Collision(_Strict):
    """Collision geometry for avoidance: the URDF's collision elements on these links.

    Attributes:
        avoid_links: pinocchio link frames the avoidance tasks check; empty: every
            moving link with collision geometry.
    """

    avoid_links: list[Name] = Field(default_factory=list)


class PostureWeight(_Strict):
    """Posture-task weight of the joints whose name contains one of ``joints_containing``."""

    joints_containing: list[Name] = Field(min_length=1)
    weight: float = Field(ge=0)


class DrivenTask(_Strict):
    """Which axes the Cartesian task of a driven frame controls (a 5-dof arm cannot all six).

    Attributes:
        weights: weights of the task variables ``(x, y, z, rx, ry, rz)``; a zero leaves
            that axis free.
        ref_frame: axes the weights apply to: the task's ``root`` frame, or the driven
            frame itself (``tip``), whose axes turn with the hand.
    """

    weights: list[float]
    ref_frame: Literal["root", "tip"] = "root"

    @field_validator("weights")
    @classmethod
    def _weights(cls, v):
        if len(v) != 6:
            raise ValueError(f"expected 6 values (x, y, z, rx, ry, rz), got {len(v)}")
        if any(w < 0 for w in v):
            raise ValueError("weights must be ≥ 0")
        if not any(v[:3]):
            raise ValueError("at least one position axis needs a weight")
        return v


class DefaultController(_Strict):
    """The controller a session on this robot starts with: a scene and a solver of ``wbc``.

    Attributes:
        scene: scene name (``velocity_qp`` for arms, ``acceleration_tsid`` for floating
            bases standing on their contacts).
        solver: solver name.
        posture_kp: stiffness of the posture task on acceleration scenes (1/s²); None
            keeps the studio's.
        posture_weights: posture-task weights of joint groups (the first matching group;
            the studio's weight for the rest), e.g. stiff legs under a heavy humanoid.
    """

    scene: Name = "velocity_qp"
    solver: Name = "qp"
    posture_kp: float | None = Field(default=None, gt=0)
    posture_weights: list[PostureWeight] = Field(default_factory=list)

    def posture_weight(self, joint: str, default: float) -> float:
        """Return the posture weight of ``joint``."""
        for g in self.posture_weights:
            if any(part in joint for part in g.joints_containing):
                return g.weight
        return default


class RobotSpec(_Strict):
    """A catalog robot, as data. See the module docstring for an example.

    Attributes:
        name: catalog name (letters, digits, ``_`` and ``-``).
        description: one line for users.
        urdf: a single description (exclusive with ``composition`` and ``builder``).
        composition: several descriptions on fixed links.
        builder: a robot built by the project (``hybrid_ankle_legs``: the mechanism of
            :mod:`robots.hybrid`); the remaining fields come from its mechanism.
        floating_base: whether the root is a free flyer.
        frames: task-frame name -> pinocchio frame (``universe`` for the world).
        offset_frames: frames added on links (name -> link and offset).
        contacts: contact frame -> its rectangle.
        driven_frames: task frames the studio's gizmos drive (default: the first two
            task frames other than world and base).
        driven_tasks: axes of a driven frame's Cartesian task (default: all six, weight 1).
        posture: default posture.
        armature: rotor inertia added to every actuated joint (kg·m²).
        damping: viscous damping of every actuated joint (N·m·s/rad); None keeps the URDF's.
        gains: joint servo gains.
        collision: collision geometry for avoidance.
        controller: default scene and solver.
    """

    name: str
    description: str = ""
    urdf: UrdfSource | None = None
    composition: Composition | None = None
    builder: Name | None = None
    floating_base: bool = False
    frames: dict[Name, Name] = Field(default_factory=dict)
    offset_frames: dict[Name, OffsetFrame] = Field(default_factory=dict)
    contacts: dict[Name, Contact] = Field(default_factory=dict)
    driven_frames: list[Name] | None = None
    driven_tasks: dict[Name, DrivenTask] = Field(default_factory=dict)
    posture: Posture = Field(default_factory=Posture)
    armature: float = Field(default=0.1, ge=0)
    damping: float | None = Field(default=None, ge=0)
    gains: Gains = Field(default_factory=Gains)
    collision: Collision = Field(default_factory=Collision)
    controller: DefaultController = Field(default_factory=DefaultController)

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError("letters, digits, '_' and '-', starting with a letter, ≤ 64")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> RobotSpec:
        given = [k for k in ("urdf", "composition", "builder") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                f"urdf: give exactly one of urdf, composition or builder (got {given})"
            )
        if self.builder is None and not self.frames:
            raise ValueError("frames: at least one task frame is needed")
        for f in self.driven_frames or ():
            if self.builder is None and f not in self.frames:
                raise ValueError(f"driven_frames: {f!r} is not a task frame")
        for f in self.driven_tasks:
            if self.builder is None and f not in self.default_driven_frames():
                raise ValueError(f"driven_tasks: {f!r} is not a driven frame")
        for f in self.posture.rest_on:
            if f not in self.offset_frames and f not in self.frames.values():
                raise ValueError(f"posture.rest_on: {f!r} is neither an offset nor a task frame")
        if self.posture.rest_on and not self.floating_base:
            raise ValueError("posture.rest_on: only a floating base can be moved to the floor")
        return self

    def default_driven_frames(self) -> list[str]:
        """Task frames the gizmos drive."""
        if self.driven_frames is not None:
            return list(self.driven_frames)
        return [f for f in self.frames if f not in ("world", "base")][:2]

    def driven_task(self, frame: str) -> tuple[float | list[float], str | None]:
        """Weights and reference frame of the Cartesian task driving ``frame``.

        Returns:
            ``(weights, ref_frame)``: the six weights (or 1.0 for all) and ``frame``
            itself where the spec weighs the hand's own axes, else None (the root's).
        """
        task = self.driven_tasks.get(frame)
        if task is None:
            return 1.0, None
        return list(task.weights), frame if task.ref_frame == "tip" else None


def _field_path(loc: tuple[Any, ...]) -> str:
    return ".".join(str(p) for p in loc)


def parse_spec(data: Any, source: str = "spec") -> RobotSpec:
    """Validate the parsed YAML/JSON ``data`` of a spec.

    Raises:
        RobotSpecError: the message names the field and the reason.
    """
    if not isinstance(data, dict):
        raise RobotSpecError("", f"{source}: a robot spec is a mapping, got {type(data).__name__}")
    try:
        return RobotSpec.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        msg = first.get("msg", "invalid").removeprefix("Value error, ")
        path = _field_path(first.get("loc", ()))
        named = _NAMED.match(msg)
        if named and not path:  # a check across fields names its field first
            path, msg = named.group(1), named.group(2)
        raise RobotSpecError(path, msg) from None


def read_spec(path: str | Path) -> RobotSpec:
    """Read and validate a spec file (YAML).

    Raises:
        RobotSpecError: unreadable YAML or an invalid field (named in the message).
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise RobotSpecError("", f"{path.name} is not valid YAML: {exc}") from None
    return parse_spec(data, path.name)
