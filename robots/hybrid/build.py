"""Build pinocchio, MuJoCo and viewer models of a closed-loop robot from one :class:`Mechanism`.

The spanning tree goes through URDF (pinocchio, viewers) and the catalog's
:func:`robots.mjcf.build_spec` (MuJoCo), so tree, inertias and sites agree by
construction. Each loop becomes a 3D ``pin.RigidConstraintModel`` between its two
points and a MuJoCo ``connect`` equality between two sites at the same points.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin

from ..mjcf import build_spec
from ..robot import Robot
from .description import Mechanism
from .kinematics import ClosedLoopKinematics
from .robot import HybridRobot, LoopFrames

#: reflected rotor inertia of the actuators (kg·m² or kg) and of passive joints.
ARMATURE_REVOLUTE = 0.05
ARMATURE_PRISMATIC = 2.0
ARMATURE_PASSIVE = 1e-4
#: MuJoCo impedance of the loop equalities: stiff, critically damped, near-hard. MuJoCo
#: raises a time constant below two timesteps to two timesteps (and diverges without
#: that safety), so 1 ms acts as 2 ms at the catalog's 1 kHz and takes effect from
#: 2 kHz on. The impedance 0.9999 is MuJoCo's largest; iterations, tolerance and noslip
#: do not change the residual (tests/hybrid, notes in experiments/chapter6/hybrid.py).
LOOP_SOLREF = (0.001, 1.0)
LOOP_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
_INTEGRATORS = {
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
}


def _pin_model(
    mech: Mechanism, urdf: str, frames: dict
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
    if mech.floating_base:
        model = pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    else:
        model = pin.buildModelFromXML(urdf)
    model.name = ET.fromstring(urdf).get("name")
    for name, (link, xyz) in frames.items():
        if not model.existFrame(link):
            continue
        parent = model.frames[model.getFrameId(link)]
        placement = parent.placement * pin.SE3(np.eye(3), np.array(xyz, dtype=float))
        model.addFrame(
            pin.Frame(
                name, parent.parentJoint, model.getFrameId(link), placement, pin.FrameType.OP_FRAME
            )
        )
    collision = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.COLLISION)
    visual = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
    return model, collision, visual


def _set_armature(model: pin.Model, mech: Mechanism, names: list[str]) -> None:
    for name in names:
        j = mech.joint(name)
        iv = model.joints[model.getJointId(name)].idx_v
        if not j.actuated:
            model.armature[iv] = ARMATURE_PASSIVE
        elif j.kind == "prismatic":
            model.armature[iv] = ARMATURE_PRISMATIC
        else:
            model.armature[iv] = ARMATURE_REVOLUTE


def _serial(mech: Mechanism) -> Robot:
    """The serial abstraction: independent joints only, conservative limits, all actuated."""
    root = mech.to_urdf(spanning_tree=False)
    for el in root.iter("joint"):
        name = el.get("name")
        limit = el.find("limit")
        if name in mech.serial_limits:
            lo, hi = mech.serial_limits[name]
            limit.set("lower", repr(lo))
            limit.set("upper", repr(hi))
        if name in mech.serial_velocity:
            limit.set("velocity", repr(mech.serial_velocity[name]))
    urdf = ET.tostring(root, "unicode")
    model, collision, visual = _pin_model(mech, urdf, mech.extra_frames)
    independent = [j.name for j in mech.joints if j.independent]
    for name in independent:
        model.armature[model.joints[model.getJointId(name)].idx_v] = ARMATURE_REVOLUTE
    kp = {j: mech.kp.get(j, 800.0) for j in independent}
    kv = {j: mech.kv.get(j, 40.0) for j in independent}
    sites = [f for f in mech.frames.values() if f != "universe"]
    spec = build_spec(
        model, collision, visual, site_frames=sites, actuated=independent, servo_kp=kp, servo_kv=kv
    )
    q0 = pin.neutral(model)
    for name, value in mech.posture.items():
        q0[model.joints[model.getJointId(name)].idx_q] = value
    return Robot(
        name=model.name,
        model=model,
        collision_model=collision,
        visual_model=visual,
        mj_spec=spec,
        mj_model=spec.compile(),
        frames=dict(mech.frames),
        q0=q0,
        floating_base=mech.floating_base,
        actuated_joints=independent,
        servo_kp=np.array([kp[j] for j in independent]),
        servo_kv=np.array([kv[j] for j in independent]),
        viewer_urdf_xml=urdf,
        contact_frames=dict(mech.contact_frames),
        description=f"serial abstraction of {mech.name}: conservative independent-joint box",
    )


def build(mech: Mechanism) -> HybridRobot:
    """Return the hybrid robot described by ``mech``, standing on the floor if floating.

    Raises:
        RuntimeError: the default posture cannot be assembled.
    """
    urdf = ET.tostring(mech.to_urdf(), "unicode")
    loop_frames = {}
    for lp in mech.loops:
        loop_frames[f"{lp.name}_a"] = (lp.link1, lp.xyz1)
        loop_frames[f"{lp.name}_b"] = (lp.link2, lp.xyz2)
    model, collision, visual = _pin_model(mech, urdf, {**mech.extra_frames, **loop_frames})
    joint_names = [j.name for j in mech.joints]
    _set_armature(model, mech, joint_names)
    actuated = [
        model.names[i]
        for i in range(1, model.njoints)
        if model.names[i] in joint_names and mech.joint(model.names[i]).actuated
    ]
    independent = [
        model.names[i]
        for i in range(1, model.njoints)
        if model.names[i] in joint_names and mech.joint(model.names[i]).independent
    ]

    constraint_models, loops = [], []
    for lp in mech.loops:
        fa = model.getFrameId(f"{lp.name}_a")
        fb = model.getFrameId(f"{lp.name}_b")
        a, b = model.frames[fa], model.frames[fb]
        cm = pin.RigidConstraintModel(
            pin.ContactType.CONTACT_3D,
            model,
            a.parentJoint,
            a.placement,
            b.parentJoint,
            b.placement,
            pin.ReferenceFrame.LOCAL,
        )
        cm.name = lp.name
        constraint_models.append(cm)
        rows = (
            (0, 1, 2)
            if lp.planar_normal is None
            else tuple(i for i in range(3) if i != lp.planar_normal)
        )
        loops.append(LoopFrames(lp.name, fa, fb, rows))

    kp = {j: mech.kp[j] for j in actuated}
    kv = {j: mech.kv[j] for j in actuated}
    sites = [f for f in mech.frames.values() if f != "universe"]
    sites += [f for f in mech.contact_frames if f not in sites]
    sites += list(loop_frames)
    spec = build_spec(
        model, collision, visual, site_frames=sites, actuated=actuated, servo_kp=kp, servo_kv=kv
    )
    if mech.mj_integrator not in _INTEGRATORS:
        raise ValueError(
            f"mj_integrator must be one of {sorted(_INTEGRATORS)}, got {mech.mj_integrator!r}"
        )
    spec.option.integrator = _INTEGRATORS[mech.mj_integrator]
    for lp in mech.loops:
        eq = spec.add_equality()
        eq.name = lp.name
        eq.type = mujoco.mjtEq.mjEQ_CONNECT
        eq.objtype = mujoco.mjtObj.mjOBJ_SITE
        eq.name1, eq.name2 = f"{lp.name}_a", f"{lp.name}_b"
        eq.solref = list(LOOP_SOLREF)
        eq.solimp = list(LOOP_SOLIMP)
    robot = HybridRobot(
        name=mech.name,
        model=model,
        collision_model=collision,
        visual_model=visual,
        mj_spec=spec,
        mj_model=spec.compile(),
        frames=dict(mech.frames),
        q0=pin.neutral(model),
        floating_base=mech.floating_base,
        actuated_joints=actuated,
        servo_kp=np.array([kp[j] for j in actuated]),
        servo_kv=np.array([kv[j] for j in actuated]),
        viewer_urdf_xml=urdf,
        contact_frames=dict(mech.contact_frames),
        description=mech.description,
        mechanism=mech,
        constraint_models=constraint_models,
        loops=loops,
        independent_joints=independent,
        serial=_serial(mech),
    )
    robot.q0 = _default_posture(robot)
    robot.serial.q0 = _serial_posture(robot)
    return robot


def _default_posture(robot: HybridRobot) -> np.ndarray:
    mech = robot.mechanism
    kin = ClosedLoopKinematics(robot)
    y = np.array([mech.posture.get(j, 0.0) for j in robot.independent_joints])
    sol = kin.inverse(y, pin.neutral(robot.model), strict=False)
    if not sol.converged:
        raise RuntimeError(
            f"{mech.name}: default posture cannot be assembled (residual {sol.residual:.3g} m)"
        )
    q = sol.q
    if robot.floating_base and robot.contact_frames:
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        z = min(data.oMf[robot.model.getFrameId(f)].translation[2] for f in robot.contact_frames)
        q[2] -= z - 0.0005  # rest the soles on the floor
    return q


def _serial_posture(robot: HybridRobot) -> np.ndarray:
    serial = robot.serial
    q = pin.neutral(serial.model)
    kin = ClosedLoopKinematics(robot)
    y = kin.independent_of(robot.q0)
    for name, value in zip(robot.independent_joints, y, strict=True):
        q[serial.model.joints[serial.model.getJointId(name)].idx_q] = value
    if robot.floating_base:
        q[:7] = robot.q0[:7]
    return q
