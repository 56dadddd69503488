"""Rollouts: run a WBC configuration on a task and return its :class:`RolloutTrace`.

A rollout drives the real WBC of :mod:`wbc` — :class:`~wbc.robot_model.RobotModel`,
:class:`~wbc.tasks.CartesianTask`, Cartesian P controllers with feed-forward and
saturation (2.17, 4.2), the ``velocity`` scene and the ``hls`` solver (4.1, 5.9) —
plus one :class:`~wbc.controllers.potential_field.RadialPotentialField` per robot
link (5.1, 5.2) whose weight follows the distance (5.3), centred on the closest
obstacle point that :class:`wbc.collision.RobotObstacleDistance` finds.

Two integrators:

- ``kinematic``: no physics, ``q ← q ⊕ q̇ Δt`` (exact for the constant q̇ of a
  cycle, ``pin.integrate``); what the optimizers use by default.
- ``mujoco``: the joint servos of :class:`wbc.sim.Simulation` track the integrated
  q̇ as a position reference at the physics rate (section 6.2.2). The obstacles
  are bodies of the simulation (mocap bodies added to a copy of the robot's
  ``MjSpec``, moved every control cycle) that collide with the robot, so a
  failed avoidance ends in contact rather than in interpenetration.

Soft priorities per task and time step (5.10) are set as the task activation,
the GA's constant weight ``w`` as the task weights.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from wbc.collision import (
    Box,
    Capsule,
    ConvexHull,
    Obstacle,
    RobotObstacleDistance,
    Sphere,
    add_obstacle_bodies,
    obstacle_geom_name,
)
from wbc.composition import build
from wbc.controllers.cartesian import CartesianPositionController
from wbc.controllers.potential_field import RadialPotentialField
from wbc.sim import Simulation, SimulationDiverged
from wbc.spec import ControllerSpec
from wbc.tasks import AvoidanceTask

from .trace import RolloutTrace

__all__ = [
    "ObstacleTrack",
    "Rollout",
    "RolloutConfig",
    "TaskReference",
    "WBCParameters",
    "feedforward_twists",
    "rollout_spec",
]


def feedforward_twists(positions: np.ndarray, rotations: np.ndarray, dt: float) -> np.ndarray:
    """Feed-forward twists ``v_r`` (2.17) of a sampled reference, in its root frame, (S, 6).

    Step k carries the constant twist that moves reference k onto k + 1 in ``dt``
    (``log6`` of the relative pose, rotated from the reference frame into the
    root frame); the last step has none.
    """
    S = len(positions)
    ff = np.zeros((S, 6))
    for k in range(S - 1):
        a = pin.SE3(rotations[k], positions[k])
        b = pin.SE3(rotations[k + 1], positions[k + 1])
        xi = pin.log6(a.actInv(b)).vector / dt
        ff[k, :3] = rotations[k] @ xi[:3]
        ff[k, 3:] = rotations[k] @ xi[3:]
    return ff


@dataclass(frozen=True)
class TaskReference:
    """A Cartesian task and its reference, sampled at the control steps.

    Attributes:
        name: task name (also its key in the trace).
        root: root task frame (``"world"`` for absolute motion).
        tip: tip task frame.
        positions: reference position of ``tip`` in ``root``, (S, 3) (m).
        rotations: reference orientation, (S, 3, 3).
    """

    name: str
    root: str
    tip: str
    positions: np.ndarray
    rotations: np.ndarray

    def __post_init__(self) -> None:
        p = np.asarray(self.positions, dtype=float)
        R = np.asarray(self.rotations, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or R.shape != (p.shape[0], 3, 3):
            raise ValueError(
                f"task {self.name!r}: positions (S, 3) and rotations (S, 3, 3) "
                f"required, got {p.shape}, {R.shape}"
            )
        if not (np.isfinite(p).all() and np.isfinite(R).all()):
            raise ValueError(f"task {self.name!r}: reference contains NaN or infinite values")
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "rotations", R)


@dataclass(frozen=True)
class ObstacleTrack:
    """An obstacle and its world positions over the control steps.

    Attributes:
        name: obstacle name.
        shape: its shape.
        positions: (3,) for a static obstacle or (S, 3) for a moving one (m).
        rotation: fixed world orientation (3×3).
    """

    name: str
    shape: Sphere | Box | Capsule | ConvexHull
    positions: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def position(self, k: int) -> np.ndarray:
        """World position at control step ``k``."""
        p = np.asarray(self.positions, dtype=float)
        return p if p.ndim == 1 else p[min(k, len(p) - 1)]


@dataclass(frozen=True)
class WBCParameters:
    """The tunable parameters of (5.7): per task gain, weight, saturation; avoidance.

    Attributes:
        kp: task name -> proportional gain k_p (1/s).
        weight: task name -> task weight w (all six variables).
        saturation: task name -> v̄ (m/s and rad/s, all components).
        avoid_kp: k_p^A of the potential fields (1/s).
        avoid_d0: influence distance d_0^A (m).
        avoid_saturation: v̄^A (m/s).
    """

    kp: dict[str, float]
    weight: dict[str, float]
    saturation: dict[str, float]
    avoid_kp: float = 0.1
    avoid_d0: float = 0.5
    avoid_saturation: float = 0.5

    #: order of the 9 parameters of (5.7) for tasks (L, K): rows L, K, A.
    @classmethod
    def from_vector(cls, x: np.ndarray, tasks: tuple[str, str] = ("left", "keep")) -> WBCParameters:
        """Decode ``(k_p^L, w^L, v̄^L, k_p^K, w^K, v̄^K, k_p^A, d_0^A, v̄^A)`` (5.7)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (9,):
            raise ValueError(f"x must have the 9 parameters of (5.7), got shape {x.shape}")
        a, b = tasks
        return cls(
            kp={a: x[0], b: x[3]},
            weight={a: x[1], b: x[4]},
            saturation={a: x[2], b: x[5]},
            avoid_kp=float(x[6]),
            avoid_d0=float(x[7]),
            avoid_saturation=float(x[8]),
        )

    def to_vector(self, tasks: tuple[str, str] = ("left", "keep")) -> np.ndarray:
        """Inverse of :meth:`from_vector`."""
        a, b = tasks
        return np.array(
            [
                self.kp[a],
                self.weight[a],
                self.saturation[a],
                self.kp[b],
                self.weight[b],
                self.saturation[b],
                self.avoid_kp,
                self.avoid_d0,
                self.avoid_saturation,
            ]
        )


@dataclass(frozen=True)
class RolloutConfig:
    """What to roll out.

    Attributes:
        robot: catalog robot name.
        tasks: Cartesian tasks with references of S samples each.
        dt: control period (s); a rollout has S steps.
        q0: initial configuration (default the robot's ``q0``).
        obstacles: obstacles (static or moving).
        avoid_links: pinocchio link frames with a potential field each.
        integrator: ``"kinematic"`` or ``"mujoco"``.
        physics_hz: MuJoCo physics rate (Hz), a multiple of 1/dt.
        locked_joints: joints the WBC must not move (the grippers' fingers).
        max_solution_norm: q_max of the adaptive damping (A.14) (rad/s).
    """

    robot: str
    tasks: tuple[TaskReference, ...]
    dt: float = 0.02
    q0: np.ndarray | None = None
    obstacles: tuple[ObstacleTrack, ...] = ()
    avoid_links: tuple[str, ...] = ()
    integrator: str = "kinematic"
    physics_hz: float = 1000.0
    locked_joints: tuple[str, ...] | None = None
    max_solution_norm: float = 10.0

    def __post_init__(self) -> None:
        if self.integrator not in ("kinematic", "mujoco"):
            raise ValueError(f"integrator must be 'kinematic' or 'mujoco', got {self.integrator!r}")
        if not self.tasks:
            raise ValueError("tasks must contain at least one task")
        steps = {len(t.positions) for t in self.tasks}
        if len(steps) != 1:
            raise ValueError(f"all task references must have the same length, got {steps}")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive, got {self.dt!r}")
        if self.avoid_links and not self.obstacles:
            raise ValueError("avoid_links needs at least one obstacle")

    @property
    def steps(self) -> int:
        """Number of control steps S."""
        return len(self.tasks[0].positions)


def rollout_spec(config: RolloutConfig, locked_joints: tuple[str, ...] = ()) -> ControllerSpec:
    """The controller of a rollout: its Cartesian tasks on the ``velocity`` scene, ``hls``.

    The tasks carry no feedback law: the rollout computes the references itself with
    the per-run gains of :class:`WBCParameters` (the avoidance tasks, whose point moves
    with the distance query, are added at build).
    """
    return ControllerSpec.from_dict(
        {
            "robot": config.robot,
            "rate_hz": 1.0 / config.dt,
            "tasks": [
                {"name": t.name, "type": "cartesian", "root": t.root, "tip": t.tip}
                for t in config.tasks
            ],
            "locked_joints": list(locked_joints),
            "scene": {"type": "velocity"},
            "solver": {"type": "hls", "settings": {"max_solution_norm": config.max_solution_norm}},
        }
    )


class Rollout:
    """A reusable rollout of one :class:`RolloutConfig` (one simulator, built once).

    Args:
        config: the configuration.
    """

    def __init__(self, config: RolloutConfig) -> None:
        import robots

        self.config = config
        self.robot = robots.load(config.robot)
        self.q0 = self.robot.q0.copy() if config.q0 is None else np.asarray(config.q0, float)
        pm = self.robot.model
        locked = config.locked_joints
        if locked is None:
            locked = tuple(n for n in pm.names if "finger" in n)
        self.spec = rollout_spec(config, locked)
        self.avoid = [AvoidanceTask(f"avoid_{link}", link) for link in config.avoid_links]
        self.wbc = build(self.spec, self.robot, extra_tasks=self.avoid)
        self.model, self.scene, self.solver = self.wbc.model, self.wbc.scene, self.wbc.solver
        self.tasks = [self.wbc.tasks[t.name] for t in config.tasks]
        self.controllers = [CartesianPositionController() for _ in self.tasks]
        self.references = [
            [pin.SE3(R, p) for p, R in zip(t.positions, t.rotations, strict=True)]
            for t in config.tasks
        ]
        self.feedforward = [
            feedforward_twists(t.positions, t.rotations, config.dt) for t in config.tasks
        ]
        self.distance = None
        if config.obstacles:
            self.distance = RobotObstacleDistance(
                pm, self.robot.collision_model, links=list(config.avoid_links) or None
            )
            for ob in config.obstacles:
                self.distance.set_obstacle(ob.name, ob.shape, pin.SE3(ob.rotation, ob.position(0)))
        self.sim = None
        if config.integrator == "mujoco":
            # Obstacles are physical: mocap bodies in a copy of the robot's spec,
            # colliding with the robot as the world does, moved every cycle.
            model = None
            if config.obstacles:
                spec = self.robot.mj_spec.copy()
                add_obstacle_bodies(
                    spec,
                    [
                        Obstacle(ob.name, ob.shape, pin.SE3(ob.rotation, ob.position(0)))
                        for ob in config.obstacles
                    ],
                )
                model = spec.compile()
            self.sim = Simulation(self.robot, config.physics_hz, model=model)
            self.mocap = [
                int(
                    self.sim.model.body_mocapid[
                        mujoco.mj_name2id(
                            self.sim.model, mujoco.mjtObj.mjOBJ_BODY, obstacle_geom_name(ob.name)
                        )
                    ]
                )
                for ob in config.obstacles
            ]
            self.substeps = int(round(config.dt * config.physics_hz))
            if self.substeps < 1 or abs(self.substeps - config.dt * config.physics_hz) > 1e-9:
                raise ValueError("physics_hz * dt must be a positive integer")

    def run(
        self,
        params: WBCParameters,
        priorities: np.ndarray | None = None,
    ) -> RolloutTrace:
        """Roll out with ``params`` and optional soft priorities (tasks, S) in [0, 1]."""
        cfg = self.config
        S = cfg.steps
        if priorities is not None:
            priorities = np.asarray(priorities, dtype=float)
            if priorities.shape != (len(self.tasks), S):
                raise ValueError(
                    f"priorities must have shape ({len(self.tasks)}, {S}), got {priorities.shape}"
                )
        for t in self.tasks:
            for label, table in (
                ("kp", params.kp),
                ("weight", params.weight),
                ("saturation", params.saturation),
            ):
                if t.name not in table:
                    raise KeyError(f"params.{label} has no entry for task {t.name!r}")
            t.weights = params.weight[t.name]
            t.activation = 1.0
        # Controllers are rebuilt per run: they validate gains and saturations.
        self.controllers = [
            CartesianPositionController(params.kp[t.name], max_output=params.saturation[t.name])
            for t in self.tasks
        ]
        fields = [
            RadialPotentialField(
                params.avoid_kp, params.avoid_d0, max_output=params.avoid_saturation
            )
            for _ in self.avoid
        ]
        model, rm = self.robot.model, self.model
        q = self.q0.copy()
        qd = np.zeros(rm.nv)
        if self.sim is not None:
            self.sim.reset(q)
            self._move_mocap(0)
            q_ref = q[self.robot.actuated_q].copy()
        Q = np.zeros((S, rm.nv))
        QD = np.zeros((S, rm.nv))
        errors = {t.name: np.zeros((S, 6)) for t in self.tasks}
        positions = {t.name: np.zeros((S, 3)) for t in self.tasks}
        velocities = {t.name: np.zeros((S, 6)) for t in self.tasks}
        weights = {t.name: np.zeros(S) for t in self.tasks}
        dist = np.full(S, np.inf)
        diverged = False
        for k in range(S):
            if self.sim is not None:
                q, qd = self.sim.q, self.sim.v
            rm.update(q, qd)
            for i, (t, c) in enumerate(zip(self.tasks, self.controllers, strict=True)):
                pose = rm.relative_pose(t.root, t.tip)
                t.set_reference(c.compute(self.references[i][k], pose, self.feedforward[i][k]))
                if priorities is not None:
                    t.activation = priorities[i, k]
                errors[t.name][k] = c.error
                positions[t.name][k] = pose.translation
                weights[t.name][k] = t.activation
            if self.distance is not None:
                for ob in cfg.obstacles:
                    if np.ndim(ob.positions) == 2:
                        self.distance.move_obstacle(ob.name, pin.SE3(ob.rotation, ob.position(k)))
                if self.sim is not None:
                    self._move_mocap(k)
                links = self.distance.compute_from_data(rm.data, q)
                dist[k] = min(r.distance for r in links)
                by_link = {r.link: r for r in links}
                for a, f in zip(self.avoid, fields, strict=True):
                    r = by_link[a.link]
                    v = f.compute_closest(r.point_robot, r.point_obstacle, r.distance)
                    a.joint_id, a.point[:] = r.joint_id, r.point_robot
                    a.set_reference(v[:3])
                    a.activation = f.activation
            x = self.solver.solve(self.scene.build_problem())
            Q[k] = q if model.nq == model.nv else pin.difference(model, self.q0, q)
            if self.sim is None:
                # Kinematic: the commanded q̇ is the motion, J q̇ = residual + reference.
                res = self.scene.task_residuals(x)
                for t in self.tasks:
                    velocities[t.name][k] = res[t.name] + t.reference
                QD[k] = x
                q = pin.integrate(model, q, x * cfg.dt)
                qd = x
            else:
                for t in self.tasks:
                    velocities[t.name][k] = t.compute_value(rm)
                QD[k] = qd
                q_ref = q_ref + x[self.robot.actuated_v] * cfg.dt
                self.sim.set_position_reference(q_ref, x[self.robot.actuated_v])
                try:
                    self.sim.step(self.substeps)
                except SimulationDiverged:
                    diverged = True
                    break
        if diverged:
            k_end = k
            Q, QD, dist = Q[: k_end + 1], QD[: k_end + 1], dist[: k_end + 1]
            errors = {n: e[: k_end + 1] for n, e in errors.items()}
            positions = {n: e[: k_end + 1] for n, e in positions.items()}
            velocities = {n: e[: k_end + 1] for n, e in velocities.items()}
            weights = {n: e[: k_end + 1] for n, e in weights.items()}
        return RolloutTrace(cfg.dt, Q, QD, errors, positions, velocities, dist, weights, diverged)

    def _move_mocap(self, k: int) -> None:
        """Put the simulator's obstacle bodies where the obstacles are at control step ``k``."""
        d = self.sim.data
        for ob, mid in zip(self.config.obstacles, self.mocap, strict=True):
            d.mocap_pos[mid] = ob.position(k)
            quat = pin.Quaternion(ob.rotation)
            d.mocap_quat[mid] = [quat.w, quat.x, quat.y, quat.z]
