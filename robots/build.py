"""Build a :class:`~robots.robot.Robot` from a :class:`~robots.spec.RobotSpec`.

One URDF text (composed, meshes resolved) feeds pinocchio (kinematics, dynamics,
geometry) and, through :func:`robots.mjcf.build_spec`, MuJoCo; the viewer gets the same
text with its COLLADA meshes kept.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from .description import robot_file
from .mjcf import build_spec
from .robot import Robot
from .spec import RobotSpec, RobotSpecError, UrdfSource
from .urdf import box_link, empty_link, fixed_joint, prefixed, resolve_meshes


@functools.cache
def _mesh_loader():
    # coal parses each mesh file once per process; visual and collision meshes of g1
    # are the same files, and tests and the studio load robots repeatedly.
    import coal

    return coal.CachedMeshLoader()


def _read_urdf(source: UrdfSource, folder: Path | None, field: str) -> tuple[ET.Element, Path]:
    """Return the ``<robot>`` element of a source and the folder its relative URIs start in."""
    if source.example_robot_data is not None:
        try:
            path = robot_file(source.example_robot_data)
        except FileNotFoundError as exc:
            raise RobotSpecError(f"{field}.example_robot_data", str(exc)) from None
    else:
        if folder is None:
            raise RobotSpecError(f"{field}.path", "a spec without a folder cannot name a path")
        path = (folder / source.path).resolve()
        if not path.is_relative_to(folder.resolve()):
            raise RobotSpecError(f"{field}.path", f"{source.path!r} leaves the spec's folder")
        if not path.is_file():
            raise RobotSpecError(f"{field}.path", f"no file {source.path!r} beside the spec")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotSpecError(f"{field}", f"{path.name} does not parse: {exc}") from None
    if root.tag != "robot":
        raise RobotSpecError(
            f"{field}", f"{path.name}: the root element is <{root.tag}>, not <robot>"
        )
    return root, path.parent


def compose_urdf(spec: RobotSpec, folder: Path | None) -> tuple[ET.Element, list[tuple]]:
    """Return the robot's URDF element and, per element group, where its URIs resolve.

    Returns:
        ``(root, origins)``: ``origins`` pairs each child element of ``root`` with the
        folder its relative mesh URIs start in and the package root they must stay in
        (None for example-robot-data files).
    """
    if spec.urdf is not None:
        root, base = _read_urdf(spec.urdf, folder, "urdf")
        origin = (base, folder) if spec.urdf.path is not None else (base, None)
        return root, [(el, *origin) for el in root]
    comp = spec.composition
    root = ET.Element("robot", name=spec.name)
    origins = []
    for link in comp.links:
        el = (
            empty_link(link.name)
            if link.box is None
            else box_link(link.name, link.box.size, link.box.xyz, link.box.mass, link.box.rgba)
        )
        root.append(el)
    for j in comp.joints:
        root.append(fixed_joint(j.name, j.parent, j.child, xyz=j.xyz, rpy=j.rpy))
    for i, mount in enumerate(comp.mounts):
        field = f"composition.mounts.{i}.urdf"
        robot, base = _read_urdf(mount.urdf, folder, field)
        inner = (base, folder) if mount.urdf.path is not None else (base, None)
        roots = _root_links(robot)
        if len(roots) != 1:
            raise RobotSpecError(field, f"the mounted robot must have one root link, has {roots}")
        parts = prefixed(robot, mount.prefix)
        root.extend(parts)
        origins += [(el, *inner) for el in parts]
        root.append(
            fixed_joint(mount.joint, mount.parent, mount.prefix + roots[0], mount.xyz, mount.rpy)
        )
    return root, origins


def _root_links(robot: ET.Element) -> list[str]:
    links = [el.get("name") for el in robot.findall("link")]
    children = {el.find("child").get("link") for el in robot.findall("joint")}
    return [name for name in links if name not in children]


def _resolve(root: ET.Element, origins, *, convert_dae: bool, cache_dir) -> ET.Element:
    for el, base, package in origins:
        resolve_meshes(el, convert_dae=convert_dae, cache_dir=cache_dir, base=base, package=package)
    return root


def _link_frame(model: pin.Model, name: str) -> int:
    # a URDF may name a joint like a link ("gripper"): the link's body frame is meant
    if model.existFrame(name, pin.FrameType.BODY):
        return model.getFrameId(name, pin.FrameType.BODY)
    return model.getFrameId(name)


def _posture(spec: RobotSpec, model: pin.Model) -> np.ndarray:
    q = pin.neutral(model)
    for name, value in spec.posture.joints.items():
        if not model.existJointName(name):
            raise RobotSpecError(f"posture.joints.{name}", "no such joint in the description")
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1:
            raise RobotSpecError(f"posture.joints.{name}", "only 1-dof joints take a value")
        q[joint.idx_q] = value
    if spec.posture.rest_on:
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        low = min(data.oMf[model.getFrameId(f)].translation[2] for f in spec.posture.rest_on)
        q[2] -= low - spec.posture.clearance  # rest the soles on the floor
    return q


def build_robot(
    spec: RobotSpec, folder: Path | None = None, cache_dir: Path | None = None
) -> Robot:
    """Build the robot a spec describes.

    Args:
        spec: the validated spec.
        folder: the spec's folder (where ``path`` sources and their meshes lie).
        cache_dir: mesh conversion cache; default :func:`robots.meshes.default_cache_dir`.

    Raises:
        RobotSpecError: a file, link, joint or frame the spec names does not exist
            (the message names the field).
    """
    if spec.builder is not None:
        from . import hybrid

        return hybrid.build_from_spec(spec)
    # composed twice (cheap) so the viewer's and the simulation's URIs resolve apart
    viewer = _resolve(*compose_urdf(spec, folder), convert_dae=False, cache_dir=None)
    sim = _resolve(*compose_urdf(spec, folder), convert_dae=True, cache_dir=cache_dir)
    viewer_xml, sim_xml = ET.tostring(viewer, "unicode"), ET.tostring(sim, "unicode")

    try:
        if spec.floating_base:
            model = pin.buildModelFromXML(sim_xml, pin.JointModelFreeFlyer())
        else:
            model = pin.buildModelFromXML(sim_xml)
    except (RuntimeError, ValueError) as exc:
        raise RobotSpecError("urdf", f"pinocchio cannot build the model: {exc}") from None
    model.name = spec.name
    for frame, off in spec.offset_frames.items():
        if not model.existFrame(off.link):
            raise RobotSpecError(f"offset_frames.{frame}.link", f"no link {off.link!r}")
        link_id = _link_frame(model, off.link)
        parent = model.frames[link_id]
        local = pin.SE3(
            pin.rpy.rpyToMatrix(*off.rpy) if any(off.rpy) else np.eye(3), np.array(off.xyz)
        )
        model.addFrame(
            pin.Frame(
                frame,
                parent.parentJoint,
                link_id,
                parent.placement * local,
                pin.FrameType.OP_FRAME,
            )
        )
    for task, frame in spec.frames.items():
        if frame != "universe" and not model.existFrame(frame):
            raise RobotSpecError(f"frames.{task}", f"no frame {frame!r} in the description")
    for frame in spec.contacts:
        if not model.existFrame(frame):
            raise RobotSpecError(f"contacts.{frame}", f"no frame {frame!r} in the description")
    loader = _mesh_loader()
    try:
        collision = pin.buildGeomFromUrdfString(
            model, sim_xml, pin.GeometryType.COLLISION, mesh_loader=loader
        )
        visual = pin.buildGeomFromUrdfString(
            model, sim_xml, pin.GeometryType.VISUAL, mesh_loader=loader
        )
    except (RuntimeError, ValueError) as exc:
        raise RobotSpecError("urdf", f"pinocchio cannot read the geometry: {exc}") from None
    for link in spec.collision.avoid_links:
        if not any(model.frames[go.parentFrame].name == link for go in collision.geometryObjects):
            raise RobotSpecError("collision.avoid_links", f"{link!r} has no collision geometry")

    actuated = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv == 1]
    for j in actuated:
        iv = model.joints[model.getJointId(j)].idx_v
        model.armature[iv] = spec.armature
        if spec.damping is not None:
            model.damping[iv] = spec.damping
    site_frames = [f for f in spec.frames.values() if f != "universe"]
    site_frames += [f for f in spec.contacts if f not in site_frames]
    gains = {j: spec.gains.of(j) for j in actuated}
    kp = {j: g[0] for j, g in gains.items()}
    kv = {j: g[1] for j, g in gains.items()}
    mj_spec = build_spec(
        model,
        collision,
        visual,
        site_frames=site_frames,
        actuated=actuated,
        servo_kp=kp,
        servo_kv=kv,
    )
    try:
        mj_model = mj_spec.compile()
    except ValueError as exc:
        raise RobotSpecError("urdf", f"MuJoCo cannot compile the model: {exc}") from None
    return Robot(
        name=spec.name,
        model=model,
        collision_model=collision,
        visual_model=visual,
        mj_spec=mj_spec,
        mj_model=mj_model,
        frames=dict(spec.frames),
        q0=_posture(spec, model),
        floating_base=spec.floating_base,
        actuated_joints=actuated,
        servo_kp=np.array([kp[j] for j in actuated]),
        servo_kv=np.array([kv[j] for j in actuated]),
        viewer_urdf_xml=viewer_xml,
        contact_frames={f: tuple(c.half_size) for f, c in spec.contacts.items()},
        description=spec.description,
        driven_frames=spec.default_driven_frames(),
        avoid_links=list(spec.collision.avoid_links),
        default_controller=(spec.controller.scene, spec.controller.solver),
        spec=spec,
    )
