"""Pydantic models of the REST API (request and response bodies)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, computed_field, model_serializer

from sessions.store import demo_title
from wbc.limits import MAX_WEIGHT, QUATERNION_TOLERANCE, WORKSPACE_RADIUS

#: a stored object's id (12 lowercase hex digits), stated in the schema
Id = Annotated[str, Field(pattern=r"^[0-9a-f]{12}$", description="12 lowercase hex digits")]
#: a coordinate of a position within the workspace (m, wbc.limits.WORKSPACE_RADIUS)
Coordinate = Annotated[float, Field(ge=-WORKSPACE_RADIUS, le=WORKSPACE_RADIUS)]
#: a unit-quaternion component (wbc.limits.check_unit_quaternion checks the norm)
QuaternionPart = Annotated[
    float, Field(ge=-1.0 - QUATERNION_TOLERANCE, le=1.0 + QUATERNION_TOLERANCE)
]
#: a task weight (wbc.limits.MAX_WEIGHT)
Weight = Annotated[float, Field(ge=0.0, le=MAX_WEIGHT)]


class Strict(BaseModel):
    """A request body: unknown fields are an error."""

    model_config = ConfigDict(extra="forbid")


class ErrorItem(BaseModel):
    """One problem with a request."""

    loc: list[str] = Field(description="where: body/query/path, then the field's parts")
    field: str | None = Field(description="the offending field, dotted (``a.b.0``), or None")
    msg: str = Field(description="what is wrong with it")


class ErrorBody(BaseModel):
    """Every error response."""

    detail: str = Field(description="why the request failed (one line)")
    field: str | None = Field(None, description="the offending field, when one is to blame")
    errors: list[ErrorItem] = Field([], description="every problem found, the field as data")


class ContextVariableOut(BaseModel):
    """A context variable as stored."""

    name: str
    kind: Literal["real", "categorical"]
    unit: str = ""
    default: float | str | None = None
    low: float | None = None
    high: float | None = None
    categories: list[str] | None = None

    @model_serializer(mode="wrap")
    def _stored_form(self, handler):
        # as stored: a real variable has no ``categories``, a categorical no range
        return {k: v for k, v in handler(self).items() if v is not None or k == "default"}


class Health(BaseModel):
    """``GET /api/health``."""

    status: Literal["ok", "degraded"] = Field(
        description="degraded while the control loop is down or stalled"
    )
    loop_hz: float = Field(description="measured control-loop rate over the last second (Hz)")
    loop_rate_hz: float = Field(description="nominal control-loop rate (Hz)")
    missed_deadlines: int = Field(description="cycles that started more than a period late")
    cycles: int
    last_cycle_us: float
    robot: str
    jobs_running: int
    rerun: bool = Field(description="whether the rerun hub runs")
    viser: bool = Field(description="whether the viser scene runs")
    diverged: int = Field(0, description="simulation divergences caught (state restored)")
    fallbacks: int = Field(0, description="QP solves that fell back to damped least squares")
    diverged_since_reset: int = Field(0, description="divergences since the last reset")
    fallbacks_since_reset: int = Field(0, description="QP fallbacks since the last reset")
    fallen: bool = Field(False, description="a floating base fell (cleared by a reset)")
    loop_impl: Literal["thread", "process"] = Field(description="where the control loop runs")
    loop_alive: bool = Field(description="whether the loop's thread or process runs")
    loop_stalled: bool = Field(description="no cycle finished for over a second")
    loop_heartbeat_age_s: float = Field(description="seconds since the last finished cycle")
    loop_restarts: int = Field(description="loop processes restarted after a crash or stall")
    web_stalls: int = Field(description="server stalls over 1 s seen by the loop process")


class RobotOut(BaseModel):
    """A catalog robot."""

    name: str
    frames: list[str]
    actuated_joints: list[str]
    floating_base: bool
    nq: int
    nv: int


class ContextVariableIn(Strict):
    """A context variable (real with unit and range, or categorical)."""

    name: str
    kind: Literal["real", "categorical"]
    unit: str = ""
    low: float | None = None
    high: float | None = None
    categories: list[str] = []
    default: float | str | None = None


class SessionIn(Strict):
    """``POST /api/sessions``."""

    name: str
    robot: str
    task_frames: list[str]
    context_schema: list[ContextVariableIn] = []
    description: str = ""


class SessionPatch(Strict):
    """``PATCH /api/sessions/{id}``."""

    name: str | None = None
    description: str | None = None


class SessionOut(BaseModel):
    """A session."""

    id: str
    name: str
    robot: str
    task_frames: list[str]
    context_schema: list[ContextVariableOut]
    description: str
    created: float
    updated: float
    n_demonstrations: int = 0
    n_models: int = 0


class DemoOut(BaseModel):
    """A demonstration's metadata."""

    id: str
    session_id: str
    label: str
    context: dict[str, Any]
    n_samples: int
    duration: float
    source: str
    file: str
    sha256: str
    created: float

    @computed_field(description="the label, or 'demo · MM-DD hh:mm:ss' (take time) without one")
    @property
    def title(self) -> str:
        """What pickers show."""
        return self.label or demo_title(self.created)


class DemoArraysIn(Strict):
    """Arrays of a demonstration (see the Parquet column documentation)."""

    t: list[float]
    q: list[list[float]]
    qd: list[list[float]]
    pairs: list[str] = Field(description="frame pairs as 'a~b', in the session's order")
    poses: list[list[list[float]]] = Field(description="(N, P, 6): position (m), log R (rad)")
    twists: list[list[list[float]]] = Field(description="(N, P, 6): linear, angular velocity")


class DemoIn(Strict):
    """``POST /api/sessions/{id}/demonstrations``."""

    context: dict[str, Any]
    label: str = ""
    arrays: DemoArraysIn


class DemoPatch(Strict):
    """``PATCH …/demonstrations/{id}``: relabel."""

    label: str | None = None
    context: dict[str, Any] | None = None


class TrashedDemoOut(DemoOut):
    """A demonstration in the trash (row and file kept until it is purged)."""

    trashed: float = Field(description="when it was trashed (s since the epoch)")
    reason: Literal["deleted", "trimmed", "untrimmed"] = Field(
        description="deleted; replaced by a trimmed version; or a trimmed version whose "
        "original was restored"
    )
    replaced_by: str | None = Field(description="id of the trimmed version, for trimmed")


class TrimIn(Strict):
    """``POST …/demonstrations/{id}/trim``: the samples to keep, from its first sample."""

    start: float = Field(ge=0.0, allow_inf_nan=False, description="first kept time (s)")
    end: float = Field(gt=0.0, allow_inf_nan=False, description="last kept time (s)")


class TrimRangeOut(BaseModel):
    """A range of a demonstration's samples (s from its first sample)."""

    start: float = Field(description="time of the first kept sample (s)")
    end: float = Field(description="time of the last kept sample (s)")
    first: int = Field(description="index of the first kept sample")
    last: int = Field(description="index of the last kept sample")
    n_kept: int = Field(description="samples kept")
    n_samples: int = Field(description="samples of the whole demonstration")
    duration: float = Field(description="the whole demonstration's duration (s)")


class TrimOut(BaseModel):
    """A trim: the new version (the original is in the trash) and the range it kept."""

    demonstration: DemoOut
    replaces: str = Field(description="id of the original, now in the trash")
    range: TrimRangeOut


class RecordedOut(DemoOut):
    """A stored recording: the demonstration and its automatic idle trim."""

    trim: TrimRangeOut | None = Field(
        None, description="the range kept of the recording; null when nothing was trimmed"
    )
    untrimmed_id: str | None = Field(
        None, description="the untrimmed original, in the trash (restore it to undo the trim)"
    )


class NearestIn(Strict):
    """``POST …/demonstrations/nearest``: the demonstrations nearest a context."""

    context: dict[str, Any]
    k: int = Field(2, ge=1, le=20, description="how many demonstrations")


class NearDemoOut(BaseModel):
    """A demonstration and its z-scored context distance."""

    demonstration: DemoOut
    distance: float = Field(description="distance of the encoded contexts, z-scored per dim")


class RecordingStart(Strict):
    """``POST /api/recording/start``."""

    session_id: Id
    context: dict[str, Any]
    label: str = ""


class RecordingContext(Strict):
    """``PUT /api/recording/context``."""

    context: dict[str, Any]


class RecordingStop(Strict):
    """``POST /api/recording/stop``."""

    label: str | None = None
    trim_idle: bool = Field(
        True, description="cut the still periods at both ends (the original stays in the trash)"
    )


class RecordingOut(BaseModel):
    """State of the recorder."""

    recording: bool
    session_id: str | None = None
    context: dict[str, Any] | None = None
    label: str | None = None
    n_samples: int = 0
    duration: float = 0.0


class JobOut(BaseModel):
    """A job."""

    id: str
    session_id: str | None
    kind: str
    state: Literal["queued", "running", "succeeded", "failed", "cancelled"]
    progress: float
    message: str
    params: dict[str, Any]
    result: dict[str, Any] | None
    error: str | None
    created: float
    started: float | None
    finished: float | None


class JobIn(Strict):
    """``POST /api/jobs``: start a job of any registered kind."""

    kind: str
    session_id: Id | None = None
    params: dict[str, Any] = {}


class TargetIn(Strict):
    """``PUT /api/controller/targets/{frame}``."""

    position: list[Coordinate] = Field(description="world position (m)", min_length=3, max_length=3)
    wxyz: list[QuaternionPart] | None = Field(
        None, description="orientation, a unit quaternion (w, x, y, z)", min_length=4, max_length=4
    )


class TargetOut(BaseModel):
    """An end-effector target or pose."""

    position: list[float]
    wxyz: list[float]


class LoopStatsOut(BaseModel):
    """Counters of the live loop."""

    rate_hz: float = Field(description="nominal control rate (Hz)")
    measured_hz: float = Field(description="cycles in the last second of wall time")
    cycles: int
    missed_deadlines: int = Field(description="cycles that started more than a period late")
    last_cycle_us: float = Field(description="compute time of the last cycle (µs)")
    diverged: int = Field(description="simulation divergences caught (state restored)")
    fallbacks: int = Field(description="QP solves that fell back to damped least squares")
    overruns: int = Field(0, description="fallbacks from solves over the wall-clock budget")
    impl: Literal["thread", "process"] = Field("thread", description="where the loop runs")
    alive: bool = True
    stalled: bool = False
    restarts: int = 0

    fallen: bool = Field(False, description="a floating base fell (cleared by a reset)")
    base_height: float = Field(0.0, description="height of a floating base (m; 0: fixed)")
    loop_residual: float | None = Field(
        None,
        description="largest loop-closure violation (m) the physics left in the last cycle "
        "of a hybrid robot, before the projection closed it (null: no loops, or not measured)",
    )
    mapping_residual: float | None = Field(
        None,
        description="loop residual (m) of the configuration closed on the measured actuators "
        "(null: not an actuation scene)",
    )


class LoopTimingOut(BaseModel):
    """``GET /api/controller/timing``: deadlines and jitter of recent cycles."""

    cycles: int = Field(description="cycles timed since start; pass as ``since`` next time")
    n: int = Field(description="cycles summarized")
    period_s: float
    deadlines_kept: float = Field(description="fraction started and finished in their period")
    lateness_p50_us: float = Field(description="median start lateness (jitter, µs)")
    lateness_p99_us: float
    compute_median_us: float = Field(description="median cycle compute time (µs)")
    compute_p99_us: float
    scheduling: Literal["fifo", "nice", "default"] = Field(
        description="the loop thread's scheduling: real-time FIFO, a lower nice, or neither"
    )


class ControllerOut(BaseModel):
    """``GET /api/controller``."""

    robot: str
    time: float
    q: list[float]
    qd: list[float]
    driven_frames: list[str]
    targets: dict[str, TargetOut]
    poses: dict[str, TargetOut]
    playing: bool
    obstacle: list[float] | None = Field(None, description="obstacle position (m, world)")
    controller: str
    scene: str = Field(description="live scene (wbc.scenes.SCENES name)")
    solver: str = Field(description="live solver (wbc.solvers.SOLVERS name)")
    torque_mode: bool = Field(description="the simulation takes torques (acceleration scenes)")
    task_weights: dict[str, list[float]]
    stats: LoopStatsOut


class TaskOut(BaseModel):
    """A task of the live scene."""

    name: str
    type: str = Field(description="cartesian, joint or com")
    weights: list[float]
    priority: int
    activation: float
    root: str | None = None
    tip: str | None = None
    ref_frame: str | None = None
    joints: list[str] | None = None


class OptimizationRunOut(BaseModel):
    """A finished optimization run: its configuration and result (history, profiles)."""

    id: str
    session_id: str
    model_id: str | None
    config: dict[str, Any]
    result: dict[str, Any]
    created: float


class ControllerChoiceIn(Strict):
    """``PUT /api/controller/scene``: the scene and/or solver of the live loop."""

    scene: str | None = Field(
        None, max_length=100, description="the live scene; unchanged when omitted"
    )
    solver: str | None = Field(
        None, max_length=100, description="the live solver (hls or qp); unchanged when omitted"
    )


class ControllerChoiceOut(BaseModel):
    """One scene/solver pair for the live robot, and why it cannot be chosen if so."""

    scene: str
    solver: str
    available: bool
    reason: str | None = None


class ActiveIn(Strict):
    """``PUT /api/studio/session``."""

    session_id: Id


class StudioOut(BaseModel):
    """``GET /api/studio``: what the landing page shows."""

    active_session: SessionOut | None
    robot: str
    viser_url: str | None
    rerun_url: str | None
    token_required: bool
    controlled_by: str | None
    loop: LoopStatsOut = Field(description="the control loop's figures and health")


class FitIn(Strict):
    """``POST /api/sessions/{id}/models/fit``."""

    model: Literal["gmr", "promp"] = "gmr"
    hyperparameters: dict[str, Any] = {}
    grid: dict[str, list[Any]] = Field({}, description="searched by leave-one-context-out CV")
    # bounds stated for the schema; the fit kind's check enforces them (field params.*)
    n_samples: int = Field(
        100,
        description="samples per demonstration after resampling",
        json_schema_extra={"minimum": 20, "maximum": 1000},
    )
    demonstrations: list[str] | None = Field(None, description="ids; all by default")


class ModelOut(BaseModel):
    """A fitted model's metadata."""

    id: str
    session_id: str
    kind: str
    hyperparameters: dict[str, Any]
    metrics: dict[str, Any]
    demonstrations: list[str]
    file: str
    sha256: str
    created: float
    loco_mae: float | None = Field(
        None, description="leave-one-context-out position error (m, the model card's score)"
    )
    loco_rotation_mae: float | None = Field(
        None, description="leave-one-context-out rotation error (rad)"
    )
    flags: list[str] = Field([], description="why the model card says not to trust it")


class ActiveModelIn(Strict):
    """``PUT /api/sessions/{id}/models/active``: the model Reproduce and Optimize use."""

    model_id: Id


class ActiveModelOut(BaseModel):
    """A session's active model (the picked one, else the newest)."""

    model_id: str | None = Field(description="the active model; null when none is fitted")
    chosen: bool = Field(description="picked by a user; false: the newest model by default")
    model: ModelOut | None = None


class ReproduceIn(Strict):
    """``POST /api/sessions/{id}/reproduce``."""

    model_id: Id
    context: dict[str, Any]
    execute: bool = Field(False, description="play it on the live robot")
    from_robot: bool = Field(True, description="start from the live robot's poses")


class ReproductionOut(BaseModel):
    """Predicted constraints and priorities for a context."""

    id: str | None = None
    t: list[float] = Field(description="phase of each sample (normalized time)")
    names: list[str] = Field(description="constraint variables, 'root-tip/axis'")
    x: list[list[float]] = Field(description="predicted relative poses (m, rad)")
    priorities: list[list[float]] = Field(description="soft priorities in [0, 1] (4.10)")
    goal: list[float]
    reached: int
    duration_s: float
    executed: bool
    start: str = Field(
        "predicted",
        description="'robot': Algorithm 1 ran from the live robot (it stood at a "
        "demonstrated start); 'predicted': from the start predicted for the context",
    )
    approach_s: float = Field(
        0.0, description="seconds the execution spends moving to the start first (s)"
    )
    warnings: list[str] = Field(
        default_factory=list,
        description="extrapolation: context values outside the demonstrated range, "
        "categories never demonstrated",
    )


class TaskPatch(Strict):
    """``PATCH /api/controller/tasks/{name}``."""

    weights: list[Weight] | None = Field(
        None, description="per-variable weights", min_length=1, max_length=1000
    )
    activation: float | None = Field(
        None, ge=0.0, le=1.0, description="factor in [0, 1] on all weights"
    )


class OptimizeIn(Strict):
    """``POST /api/sessions/{id}/optimize``: CMA-ES over RBF priority functions (5.2)."""

    model_id: Id
    context: dict[str, Any] | None = Field(None, description="default: the schema defaults")
    cost: Literal["f1", "f2", "f3", "f4"] = "f1"
    # bounds stated for the schema; the optimize kind's check enforces them (params.*)
    popsize: int = Field(12, json_schema_extra={"minimum": 4, "maximum": 200})
    generations: int = Field(10, json_schema_extra={"minimum": 1, "maximum": 300})
    n_basis: int = Field(
        6, description="RBFs per task", json_schema_extra={"minimum": 2, "maximum": 30}
    )
    steps: int = Field(100, json_schema_extra={"minimum": 20, "maximum": 400})


class ObstacleIn(Strict):
    """``PUT /api/controller/obstacle``."""

    position: list[Coordinate] = Field(description="world position (m)", min_length=3, max_length=3)


class HyperparameterOut(BaseModel):
    """One hyper-parameter of a model kind, as the Fit dialog shows it."""

    name: str
    default: Any = Field(description="the studio's default for this session")
    type: str = Field(description="integer, real, boolean or choice")
    low: float | None = None
    high: float | None = None
    closed: str | None = Field(None, description="which bounds belong: left, right, both, neither")
    options: list[str] | None = Field(None, description="the choices (type choice)")
    nullable: bool = Field(False, description="null is accepted")
    preset: bool = Field(False, description="set by the studio's presets (shown first)")
    description: str = ""


class ModelKindOut(BaseModel):
    """``GET …/models/kinds``: a model kind a session can fit."""

    kind: Literal["gmr", "promp"]
    hyperparameters: list[HyperparameterOut]


class TaskErrorsOut(BaseModel):
    """Pose errors of one task over a rollout (m, rad)."""

    position_mean: float
    position_max: float
    position_end: float
    rotation_mean: float
    rotation_max: float
    rotation_end: float


class RolloutMetricsOut(BaseModel):
    """What one rollout of a side-by-side run measured."""

    costs: dict[str, float | None] = Field(description="f1–f4 (5.13–5.16); null: diverged")
    terms: dict[str, float | None] = Field(
        description="tracking (keep, m/rad), goal (goal task, m/rad), kinetic_energy, "
        "max_jerk (rad/s³): the terms of 5.12"
    )
    tasks: dict[str, TaskErrorsOut]
    diverged: bool
    duration_s: float


class SideBySideOut(BaseModel):
    """Initial and optimized priorities rolled out in the same conditions."""

    kinematic: dict[str, RolloutMetricsOut] = Field(
        description="the optimizer's own kinematic rollouts, by profile (initial, optimized)"
    )
    physics: dict[str, RolloutMetricsOut] = Field(
        description="the same WBC on the MuJoCo simulation with joint servos, by profile"
    )


class GenerationOut(BaseModel):
    """One CMA-ES generation: the best cost so far and the generation's median."""

    generation: int
    best: float
    median: float


class OptimizationOut(BaseModel):
    """``GET …/optimizations/{id}``: a run's priority functions and costs."""

    id: str
    session_id: str
    model_id: str | None
    created: float
    config: dict[str, Any]
    cost: str = Field(description="the objective, f1–f4")
    seed_cost: float = Field(description="objective of the initial (learned) priorities")
    best_cost: float = Field(description="objective of the optimized priorities")
    seed_kept: bool = Field(False, description="no candidate beat the initial priorities")
    rollouts: int
    history: list[GenerationOut]
    tasks: list[str] = Field(description="the frame-pair tasks, in the profiles' order")
    keep: str | None = Field(None, description="the tracked task of the costs")
    goal: str | None = Field(None, description="the goal task of the costs")
    duration_s: float | None = Field(None, description="length of the motion (s)")
    phase: list[float] = Field(description="normalized time of the profile samples")
    initial: list[list[float]] = Field(description="initial priorities, tasks × samples")
    optimized: list[list[float]] = Field(description="optimized priorities, tasks × samples")
    comparison: SideBySideOut | None = Field(
        None, description="side-by-side metrics (runs stored before it existed have none)"
    )


class ApplyIn(Strict):
    """``POST …/optimizations/{id}/apply``."""

    profile: Literal["optimized", "initial"] = Field(
        "optimized", description="which priority functions the live robot runs"
    )


class ApplyOut(BaseModel):
    """The priorities now playing on the live robot."""

    run_id: str
    profile: Literal["optimized", "initial"]
    tasks: list[str]
    times: list[float] = Field(description="s from the start of the trajectory, per sample")
    weights: list[list[float]] = Field(description="task weights, tasks × samples")
    approach_s: float = Field(description="time spent moving to the start first (s)")
    duration_s: float
    started_at: float = Field(description="loop simulation time when it began (s, ±1 cycle)")
