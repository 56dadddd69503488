"""The robot catalog: ``names()`` and ``load(name)``."""

from __future__ import annotations

import copy
import functools
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .description import robot_file
from .mjcf import build_spec
from .robot import Robot
from .urdf import box_link, empty_link, fixed_joint, prefixed, resolve_meshes

PANDA_URDF = "panda_description/urdf/panda.urdf"
G1_URDF = "g1_description/urdf/g1_29dof_rev_1_0.urdf"

PANDA_ARM_POSTURE = [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
PANDA_FINGER_OPEN = 0.02


@dataclass(frozen=True)
class RobotDef:
    """How to build one catalog robot from example-robot-data files."""

    name: str
    description: str
    build_urdf: Callable[[], ET.Element]
    frames: dict[str, str]
    posture: Callable[[pin.Model], np.ndarray]
    floating_base: bool = False
    extra_frames: dict[str, tuple[str, tuple[float, float, float]]] = field(default_factory=dict)
    contact_frames: dict[str, tuple[float, float]] = field(default_factory=dict)
    armature: float = 0.1
    kp: Callable[[str], float] = lambda joint: 400.0
    kv: Callable[[str], float] = lambda joint: 40.0


def _panda_urdf() -> ET.Element:
    return ET.parse(robot_file(PANDA_URDF)).getroot()


def _dual_panda_urdf() -> ET.Element:
    panda = _panda_urdf()
    root = ET.Element("robot", name="dual_panda")
    table_h = 0.75
    root.append(empty_link("workcell"))
    root.append(box_link("table", (1.0, 1.4, 0.05), (0.35, 0.0, table_h - 0.025), 30.0))
    root.append(fixed_joint("table_joint", "workcell", "table"))
    root.append(empty_link("base"))
    root.append(fixed_joint("base_joint", "table", "base", xyz=(0.0, 0.0, table_h)))
    for side, y in (("left", 0.35), ("right", -0.35)):
        root.extend(prefixed(panda, f"{side}_"))
        root.append(fixed_joint(f"{side}_mount", "base", f"{side}_panda_link0", xyz=(0.0, y, 0.0)))
    return root


def _g1_urdf() -> ET.Element:
    return ET.parse(robot_file(G1_URDF)).getroot()


def _panda_posture(model: pin.Model, prefixes=("",)) -> np.ndarray:
    q = pin.neutral(model)
    for prefix, turn in zip(prefixes, (0.0,) if len(prefixes) == 1 else (-0.35, 0.35), strict=True):
        for i, value in enumerate(PANDA_ARM_POSTURE, start=1):
            value = value + (turn if i == 1 else 0.0)
            q[model.joints[model.getJointId(f"{prefix}panda_joint{i}")].idx_q] = value
        for i in (1, 2):
            jid = model.getJointId(f"{prefix}panda_finger_joint{i}")
            q[model.joints[jid].idx_q] = PANDA_FINGER_OPEN
    return q


G1_POSTURE = {
    "left_hip_pitch_joint": -0.15,
    "left_knee_joint": 0.35,
    "left_ankle_pitch_joint": -0.20,
    "right_hip_pitch_joint": -0.15,
    "right_knee_joint": 0.35,
    "right_ankle_pitch_joint": -0.20,
    "left_shoulder_pitch_joint": 0.2,
    "left_shoulder_roll_joint": 0.25,
    "left_elbow_joint": 0.9,
    "right_shoulder_pitch_joint": 0.2,
    "right_shoulder_roll_joint": -0.25,
    "right_elbow_joint": 0.9,
}
G1_SOLE = (0.035, 0.0, -0.035)  # centre of the four contact spheres' bottoms, ankle-roll frame


def _g1_posture(model: pin.Model) -> np.ndarray:
    q = pin.neutral(model)
    for name, value in G1_POSTURE.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    sole_z = min(data.oMf[model.getFrameId(f)].translation[2] for f in ("left_sole", "right_sole"))
    q[2] -= sole_z - 0.0005  # rest the soles on the floor
    return q


def _g1_gain(joint: str, leg: float, arm: float) -> float:
    lower_body = any(part in joint for part in ("hip", "knee", "ankle", "waist"))
    return leg if lower_body else arm


_DEFS: dict[str, RobotDef] = {
    "panda": RobotDef(
        name="panda",
        description="one 7-dof Franka Emika Panda arm with its parallel gripper",
        build_urdf=_panda_urdf,
        frames={"world": "universe", "base": "panda_link0", "hand": "panda_hand_tcp"},
        posture=_panda_posture,
    ),
    "dual_panda": RobotDef(
        name="dual_panda",
        description="two Panda arms on a table (dual-arm workcell), 14 arm dof",
        build_urdf=_dual_panda_urdf,
        frames={
            "world": "universe",
            "base": "base",
            "left_hand": "left_panda_hand_tcp",
            "right_hand": "right_panda_hand_tcp",
        },
        posture=lambda model: _panda_posture(model, ("left_", "right_")),
    ),
    "g1": RobotDef(
        name="g1",
        description="Unitree G1 humanoid, 29 dof, floating base",
        build_urdf=_g1_urdf,
        frames={
            "world": "universe",
            "pelvis": "pelvis",
            "torso": "torso_link",
            "left_foot": "left_sole",
            "right_foot": "right_sole",
            "left_hand": "left_rubber_hand",
            "right_hand": "right_rubber_hand",
        },
        posture=_g1_posture,
        floating_base=True,
        extra_frames={
            "left_sole": ("left_ankle_roll_link", G1_SOLE),
            "right_sole": ("right_ankle_roll_link", G1_SOLE),
        },
        contact_frames={"left_sole": (0.085, 0.03), "right_sole": (0.085, 0.03)},
        armature=0.02,
        kp=lambda j: _g1_gain(j, 250.0, 60.0),
        kv=lambda j: _g1_gain(j, 8.0, 2.0),
    ),
}


@functools.cache
def _mesh_loader():
    # coal parses each mesh file once per process; visual and collision meshes of g1
    # are the same files, and tests and the studio load robots repeatedly.
    import coal

    return coal.CachedMeshLoader()


def names() -> list[str]:
    """Return the names of the robots in the catalog."""
    from . import hybrid  # closed-loop robots modelled by the project (robots/hybrid)

    return sorted([*_DEFS, *hybrid.names()])


def load(name: str, cache_dir: str | Path | None = None) -> Robot:
    """Load a robot of the catalog.

    Args:
        name: one of :func:`names`.
        cache_dir: folder for converted meshes; default ``$WBC_STUDIO_CACHE`` or the
            user cache dir.

    Raises:
        KeyError: unknown robot name; the message lists the known ones.
    """
    if name not in _DEFS:
        from . import hybrid

        if name in hybrid.names():
            return hybrid.load(name)
        raise KeyError(f"unknown robot {name!r}; known robots: {', '.join(names())}")
    d = _DEFS[name]
    cache = Path(cache_dir) if cache_dir is not None else None
    source = d.build_urdf()
    viewer_xml = ET.tostring(resolve_meshes(copy.deepcopy(source), convert_dae=False), "unicode")
    sim_xml = ET.tostring(resolve_meshes(source, convert_dae=True, cache_dir=cache), "unicode")

    if d.floating_base:
        model = pin.buildModelFromXML(sim_xml, pin.JointModelFreeFlyer())
    else:
        model = pin.buildModelFromXML(sim_xml)
    model.name = name
    for frame, (link, xyz) in d.extra_frames.items():
        parent = model.frames[model.getFrameId(link)]
        placement = parent.placement * pin.SE3(np.eye(3), np.array(xyz))
        model.addFrame(
            pin.Frame(
                frame, parent.parentJoint, model.getFrameId(link), placement, pin.FrameType.OP_FRAME
            )
        )
    loader = _mesh_loader()
    collision = pin.buildGeomFromUrdfString(
        model, sim_xml, pin.GeometryType.COLLISION, mesh_loader=loader
    )
    visual = pin.buildGeomFromUrdfString(
        model, sim_xml, pin.GeometryType.VISUAL, mesh_loader=loader
    )

    actuated = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv == 1]
    for j in actuated:
        model.armature[model.joints[model.getJointId(j)].idx_v] = d.armature
    missing = [f for f in d.frames.values() if f != "universe" and not model.existFrame(f)]
    if missing:
        raise RuntimeError(f"{name}: description lacks frames {missing}")
    site_frames = [f for f in d.frames.values() if f != "universe"]
    site_frames += [f for f in d.contact_frames if f not in site_frames]
    kp = {j: d.kp(j) for j in actuated}
    kv = {j: d.kv(j) for j in actuated}
    spec = build_spec(
        model,
        collision,
        visual,
        site_frames=site_frames,
        actuated=actuated,
        servo_kp=kp,
        servo_kv=kv,
    )
    mj_model = spec.compile()
    q0 = d.posture(model)
    return Robot(
        name=name,
        model=model,
        collision_model=collision,
        visual_model=visual,
        mj_spec=spec,
        mj_model=mj_model,
        frames=dict(d.frames),
        q0=q0,
        floating_base=d.floating_base,
        actuated_joints=actuated,
        servo_kp=np.array([kp[j] for j in actuated]),
        servo_kv=np.array([kv[j] for j in actuated]),
        viewer_urdf_xml=viewer_xml,
        contact_frames=dict(d.contact_frames),
        description=d.description,
    )
