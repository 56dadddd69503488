"""The task set-ups of chapter 5 as :class:`RolloutConfig` builders.

- :func:`panda_circle`: one arm follows a vertical circle, a ball sits on the
  hand's path (fig. 5.3).
- :func:`dual_arm_step`: the left hand makes a step, the right hand keeps its
  pose relative to the left, a vertical bar is in the right gripper's path
  (fig. 5.4, table 5.1); optionally a moving obstacle crossing the workspace
  (the human entering, fig. 5.7).
- :func:`rotate_object`: both hands rotate a held object (the *Rotate Object*
  data set of 4.5.3, fig. 5.8): tasks left, right, keep relative pose. The left
  and right references come from demonstrations in different contexts, so
  they are not consistent with each other and the priorities decide the
  trade-off. :func:`rotate_object_priorities` derives the seed priorities
  from the variance across those demonstrations (4.10).
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from learning.models.base import priorities_from_variance
from learning.optim.priority import RBFPriority
from learning.optim.rollouts import ObstacleTrack, RolloutConfig, TaskReference, WBCParameters
from wbc.collision import Capsule, Sphere
from wbc.robot_model import RobotModel

__all__ = [
    "MANUAL_PARAMETERS",
    "dual_arm_step",
    "panda_circle",
    "rotate_object",
    "rotate_object_priorities",
]

#: table 5.1, manually tuned set (k_p, w, v̄ per task; k_p, d0, v̄ of the avoidance).
MANUAL_PARAMETERS = WBCParameters(
    kp={"left": 1.5, "keep": 2.5},
    weight={"left": 1.0, "keep": 1.0},
    saturation={"left": 0.2, "keep": 0.2},
    avoid_kp=0.1,
    avoid_d0=0.5,
    avoid_saturation=0.5,
)


@functools.lru_cache(maxsize=4)
def _start_poses(robot_name: str) -> dict[str, pin.SE3]:
    import robots

    robot = robots.load(robot_name)
    model = RobotModel(robot)
    model.update(robot.q0)
    return {f: model.frame_pose(f) for f in robot.frames}


def _smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def panda_circle(
    steps: int = 200,
    dt: float = 0.02,
    radius: float = 0.12,
    obstacle: np.ndarray | None = None,
    obstacle_radius: float = 0.05,
    integrator: str = "kinematic",
) -> RolloutConfig:
    """Panda hand on a vertical circle of ``radius`` (m), one loop in ``steps·dt`` s.

    Args:
        steps: control steps.
        dt: control period (s).
        radius: circle radius (m).
        obstacle: sphere centre (m); default on the hand's path at the bottom of
            the circle, three quarters of a turn in (the top of the circle is
            where the wrist already is at the start).
        obstacle_radius: sphere radius (m).
        integrator: ``"kinematic"`` or ``"mujoco"``.
    """
    start = _start_poses("panda")["hand"]
    c = start.translation - np.array([0.0, radius, 0.0])
    phase = 2.0 * np.pi * np.arange(steps) / steps
    pos = c + radius * np.stack([np.zeros(steps), np.cos(phase), np.sin(phase)], axis=1)
    rot = np.repeat(start.rotation[None], steps, axis=0)
    if obstacle is None:
        obstacle = c - np.array([0.0, 0.0, radius])
    links = ("panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_link7", "panda_link6")
    return RolloutConfig(
        "panda",
        (TaskReference("hand", "world", "hand", pos, rot),),
        dt=dt,
        obstacles=(ObstacleTrack("ball", Sphere(obstacle_radius), np.asarray(obstacle, float)),),
        avoid_links=links,
        integrator=integrator,
    )


def dual_arm_step(
    steps: int = 200,
    dt: float = 0.02,
    step: tuple[float, float, float] = (0.0, -0.15, 0.0),
    bar_offset: tuple[float, float] = (0.0, -0.3),
    moving: bool = False,
    integrator: str = "kinematic",
) -> RolloutConfig:
    """Left-hand step with the right hand keeping its relative pose; a bar in its way.

    Args:
        steps: control steps.
        dt: control period (s).
        step: step of the left hand (m, world); the reference jumps at t = 0.
        bar_offset: (x, y) of the vertical bar relative to the right hand's start (m).
        moving: instead of the bar, a person-sized capsule walks across the
            workspace in front of the robot (fig. 5.7) while the left hand follows
            a continuous trajectory.
        integrator: ``"kinematic"`` or ``"mujoco"``.
    """
    poses = _start_poses("dual_panda")
    left0, right0 = poses["left_hand"], poses["right_hand"]
    rel = left0.actInv(right0)
    rot = np.repeat(left0.rotation[None], steps, axis=0)
    keep = TaskReference(
        "keep",
        "left_hand",
        "right_hand",
        np.repeat(rel.translation[None], steps, axis=0),
        np.repeat(rel.rotation[None], steps, 0),
    )
    if not moving:
        left_pos = np.repeat((left0.translation + np.asarray(step))[None], steps, axis=0)
        bar_xy = right0.translation[:2] + np.asarray(bar_offset)
        bar = ObstacleTrack("bar", Capsule(0.02, 0.4), np.r_[bar_xy, right0.translation[2]])
        obstacles = (bar,)
    else:
        s = _smoothstep(np.arange(steps) / (0.6 * steps))
        left_pos = left0.translation + np.outer(s, np.asarray(step))
        # A capsule (a forearm) sweeping in y, 0.12 m in front of the right hand.
        walk = np.linspace(-0.6, 0.3, steps)
        centre = np.stack(
            [
                np.full(steps, right0.translation[0] + 0.12),
                right0.translation[1] + walk,
                np.full(steps, right0.translation[2]),
            ],
            axis=1,
        )
        obstacles = (ObstacleTrack("human", Capsule(0.06, 0.3), centre),)
    left = TaskReference("left", "world", "left_hand", left_pos, rot)
    links = ("right_panda_hand", "right_panda_leftfinger", "right_panda_rightfinger")
    return RolloutConfig(
        "dual_panda",
        (left, keep),
        dt=dt,
        obstacles=obstacles,
        avoid_links=links,
        integrator=integrator,
    )


def _rotate_demo(steps: int, width: float, angle: float, lag: float) -> dict[str, np.ndarray]:
    """Hand poses of one *Rotate Object* demonstration (as 4×4 arrays per step)."""
    poses = _start_poses("dual_panda")
    left0, right0 = poses["left_hand"], poses["right_hand"]
    centre = 0.5 * (left0.translation + right0.translation)
    axis_y = np.array([0.0, 1.0, 0.0])
    out = {"left": [], "right": [], "keep": []}
    t = np.arange(steps) / (steps - 1)
    for k in range(steps):
        for name, M0, sign, tk in (("left", left0, 1.0, t[k]), ("right", right0, -1.0, t[k] - lag)):
            theta = angle * _smoothstep(np.array(tk / 0.8))
            R = pin.exp3(np.array([theta, 0.0, 0.0]))
            arm = sign * 0.5 * width * axis_y
            M = pin.SE3(R @ M0.rotation, centre + R @ arm + np.array([0.0, 0.0, 0.05 * theta]))
            out[name].append(M)
        out["keep"].append(out["left"][-1].actInv(out["right"][-1]))
    return out


def rotate_object(
    steps: int = 200,
    dt: float = 0.02,
    integrator: str = "kinematic",
) -> RolloutConfig:
    """*Rotate Object* on ``dual_panda``: the held object turns 60° about the x axis.

    The left reference is the demonstration with width 0.49 m; the right one
    comes from a demonstration with a wider grip and a phase lag (another
    context), and the keep reference is the relative pose of the first one, so
    the three 6-D tasks (18 rows for 14 arm dofs) conflict.
    """
    a = _rotate_demo(steps, 0.49, np.deg2rad(60.0), 0.0)
    b = _rotate_demo(steps, 0.53, np.deg2rad(60.0), 0.08)
    tasks = []
    for name, root, tip, src in (
        ("left", "world", "left_hand", a["left"]),
        ("right", "world", "right_hand", b["right"]),
        ("keep", "left_hand", "right_hand", a["keep"]),
    ):
        P = np.array([M.translation for M in src])
        R = np.array([M.rotation for M in src])
        tasks.append(TaskReference(name, root, tip, P, R))
    return RolloutConfig("dual_panda", tuple(tasks), dt=dt, integrator=integrator)


def rotate_object_priorities(
    steps: int = 200, n_basis: int = 10, n_demos: int = 5
) -> dict[str, RBFPriority]:
    """Seed priorities from the variance across demonstrations in several contexts (4.10).

    Demonstrations vary the grip width (0.45–0.55 m) and the rotation angle
    (45°–75°); per task the variance of its six pose variables across them is
    averaged, turned into priorities ``1 − σ²/max σ²`` and fitted with K RBFs.
    """
    demos = [
        _rotate_demo(steps, w, np.deg2rad(ang), 0.0)
        for w, ang in zip(
            np.linspace(0.45, 0.55, n_demos), np.linspace(45, 75, n_demos), strict=True
        )
    ]
    var = {}
    for name in ("left", "right", "keep"):
        X = np.array([[np.r_[M.translation, pin.log3(M.rotation)] for M in d[name]] for d in demos])
        var[name] = X.var(axis=0).mean(axis=1)
    names = list(var)
    w = priorities_from_variance(np.concatenate([var[n] for n in names]))
    t = np.arange(steps) / (steps - 1)
    return {
        n: RBFPriority.fit(t, w[i * steps : (i + 1) * steps], n_basis) for i, n in enumerate(names)
    }
