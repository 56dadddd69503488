"""Pinocchio and MuJoCo agree on a robot: site poses and Jacobians in random states."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from .robot import Robot

#: largest difference (m, rad, or unitless) pinocchio and MuJoCo may show
AGREEMENT_TOLERANCE = 1e-6


def random_configuration(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """A configuration inside the joint limits (2 % margin), random base pose if floating."""
    lo, hi = robot.position_limits
    q = robot.q0.copy()
    margin = 0.02 * (hi - lo)
    q[robot.actuated_q] = rng.uniform(lo + margin, hi - margin)
    if robot.floating_base:
        q[:3] = rng.normal(size=3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
    return q


def pin_mujoco_agreement(robot: Robot, n: int = 20, seed: int = 7) -> tuple[float, float]:
    """Largest differences of task-frame site poses and 6×nv world-aligned Jacobians.

    Args:
        robot: the robot.
        n: random configurations checked.
        seed: random seed.

    Returns:
        ``(pose_error, jacobian_error)``: max-abs differences of positions (m) and
        rotation matrices, and of the Jacobians (pinocchio's mapped to MuJoCo's ``qvel``).
    """
    model, data = robot.model, robot.model.createData()
    mj_model = robot.mj_model
    mj_data = mujoco.MjData(mj_model)
    rng = np.random.default_rng(seed)
    jacp, jacr = np.zeros((3, mj_model.nv)), np.zeros((3, mj_model.nv))
    worst_pose = worst_jac = 0.0
    frames = [t for t, f in robot.frames.items() if f != "universe"]
    for _ in range(n):
        q = random_configuration(robot, rng)
        mj_data.qpos[:] = robot.q_to_mj(q)
        mujoco.mj_kinematics(mj_model, mj_data)
        mujoco.mj_comPos(mj_model, mj_data)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        T = robot.v_mj_map(q)
        for task_frame in frames:
            sid, fid = robot.mj_site_id(task_frame), robot.frame_id(task_frame)
            oMf = data.oMf[fid]
            worst_pose = max(
                worst_pose,
                np.abs(mj_data.site_xpos[sid] - oMf.translation).max(),
                np.abs(mj_data.site_xmat[sid].reshape(3, 3) - oMf.rotation).max(),
            )
            mujoco.mj_jacSite(mj_model, mj_data, jacp, jacr, sid)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            worst_jac = max(worst_jac, np.abs(J @ T - np.vstack([jacp, jacr])).max())
    return float(worst_pose), float(worst_jac)
