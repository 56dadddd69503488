"""Controllers as data: the typed, validated description of one whole-body controller.

A :class:`ControllerSpec` holds everything ARC-OPT configures from its YAML file
(thesis 6.2, fig. 6.4): the robot, the tasks (type ``cartesian`` | ``joint`` |
``com``, the virtual chain ``root → tip`` in ``ref_frame`` of fig. 4.2, per-variable
weights, strict priority level, activation) and the feedback law driving each one
(table 6.2), the contacts, the limits, the scene and the solver with their
settings. It loads from YAML or JSON and checks what it can without the robot;
:func:`wbc.composition.build` checks the rest (frames, joints, what the scene
accepts) against the robot. Every error names the field, e.g.
``tasks[2].weights: expected 6 values, got 3``.

A feedback law is given per scene level (``velocity`` and/or ``acceleration``), so
the same spec can switch its scene between velocity and torque level; the block of
the built scene's level must be present.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

__all__ = [
    "CartesianGains",
    "ComGains",
    "ControllerSpec",
    "FieldGains",
    "JointGains",
    "LimitGains",
    "LimitsSpec",
    "SceneSpec",
    "SolverSpec",
    "SpecError",
    "TaskControllerSpec",
    "TaskSpec",
    "format_validation_error",
]

#: scene names, as in :data:`wbc.scenes.SCENES`
SceneName = Literal[
    "velocity",
    "velocity_qp",
    "acceleration",
    "acceleration_tsid",
    "actuation_velocity",
    "actuation_tsid",
]
#: level of each scene: what the task references mean
SCENE_LEVELS = {
    "velocity": "velocity",
    "velocity_qp": "velocity",
    "actuation_velocity": "velocity",
    "acceleration": "acceleration",
    "acceleration_tsid": "acceleration",
    "actuation_tsid": "acceleration",
}
#: variables of each task type (joint tasks: one per joint)
TASK_DIMS = {"cartesian": 6, "com": 3}

Scalar = Annotated[float, Field(allow_inf_nan=False)]
Vector = Scalar | list[Scalar]


class SpecError(ValueError):
    """A spec that is not valid; ``field`` is the dotted path of the bad field.

    Args:
        field: e.g. ``tasks[2].weights``.
        reason: what is wrong.
    """

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}" if field else reason)
        self.field = field
        self.reason = reason


def _path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif not str(part).startswith(("function-", "tagged-union", "union")) and part not in (
            "float",
            "list[float]",
            "list[str]",
            "str",
            "literal['actuated']",
        ):
            out += ("." if out else "") + str(part)
    return out


def format_validation_error(err: ValidationError) -> SpecError:
    """The first error of a pydantic validation as a :class:`SpecError` naming the field."""
    first = err.errors()[0]
    msg = first.get("msg", "invalid")
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    loc = tuple(first.get("loc", ()))
    # A value error raised by a model validator carries its own sub-field.
    if msg.startswith("@"):
        sub, _, msg = msg[1:].partition(": ")
        loc = (*loc, *sub.split("."))
    return SpecError(_path(loc), msg)


def _parse(load, error: type[Exception], language: str, text: str):
    """Return ``load(text)``; a syntax error becomes a :class:`SpecError` on field ``""``."""
    try:
        return load(text)
    except error as err:
        raise SpecError("", f"not valid {language}: {err}") from None


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _count(value, n: int, what: str = "values") -> None:
    if isinstance(value, list) and len(value) != n:
        raise ValueError(f"expected {n} {what}, got {len(value)}")


def _nonnegative(value):
    """Return ``value`` (a number, a list of numbers or ``None``), refused if negative."""
    vals = [] if value is None else value if isinstance(value, list) else [value]
    if any(v < 0 for v in vals):
        raise ValueError(f"must be non-negative, got {value}")
    return value


def _positive(value):
    """Return ``value`` (a number, a list of numbers or ``None``), refused unless positive."""
    vals = [] if value is None else value if isinstance(value, list) else [value]
    if any(v <= 0 for v in vals):
        raise ValueError(f"must be positive, got {value}")
    return value


class CartesianGains(_Spec):
    """Gains of a Cartesian PD (2.17, 2.21) on one scene level.

    Attributes:
        kp: proportional gains (1/s on velocity level, 1/s² on acceleration level).
        kd: derivative gains (1/s; acceleration level; default critical damping).
        max_output: saturation of the output (m/s, rad/s or m/s², rad/s²), or none.
    """

    kp: Vector = 1.0
    kd: Vector | None = None
    max_output: Vector | None = None

    @field_validator("kp", "kd")
    @classmethod
    def _gains(cls, v):
        return _nonnegative(v)

    @field_validator("max_output")
    @classmethod
    def _sat(cls, v):
        return _positive(v)


class JointGains(CartesianGains):
    """Gains of a joint PD (2.18, 2.22); vectors have one value per joint of the task."""


class ComGains(CartesianGains):
    """Gains of the CoM PD; vectors have three values."""


class FieldGains(_Spec):
    """A radial potential field (2.19, 5.1–5.3) on the position of a Cartesian task.

    Attributes:
        kp: gain of the repulsive velocity (m/s).
        influence_distance: ``d_0`` (m).
        alpha: steepness of the sigmoid 5.2.
        max_output: saturation (m/s), or none.
        damping: on acceleration level, ``K_d`` of ``K_d (v_f − v)`` tracking the
            field's velocity (1/s).
    """

    kp: Scalar = 1.0
    influence_distance: Scalar = 0.5
    alpha: Scalar = 6.0
    max_output: Vector | None = None
    damping: Scalar = 8.0

    @field_validator("influence_distance", "alpha")
    @classmethod
    def _pos(cls, v):
        return _positive(v)


class LimitGains(_Spec):
    """Joint-limit avoidance (2.20) on a joint task; weights follow the activation (5.3).

    Attributes:
        kp: gain (rad/s).
        influence_distance: ``d_0`` (rad).
        alpha: steepness of the sigmoid 5.2.
        max_output: saturation (rad/s), or none.
        kv: on acceleration level, ``K_v`` of ``K_v (q̇_d − q̇)`` (1/s).
    """

    kp: Vector = 1.0
    influence_distance: Vector = 0.1
    alpha: Scalar = 6.0
    max_output: Vector | None = None
    kv: Scalar = 20.0


Gains = CartesianGains | FieldGains | LimitGains


class TaskControllerSpec(_Spec):
    """The feedback law of one task, per scene level.

    Attributes:
        type: ``pose`` (Cartesian PD on a Cartesian task), ``joint`` (joint PD on a
            joint task), ``com`` (CoM PD), ``field`` (radial potential field on a
            Cartesian task), ``joint_limits`` (limit avoidance on a joint task).
        velocity: its gains on velocity-level scenes.
        acceleration: its gains on acceleration-level scenes.
        target: initial setpoint: ``current`` (the state when built) or ``default``
            (the robot's default posture; joint controllers only).
        center: field centre in the task's root frame (m); ``field`` only.
    """

    type: Literal["pose", "joint", "com", "field", "joint_limits"]
    velocity: dict[str, Any] | None = None
    acceleration: dict[str, Any] | None = None
    target: Literal["current", "default"] = "current"
    center: list[Scalar] | None = None

    @model_validator(mode="after")
    def _check(self):
        cls = CONTROLLER_GAINS[self.type]
        if self.velocity is None and self.acceleration is None:
            raise ValueError("@velocity: give the gains of at least one scene level")
        for level in ("velocity", "acceleration"):
            block = getattr(self, level)
            if block is None:
                continue
            try:
                cls(**block)
            except ValidationError as err:
                e = format_validation_error(err)
                raise ValueError(f"@{level}.{e.field}: {e.reason}") from None
            except TypeError as err:
                raise ValueError(f"@{level}: {err}") from None
        if self.center is not None:
            if self.type != "field":
                raise ValueError(f"@center: only a field has a centre, not {self.type!r}")
            _count(self.center, 3)
        if self.target == "default" and self.type != "joint":
            raise ValueError("@target: 'default' is the default posture of a joint controller")
        return self

    def gains(self, level: str) -> Gains:
        """The validated gains of ``level``.

        Raises:
            SpecError: no gains for that level (field ``velocity``/``acceleration``).
        """
        block = getattr(self, level)
        if block is None:
            raise SpecError(level, f"a {level}-level scene needs the {level} gains")
        return CONTROLLER_GAINS[self.type](**block)


CONTROLLER_GAINS: dict[str, type[_Spec]] = {
    "pose": CartesianGains,
    "joint": JointGains,
    "com": ComGains,
    "field": FieldGains,
    "joint_limits": LimitGains,
}
#: task types each controller type drives
CONTROLLER_TASKS = {
    "pose": "cartesian",
    "joint": "joint",
    "com": "com",
    "field": "cartesian",
    "joint_limits": "joint",
}


class TaskSpec(_Spec):
    """One task (thesis 4.3, 6.2.1).

    Attributes:
        name: unique task name.
        type: ``cartesian`` (relative twist of ``tip`` w.r.t. ``root`` in
            ``ref_frame``), ``joint`` (a list of joints) or ``com``.
        root: root frame of the virtual chain (cartesian).
        tip: tip frame (cartesian).
        ref_frame: frame of the task variables (cartesian); default ``root``.
        joints: joint names, or ``actuated`` for every actuated joint (joint).
        weights: one weight per task variable, or one for all.
        priority: strict priority level, 0 the highest.
        activation: factor in [0, 1] on all weights.
        controller: the feedback law driving it, or none (references set by the caller).
    """

    name: str = Field(min_length=1)
    type: Literal["cartesian", "joint", "com"]
    root: str | None = None
    tip: str | None = None
    ref_frame: str | None = None
    joints: list[str] | Literal["actuated"] | None = None
    weights: Vector = 1.0
    priority: int = Field(0, ge=0)
    activation: Scalar = Field(1.0, ge=0.0, le=1.0)
    controller: TaskControllerSpec | None = None

    @field_validator("weights")
    @classmethod
    def _weights(cls, v):
        return _nonnegative(v)

    @model_validator(mode="after")
    def _check(self):
        t = self.type
        if t == "cartesian":
            for f in ("root", "tip"):
                if not getattr(self, f):
                    raise ValueError(f"@{f}: a cartesian task needs a {f} frame")
            if self.root == self.tip:
                raise ValueError(f"@tip: root and tip are the same frame {self.root!r}")
            if self.joints is not None:
                raise ValueError("@joints: only joint tasks have joints")
        else:
            for f in ("root", "tip", "ref_frame"):
                if getattr(self, f) is not None:
                    raise ValueError(f"@{f}: only cartesian tasks have frames")
        if t == "joint":
            if self.joints is None or (isinstance(self.joints, list) and not self.joints):
                raise ValueError("@joints: a joint task needs joints (a list or 'actuated')")
            if isinstance(self.joints, list) and len(set(self.joints)) != len(self.joints):
                raise ValueError("@joints: contain duplicates")
        elif self.joints is not None:
            raise ValueError("@joints: only joint tasks have joints")
        if t in TASK_DIMS:
            try:
                _count(self.weights, TASK_DIMS[t])
            except ValueError as err:
                raise ValueError(f"@weights: {err}") from None
        elif isinstance(self.joints, list):
            try:
                _count(self.weights, len(self.joints))
            except ValueError as err:
                raise ValueError(f"@weights: {err}") from None
        c = self.controller
        if c is not None and CONTROLLER_TASKS[c.type] != t:
            raise ValueError(
                f"@controller.type: a {c.type!r} controller drives {CONTROLLER_TASKS[c.type]} "
                f"tasks, not {t}"
            )
        return self


class LimitsSpec(_Spec):
    """Limits the scene enforces (``None``: the scene's default).

    Attributes:
        position: joint (actuator) position limits.
        velocity: joint (actuator) velocity limits.
        gain: fraction γ of the distance to a position limit allowed per period.
        torque: torque limits per actuated joint (N·m), or one for all; default the
            robot's effort limits (torque-level scenes).
    """

    position: bool | None = None
    velocity: bool | None = None
    gain: Scalar | None = Field(None, gt=0.0, le=1.0)
    torque: Vector | None = None

    @field_validator("torque")
    @classmethod
    def _torque(cls, v):
        return _positive(v)


class SceneSpec(_Spec):
    """The scene (table 6.3) and its settings (keyword arguments of its class).

    Attributes:
        type: scene name.
        settings: further constructor arguments (e.g. ``reduced``, ``friction``,
            ``contact_gains``, ``regularization``); checked against the scene at build.
    """

    type: SceneName
    settings: dict[str, Any] = Field(default_factory=dict)

    @property
    def level(self) -> str:
        """``velocity`` or ``acceleration``."""
        return SCENE_LEVELS[self.type]


class SolverSpec(_Spec):
    """The solver and its settings (keyword arguments of its class, e.g. ``eps_abs``)."""

    type: Literal["hls", "qp"]
    settings: dict[str, Any] = Field(default_factory=dict)


class LoopSpec(_Spec):
    """Settings of the torque loop (joint PD around the feed-forward, section 6.2.2).

    Attributes:
        kp: joint PD stiffness (N·m/rad), default 10 % of the servos'.
        kd: joint PD damping (N·m·s/rad), default 10 % of the servos'.
    """

    kp: Vector | None = None
    kd: Vector | None = None


class ControllerSpec(_Spec):
    """A whole-body controller as data; see the module docstring.

    Attributes:
        robot: catalog robot name.
        rate_hz: control rate (Hz); velocity scenes turn position limits into velocity
            bounds over one period.
        tasks: the tasks, in scene order.
        contacts: frames in rigid contact with the world.
        locked_joints: joints the solver must not move (least-squares weight 0).
        limits: limits the scene enforces.
        scene: the scene.
        solver: the solver.
        loop: torque-loop settings (acceleration-level scenes).
    """

    robot: str = Field(min_length=1)
    rate_hz: Scalar = Field(500.0, gt=0.0)
    tasks: list[TaskSpec] = Field(min_length=1)
    contacts: list[str] = Field(default_factory=list)
    locked_joints: list[str] = Field(default_factory=list)
    limits: LimitsSpec = Field(default_factory=LimitsSpec)
    scene: SceneSpec
    solver: SolverSpec
    loop: LoopSpec = Field(default_factory=LoopSpec)

    @model_validator(mode="after")
    def _check(self):
        seen: dict[str, int] = {}
        for i, t in enumerate(self.tasks):
            if t.name in seen:
                raise ValueError(f"@tasks[{i}].name: duplicate task name {t.name!r}")
            seen[t.name] = i
        if len(set(self.contacts)) != len(self.contacts):
            raise ValueError("@contacts: contain duplicates")
        return self

    # -- loading and saving --------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Any) -> ControllerSpec:
        """Validate plain data.

        Raises:
            SpecError: naming the first bad field.
        """
        if not isinstance(data, dict):
            raise SpecError("", f"a controller spec is a mapping, got {type(data).__name__}")
        try:
            return cls.model_validate(data)
        except ValidationError as err:
            raise format_validation_error(err) from None

    @classmethod
    def from_yaml(cls, text: str) -> ControllerSpec:
        """Parse and validate YAML (JSON is YAML too).

        Raises:
            SpecError: not YAML (field ``""``), or a bad field.
        """
        return cls.from_dict(_parse(yaml.safe_load, yaml.YAMLError, "YAML", text))

    @classmethod
    def from_json(cls, text: str) -> ControllerSpec:
        """Parse and validate JSON."""
        return cls.from_dict(_parse(json.loads, json.JSONDecodeError, "JSON", text))

    @classmethod
    def from_file(cls, path: str | Path) -> ControllerSpec:
        """Load a ``.yaml``/``.yml`` or ``.json`` file."""
        path = Path(path)
        text = path.read_text()
        return cls.from_json(text) if path.suffix == ".json" else cls.from_yaml(text)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (``from_dict`` of it gives an equal spec)."""
        return self.model_dump(mode="json", exclude_none=True)

    def to_yaml(self) -> str:
        """YAML text of :meth:`to_dict`."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)

    def to_json(self) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), indent=1)

    # -- derived specs -------------------------------------------------------------------
    def task(self, name: str) -> TaskSpec:
        """The task called ``name`` (``KeyError`` listing the names)."""
        for t in self.tasks:
            if t.name == name:
                return t
        raise KeyError(f"no task {name!r}; tasks: {', '.join(t.name for t in self.tasks)}")

    def replace(self, **changes) -> ControllerSpec:
        """A validated copy with top-level fields replaced (plain data or spec objects)."""
        data = self.to_dict()
        for k, v in changes.items():
            data[k] = v.to_dict() if isinstance(v, ControllerSpec) else _plain(v)
        return ControllerSpec.from_dict(data)

    def with_task(self, name: str, **changes) -> ControllerSpec:
        """A validated copy with fields of task ``name`` replaced."""
        self.task(name)
        data = self.to_dict()
        for t in data["tasks"]:
            if t["name"] == name:
                t.update({k: _plain(v) for k, v in changes.items()})
        return ControllerSpec.from_dict(data)


def _plain(value):
    if isinstance(value, BaseModel):
        return value.model_dump(mode="json", exclude_none=True)
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value
