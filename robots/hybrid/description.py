"""One description of a closed-loop robot: spanning tree links and joints plus loop closures.

A :class:`Mechanism` is the single source from which :mod:`robots.hybrid.build`
derives the spanning-tree URDF (pinocchio, viewers), the loop-closure constraint
models (``pin.RigidConstraintModel``) and the MuJoCo model with equality
constraints. URDF cannot express closed loops (thesis 6.3.1), so loops live beside
the tree as pairs of points that must coincide.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Literal

from ..urdf import box_inertia

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Shape:
    """A primitive visual and collision shape attached to a link.

    Attributes:
        kind: ``box`` (size = full extents, m), ``cylinder`` (size = radius, length)
            or ``sphere`` (size = radius).
        size: dimensions (m), see ``kind``.
        xyz: origin in the link frame (m).
        rpy: orientation in the link frame (rad).
        rgba: colour.
        collide: whether the shape also is collision geometry.
    """

    kind: Literal["box", "cylinder", "sphere"]
    size: tuple[float, ...]
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.75, 1.0)
    collide: bool = False


@dataclass(frozen=True)
class Link:
    """A rigid body of the spanning tree.

    Attributes:
        name: link name.
        mass: mass (kg).
        com: centre of mass in the link frame (m).
        inertia_box: extents (m) of the uniform box whose inertia the link gets.
        shapes: geometry.
    """

    name: str
    mass: float
    com: Vec3 = (0.0, 0.0, 0.0)
    inertia_box: Vec3 = (0.05, 0.05, 0.05)
    shapes: tuple[Shape, ...] = ()


@dataclass(frozen=True)
class Joint:
    """A 1-dof joint of the spanning tree.

    Attributes:
        name: joint name.
        kind: ``revolute`` or ``prismatic``.
        parent: parent link.
        child: child link.
        axis: joint axis in the joint frame (a unit coordinate axis).
        xyz: joint frame origin in the parent link frame (m).
        rpy: joint frame orientation in the parent link frame (rad).
        lower: lower position limit (rad or m).
        upper: upper position limit (rad or m).
        velocity: velocity limit (rad/s or m/s).
        effort: effort limit (N·m or N).
        actuated: whether an actuator drives the joint (a coordinate of u).
        independent: whether the joint is a coordinate of y (the serial abstraction).
    """

    name: str
    kind: Literal["revolute", "prismatic"]
    parent: str
    child: str
    axis: Vec3
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    lower: float = -3.0
    upper: float = 3.0
    velocity: float = 10.0
    effort: float = 200.0
    actuated: bool = False
    independent: bool = False


def limb(
    name: str, mass: float, com_z: float, width: float, length: float, radius: float, rgba
) -> Link:
    """Return a link drawn as one cylinder hanging from its joint down the link's z axis.

    Args:
        name: link name.
        mass: mass (kg).
        com_z: height of the centre of mass in the link frame (m).
        width: x and y extents of the inertia box (m).
        length: cylinder length, also the z extent of the inertia box (m).
        radius: cylinder radius (m).
        rgba: colour.
    """
    shape = Shape("cylinder", (radius, length), (0, 0, -length / 2), rgba=rgba)
    return Link(name, mass, (0, 0, com_z), (width, width, length), (shape,))


def serial_chain(root: str, rows: tuple, origins: dict[str, Vec3], prefix: str = "") -> list[Joint]:
    """Return the independent revolute joints of a serial chain, each the next one's parent.

    Args:
        root: the parent link of the first joint.
        rows: per joint ``(name, child link, axis, (lower, upper), velocity, effort,
            actuated)`` in rad, rad/s and N·m.
        origins: joint frame origins in the parent link (m) by unprefixed joint name;
            a joint not named sits at the parent's origin.
        prefix: prepended to every joint and child link name.
    """
    joints, parent = [], root
    for name, child, axis, (lower, upper), velocity, effort, actuated in rows:
        joints.append(
            Joint(
                prefix + name,
                "revolute",
                parent,
                prefix + child,
                axis,
                xyz=origins.get(name, (0.0, 0.0, 0.0)),
                lower=lower,
                upper=upper,
                velocity=velocity,
                effort=effort,
                actuated=actuated,
                independent=True,
            )
        )
        parent = prefix + child
    return joints


@dataclass(frozen=True)
class Loop:
    """A loop closure: point ``xyz1`` of ``link1`` coincides with point ``xyz2`` of ``link2``.

    Attributes:
        name: loop name; its two points become frames ``<name>_a`` and ``<name>_b``.
        link1: link carrying the first point (usually the actuator rod end).
        xyz1: the first point in ``link1`` (m).
        link2: link carrying the second point.
        xyz2: the second point in ``link2`` (m).
        planar_normal: for a planar loop, the index (0, 1, 2) of the ``link1`` axis
            normal to the plane of motion; that residual row vanishes identically and
            is dropped. None for a spatial (3-row) loop.
    """

    name: str
    link1: str
    xyz1: Vec3
    link2: str
    xyz2: Vec3
    planar_normal: int | None = None


@dataclass(frozen=True)
class Mechanism:
    """A closed-loop robot: spanning tree, loop closures, task frames and defaults.

    Attributes:
        name: catalog name.
        description: one line for users.
        root: root link of the tree.
        links: all links.
        joints: all 1-dof joints.
        loops: the loop closures.
        floating_base: whether ``root`` is attached to the world by a free flyer.
        base_height: height (m) of the fixed root (fixed-base robots only).
        frames: task-frame name -> pinocchio frame name (``universe`` for the world).
        extra_frames: new pinocchio frames: name -> (link, point in the link, m).
        contact_frames: pinocchio frames usable as surface contacts, with half sizes (m).
        posture: default values of the independent joints (rad or m).
        kp: servo stiffness per actuated joint.
        kv: servo damping per actuated joint.
        serial_limits: independent-joint box ``name -> (lower, upper)`` that a serial
            abstraction must use so that no actuator leaves its box (conservative).
        serial_velocity: independent-joint velocity limit a serial abstraction must use.
        mj_integrator: MuJoCo integrator of the model (``"implicitfast"`` or ``"RK4"``).
    """

    name: str
    description: str
    root: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    loops: tuple[Loop, ...]
    floating_base: bool = False
    base_height: float = 0.0
    frames: dict[str, str] = field(default_factory=dict)
    extra_frames: dict[str, tuple[str, Vec3]] = field(default_factory=dict)
    contact_frames: dict[str, tuple[float, float]] = field(default_factory=dict)
    posture: dict[str, float] = field(default_factory=dict)
    kp: dict[str, float] = field(default_factory=dict)
    kv: dict[str, float] = field(default_factory=dict)
    serial_limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    serial_velocity: dict[str, float] = field(default_factory=dict)
    mj_integrator: str = "implicitfast"

    def joint(self, name: str) -> Joint:
        """Return the joint ``name``.

        Raises:
            KeyError: no such joint.
        """
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"mechanism {self.name!r} has no joint {name!r}")

    def to_urdf(self, *, spanning_tree: bool = True) -> ET.Element:
        """Return the URDF ``<robot>`` element of the spanning tree.

        Args:
            spanning_tree: True for the full spanning tree (actuator links included);
                False for the serial abstraction: only links reachable through
                independent joints, as a tree-type WBC would model the robot.
        """
        keep_joints = [j for j in self.joints if spanning_tree or j.independent]
        keep_links = {self.root} | {j.child for j in keep_joints}
        robot = ET.Element("robot", name=self.name if spanning_tree else f"{self.name}_serial")
        if not self.floating_base:
            robot.append(ET.Element("link", name="world"))
            fixed = ET.SubElement(robot, "joint", name="world_mount", type="fixed")
            ET.SubElement(fixed, "parent", link="world")
            ET.SubElement(fixed, "child", link=self.root)
            ET.SubElement(fixed, "origin", xyz=f"0 0 {self.base_height}", rpy="0 0 0")
        for link in self.links:
            if link.name in keep_links:
                robot.append(_link_element(link))
        for j in keep_joints:
            el = ET.SubElement(robot, "joint", name=j.name, type=j.kind)
            ET.SubElement(el, "parent", link=j.parent)
            ET.SubElement(el, "child", link=j.child)
            ET.SubElement(el, "origin", xyz=_fmt(j.xyz), rpy=_fmt(j.rpy))
            ET.SubElement(el, "axis", xyz=_fmt(j.axis))
            ET.SubElement(
                el,
                "limit",
                lower=repr(j.lower),
                upper=repr(j.upper),
                velocity=repr(j.velocity),
                effort=repr(j.effort),
            )
        return robot


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _link_element(link: Link) -> ET.Element:
    el = ET.Element("link", name=link.name)
    inertial = ET.SubElement(el, "inertial")
    ET.SubElement(inertial, "origin", xyz=_fmt(link.com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(link.mass))
    box_inertia(inertial, link.mass, link.inertia_box, fmt=repr)
    for i, shape in enumerate(link.shapes):
        tags = ("visual", "collision") if shape.collide else ("visual",)
        for tag in tags:
            g = ET.SubElement(el, tag, name=f"{link.name}_{i}")
            ET.SubElement(g, "origin", xyz=_fmt(shape.xyz), rpy=_fmt(shape.rpy))
            geom = ET.SubElement(g, "geometry")
            if shape.kind == "box":
                ET.SubElement(geom, "box", size=_fmt(shape.size))
            elif shape.kind == "cylinder":
                ET.SubElement(
                    geom, "cylinder", radius=repr(shape.size[0]), length=repr(shape.size[1])
                )
            else:
                ET.SubElement(geom, "sphere", radius=repr(shape.size[0]))
            if tag == "visual":
                mat = ET.SubElement(g, "material", name=f"{link.name}_{i}_material")
                ET.SubElement(mat, "color", rgba=_fmt(shape.rgba))
    return el
