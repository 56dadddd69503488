"""Shared configuration of the TSID tests: the g1 balance controller and CoM trajectories."""

from __future__ import annotations

import numpy as np

from wbc.bindings import CartesianBinding, JointBinding
from wbc.com import CoMBinding, CoMTask
from wbc.controllers.acceleration import (
    CartesianAccelerationController,
    CoMPositionController,
    JointAccelerationController,
)
from wbc.robot_model import RobotModel
from wbc.scenes.acceleration_tsid import AccelerationTSIDScene
from wbc.tasks import CartesianTask, JointTask

FEET = ("left_foot", "right_foot")


def balance_tasks(robot):
    """CoM, torso orientation, both hands (world positions), posture."""
    leg = [any(k in j for k in ("hip", "knee", "ankle")) for j in robot.actuated_joints]
    posture_w = np.where(leg, 0.01, 0.5)
    return [
        CoMTask("com", 10.0),
        CartesianTask("torso", "world", "torso", weights=[0, 0, 0, 5, 5, 5]),
        CartesianTask("left_hand", "world", "left_hand", weights=[1, 1, 1, 0, 0, 0]),
        CartesianTask("right_hand", "world", "right_hand", weights=[1, 1, 1, 0, 0, 0]),
        JointTask("posture", robot.actuated_joints, weights=posture_w),
    ]


def balance_controller(robot, reduced=False, com_kp=100.0, **scene_kw):
    """Model, TSID scene and bindings of the standing g1 (model updated at ``robot.q0``)."""
    model = RobotModel(robot)
    model.update(robot.q0)
    tasks = balance_tasks(robot)
    scene_kw.setdefault("contact_gains", (400.0, 40.0))
    scene = AccelerationTSIDScene(model, tasks, contacts=FEET, reduced=reduced, **scene_kw)
    com, torso, lh, rh, posture = tasks
    bindings = [
        CoMBinding(com, CoMPositionController(kp=com_kp), model),
        CartesianBinding(torso, CartesianAccelerationController(kp=100.0), model),
        CartesianBinding(lh, CartesianAccelerationController(kp=50.0), model),
        CartesianBinding(rh, CartesianAccelerationController(kp=50.0), model),
        JointBinding(posture, JointAccelerationController(posture.dim, kp=50.0), model),
    ]
    return model, scene, bindings


def cosine_path(t: float, waypoints):
    """Offset, velocity, acceleration at ``t`` along ``[(t_i, offset_i), ...]``.

    Between waypoints the offset follows ``(1 − cos)/2`` blends (zero velocity at
    every waypoint); before the first and after the last it is constant.
    """
    times = [w[0] for w in waypoints]
    pts = [np.asarray(w[1], dtype=float) for w in waypoints]
    zero = np.zeros_like(pts[0])
    if t <= times[0]:
        return pts[0].copy(), zero, zero.copy()
    for i in range(len(times) - 1):
        t0, t1, p0, p1 = times[i], times[i + 1], pts[i], pts[i + 1]
        if t < t1:
            T = t1 - t0
            w = np.pi / T
            s = t - t0
            d = p1 - p0
            return (
                p0 + d * (1 - np.cos(w * s)) / 2,
                d * w * np.sin(w * s) / 2,
                d * w * w * np.cos(w * s) / 2,
            )
    return pts[-1].copy(), zero, zero.copy()
