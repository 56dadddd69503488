"""Build a MuJoCo model from the pinocchio models of a robot (``mujoco.MjSpec``).

Building the MuJoCo side from pinocchio's kinematic tree, rather than through
MuJoCo's own URDF importer, makes both agree by construction: the same joint
placements, the same merged inertias of fixed links, and a site for every task
frame at pinocchio's frame placement. (MuJoCo's importer fuses fixed links, drops
frames without mass and gives neither actuators nor a free joint.)
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import mujoco
import numpy as np
import pinocchio as pin

#: contact bits: robot geoms touch the world (floor, objects), never each other.
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 2 | 1

_HINGE = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}
_SLIDE = {"JointModelPX": (1, 0, 0), "JointModelPY": (0, 1, 0), "JointModelPZ": (0, 0, 1)}


def quat_wxyz(rotation: np.ndarray) -> list[float]:
    """Return the MuJoCo (w, x, y, z) quaternion of a rotation matrix."""
    q = pin.Quaternion(rotation)
    return [q.w, q.x, q.y, q.z]


def _joint_axis(jmodel) -> tuple[str, tuple[float, float, float]]:
    name = jmodel.shortname()
    if name in _HINGE:
        return "hinge", _HINGE[name]
    if name in _SLIDE:
        return "slide", _SLIDE[name]
    if name == "JointModelRevoluteUnaligned":
        return "hinge", tuple(jmodel.extract().axis)
    if name == "JointModelPrismaticUnaligned":
        return "slide", tuple(jmodel.extract().axis)
    raise ValueError(f"joint type {name} has no MuJoCo counterpart in wbc-studio")


def _add_geometry(spec, body, go: pin.GeometryObject, *, visual: bool, meshes: dict) -> None:
    geometry = go.geometry
    kind = type(geometry).__name__
    g = body.add_geom()
    g.name = ("vis_" if visual else "col_") + go.name
    g.pos = go.placement.translation.tolist()
    g.quat = quat_wxyz(go.placement.rotation)
    if go.meshPath and kind not in ("Sphere", "Box", "Cylinder", "Capsule"):
        key = (go.meshPath, tuple(np.round(go.meshScale, 9)))
        if key not in meshes:
            mesh = spec.add_mesh()
            mesh.name = f"mesh{len(meshes)}"
            mesh.file = go.meshPath
            mesh.scale = list(go.meshScale)
            meshes[key] = mesh.name
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = meshes[key]
    elif kind == "Sphere":
        g.type, g.size = mujoco.mjtGeom.mjGEOM_SPHERE, [geometry.radius, 0, 0]
    elif kind == "Box":
        g.type, g.size = mujoco.mjtGeom.mjGEOM_BOX, list(geometry.halfSide)
    elif kind == "Cylinder":
        g.type, g.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [geometry.radius, geometry.halfLength, 0]
    elif kind == "Capsule":
        g.type, g.size = mujoco.mjtGeom.mjGEOM_CAPSULE, [geometry.radius, geometry.halfLength, 0]
    else:
        raise ValueError(f"geometry {go.name!r} of type {kind} is not supported")
    if visual:
        g.contype, g.conaffinity, g.group = 0, 0, 2
        color = np.asarray(go.meshColor, dtype=float)
        g.rgba = color.tolist() if color.size == 4 and color[3] > 0 else [0.8, 0.8, 0.8, 1.0]
    else:
        g.contype, g.conaffinity, g.group = ROBOT_CONTYPE, ROBOT_CONAFFINITY, 3
        g.rgba = [0.5, 0.5, 0.9, 0.4]
        g.friction = [1.0, 0.02, 0.001]


def build_spec(
    model: pin.Model,
    collision_model: pin.GeometryModel,
    visual_model: pin.GeometryModel | None,
    *,
    site_frames: Iterable[str],
    actuated: Iterable[str],
    servo_kp: Mapping[str, float],
    servo_kv: Mapping[str, float],
    timestep: float = 1e-3,
) -> mujoco.MjSpec:
    """Return an ``MjSpec`` with the same tree as ``model``.

    Bodies follow pinocchio's joint order, so MuJoCo's dof order equals
    pinocchio's (free joint first for floating bases). Every actuated joint gets a
    torque motor ``tau_<joint>`` and a position servo ``servo_<joint>`` (gains in
    N·m/rad and N·m·s/rad; the simulation changes them at run time). Joint damping
    and armature are pinocchio's ``model.damping`` / ``model.armature``.

    Args:
        model: pinocchio model (free-flyer root for floating-base robots).
        collision_model: collision geometry; robot geoms collide with the world only.
        visual_model: visual geometry kept as non-colliding geoms (group 2), or None.
        site_frames: pinocchio frame names that get a MuJoCo site of the same name.
        actuated: names of the actuated 1-dof joints.
        servo_kp: default position gain per actuated joint.
        servo_kv: default velocity gain per actuated joint.
        timestep: physics step (s).
    """
    spec = mujoco.MjSpec()
    spec.modelname = model.name or "robot"
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.compiler.degree = False
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960

    floor = spec.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [5.0, 5.0, 0.05]
    floor.rgba = [0.85, 0.87, 0.9, 1.0]
    floor.contype, floor.conaffinity = WORLD_CONTYPE, WORLD_CONAFFINITY
    light = spec.worldbody.add_light()
    light.name = "sun"
    light.pos = [0.5, -0.5, 3.0]
    light.dir = [-0.2, 0.2, -1.0]

    body_frame = {}
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint not in body_frame:
            body_frame[f.parentJoint] = f.name
    bodies = {0: spec.worldbody}
    for j in range(1, model.njoints):
        parent = bodies[model.parents[j]]
        placement = model.jointPlacements[j]
        body = parent.add_body()
        body.name = body_frame.get(j, model.names[j])
        body.pos = placement.translation.tolist()
        body.quat = quat_wxyz(placement.rotation)
        inertia = model.inertias[j]
        body.explicitinertial = True
        # MuJoCo skips gravity compensation unless a body asks for it at compile time;
        # the simulation switches it per mode (fixed bases only).
        body.gravcomp = 0.0 if model.joints[1].shortname() == "JointModelFreeFlyer" else 1.0
        body.mass = max(inertia.mass, 1e-6)
        body.ipos = inertia.lever.tolist()
        inr = inertia.inertia
        body.fullinertia = [inr[0, 0], inr[1, 1], inr[2, 2], inr[0, 1], inr[0, 2], inr[1, 2]]
        jmodel = model.joints[j]
        if jmodel.shortname() == "JointModelFreeFlyer":
            fj = body.add_freejoint()
            fj.name = model.names[j]
        else:
            kind, axis = _joint_axis(jmodel)
            mj = body.add_joint()
            mj.name = model.names[j]
            hinge = kind == "hinge"
            mj.type = mujoco.mjtJoint.mjJNT_HINGE if hinge else mujoco.mjtJoint.mjJNT_SLIDE
            mj.axis = list(axis)
            iq, iv = jmodel.idx_q, jmodel.idx_v
            lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
                mj.range = [lo, hi]
                mj.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            mj.damping = [float(model.damping[iv]), 0.0, 0.0]  # MuJoCo 4: linear term first
            mj.armature = float(model.armature[iv])
            mj.actgravcomp = True  # servo-mode gravity compensation counts against effort limits
            effort = float(model.effortLimit[iv])
            if np.isfinite(effort) and effort > 0:
                mj.actfrcrange = [-effort, effort]
                mj.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        bodies[j] = body

    meshes: dict = {}
    for go in collision_model.geometryObjects:
        _add_geometry(spec, bodies[go.parentJoint], go, visual=False, meshes=meshes)
    if visual_model is not None:
        for go in visual_model.geometryObjects:
            _add_geometry(spec, bodies[go.parentJoint], go, visual=True, meshes=meshes)

    for name in site_frames:
        if not model.existFrame(name):
            raise ValueError(f"frame {name!r} is not in the pinocchio model")
        f = model.frames[model.getFrameId(name)]
        site = bodies[f.parentJoint].add_site()
        site.name = name
        site.pos = f.placement.translation.tolist()
        site.quat = quat_wxyz(f.placement.rotation)
        site.size = [0.01, 0, 0]
        site.group = 4

    for jn in actuated:
        effort = float(model.effortLimit[model.joints[model.getJointId(jn)].idx_v])
        motor = spec.add_actuator()
        motor.name = f"tau_{jn}"
        motor.target = jn
        motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
        motor.gainprm[0] = 1.0
        if np.isfinite(effort) and effort > 0:
            motor.ctrlrange = [-effort, effort]
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        servo = spec.add_actuator()
        servo.name = f"servo_{jn}"
        servo.target = jn
        servo.trntype = mujoco.mjtTrn.mjTRN_JOINT
        kp, kv = float(servo_kp[jn]), float(servo_kv[jn])
        servo.gainprm[0] = kp
        servo.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        servo.biasprm[0], servo.biasprm[1], servo.biasprm[2] = 0.0, -kp, -kv
        servo.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    return spec
