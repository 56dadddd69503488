"""A robot's model as plain numbers (the robot-spec equality test compares against it).

``python -m tests.robots.fingerprint`` rewrites ``fingerprints.json`` from the robots as
the catalog builds them now; the file in the repository was written by the hand-written
Python definitions the spec files replaced, so the test compares the files against
those definitions.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

STORED = Path(__file__).with_name("fingerprints.json")
ROBOTS = ["panda", "dual_panda", "g1", "hybrid_ankle_legs", "hybrid_elbow_arm"]


def _se3(m: pin.SE3) -> list[float]:
    return [*m.translation.tolist(), *m.rotation.reshape(-1).tolist()]


def _mesh(path: str) -> str:
    # converted meshes are named after a hash of their absolute source path: drop it
    return re.sub(r"-[0-9a-f]{16}$", "", Path(path).stem) + Path(path).suffix if path else ""


def _geometry(gm: pin.GeometryModel) -> list[dict]:
    return [
        {
            "name": go.name,
            "joint": int(go.parentJoint),
            "frame": int(go.parentFrame),
            "placement": _se3(go.placement),
            "type": type(go.geometry).__name__,
            "mesh": _mesh(go.meshPath),
            "scale": np.asarray(go.meshScale).tolist(),
        }
        for go in gm.geometryObjects
    ]


def configurations(robot, n: int = 3, seed: int = 11) -> list[np.ndarray]:
    """``q0`` and ``n`` random configurations inside the limits (fixed seed)."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.position_limits
    out = [robot.q0.copy()]
    for _ in range(n):
        q = robot.q0.copy()
        q[robot.actuated_q] = rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo))
        if robot.floating_base:
            q[:3] += rng.normal(scale=0.1, size=3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        out.append(q)
    return out


def site_poses(robot, qs) -> dict[str, list[list[float]]]:
    """MuJoCo site positions and rotation matrices at each configuration of ``qs``."""
    m = robot.mj_model
    d = mujoco.MjData(m)
    out: dict[str, list[list[float]]] = {}
    for q in qs:
        d.qpos[:] = robot.q_to_mj(q)
        mujoco.mj_kinematics(m, d)
        for i in range(m.nsite):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, i)
            out.setdefault(name, []).append([*d.site_xpos[i].tolist(), *d.site_xmat[i].tolist()])
    return out


def fingerprint(robot) -> dict:
    """Names, frames, inertias, limits, geometry, MuJoCo arrays and site poses of ``robot``."""
    model, m = robot.model, robot.mj_model
    qs = configurations(robot)

    def mj_names(kind, count):
        return [mujoco.mj_id2name(m, kind, i) for i in range(count)]

    fp = {
        "name": robot.name,
        "floating_base": bool(robot.floating_base),
        "frames": dict(robot.frames),
        "contact_frames": {k: list(v) for k, v in robot.contact_frames.items()},
        "actuated_joints": list(robot.actuated_joints),
        "servo_kp": robot.servo_kp.tolist(),
        "servo_kv": robot.servo_kv.tolist(),
        "q0": robot.q0.tolist(),
        "pin": {
            "nq": model.nq,
            "nv": model.nv,
            "joints": [model.names[j] for j in range(model.njoints)],
            "joint_types": [model.joints[j].shortname() for j in range(model.njoints)],
            "parents": list(model.parents),
            "placements": [_se3(p) for p in model.jointPlacements],
            "masses": [float(i.mass) for i in model.inertias],
            "levers": [i.lever.tolist() for i in model.inertias],
            "inertias": [i.inertia.reshape(-1).tolist() for i in model.inertias],
            "lower": model.lowerPositionLimit.tolist(),
            "upper": model.upperPositionLimit.tolist(),
            "velocity": model.velocityLimit.tolist(),
            "effort": model.effortLimit.tolist(),
            "armature": model.armature.tolist(),
            "damping": model.damping.tolist(),
            "frames": [
                [f.name, int(f.parentJoint), int(f.parentFrame), int(f.type), _se3(f.placement)]
                for f in model.frames
            ],
            "collision": _geometry(robot.collision_model),
            "visual": _geometry(robot.visual_model),
        },
        "mujoco": {
            "sizes": [m.nbody, m.njnt, m.ngeom, m.nsite, m.nu, m.nmesh, m.neq, m.nq, m.nv],
            "bodies": mj_names(mujoco.mjtObj.mjOBJ_BODY, m.nbody),
            "body_mass": m.body_mass.tolist(),
            "body_inertia": m.body_inertia.tolist(),
            "body_pos": m.body_pos.tolist(),
            "joints": mj_names(mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
            "jnt_range": m.jnt_range.tolist(),
            "dof_damping": m.dof_damping.tolist(),
            "dof_armature": m.dof_armature.tolist(),
            "actuators": mj_names(mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
            "gainprm": m.actuator_gainprm[:, :3].tolist(),
            "biasprm": m.actuator_biasprm[:, :3].tolist(),
            "ctrlrange": m.actuator_ctrlrange.tolist(),
            "geom_size": m.geom_size.tolist(),
            "timestep": m.opt.timestep,
        },
        "site_q": [q.tolist() for q in qs],
        "site_poses": site_poses(robot, qs),
    }
    if hasattr(robot, "loops"):
        fp["hybrid"] = {
            "loops": [[lp.name, lp.frame_a, lp.frame_b, list(lp.rows)] for lp in robot.loops],
            "independent_joints": list(robot.independent_joints),
            "n_constraint_models": len(robot.constraint_models),
            "serial_joints": list(robot.serial.actuated_joints) if robot.serial else [],
        }
    return fp


def main() -> int:
    """Rewrite the stored fingerprints from the catalog as it builds the robots now."""
    import robots

    data = {name: fingerprint(robots.load(name)) for name in ROBOTS}
    STORED.write_text(json.dumps(data, indent=None, sort_keys=True) + "\n")
    print(f"wrote {STORED} ({STORED.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
