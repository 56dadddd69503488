"""URDF text handling: resolve ``package://`` URIs and compose multi-robot descriptions."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from .description import resolve_uri
from .meshes import converted_stl


def resolve_meshes(
    root: ET.Element,
    *,
    convert_dae: bool,
    cache_dir: Path | None = None,
    base: Path | None = None,
    package: Path | None = None,
) -> ET.Element:
    """Rewrite every ``<mesh filename=...>`` of ``root`` to an absolute file path in place.

    Args:
        root: the ``<robot>`` element (or any element holding meshes).
        convert_dae: replace COLLADA meshes by their cached STL conversion (MuJoCo,
            pinocchio); keep them for viewers that read DAE colours (viser).
        cache_dir: mesh cache folder; default :func:`robots.meshes.default_cache_dir`.
        base: folder relative URIs start in (the URDF's folder).
        package: the robot package's folder, for a robot outside example-robot-data:
            ``package://NAME/rest`` is ``package/NAME/rest`` or ``package/rest``, and no
            mesh may lie outside it.

    Raises:
        FileNotFoundError: a mesh file does not exist.
        ValueError: a mesh URI leaves the package or cannot be resolved.
    """
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename", "")
        path = resolve_uri(uri) if package is None else package_uri(uri, base, package)
        if not path.is_file():
            raise FileNotFoundError(f"mesh {uri!r} resolves to missing {path}")
        if convert_dae and path.suffix.lower() == ".dae":
            path = converted_stl(path, cache_dir)
        mesh.set("filename", str(path))
    return root


def package_uri(uri: str, base: Path | None, package: Path) -> Path:
    """Resolve a mesh URI of a robot package inside its folder.

    Raises:
        ValueError: the URI is absolute, names another scheme, or leaves ``package``.
    """
    package = package.resolve()
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        first = package / rest
        candidates = [first, package / rest.partition("/")[2]]
        path = next((c for c in candidates if c.is_file()), first)
    elif "://" in uri or uri.startswith("/"):
        raise ValueError(f"mesh {uri!r}: a package's meshes are relative or package:// URIs")
    else:
        path = (base or package) / uri
    path = path.resolve()
    if not path.is_relative_to(package):
        raise ValueError(f"mesh {uri!r} leaves the robot package")
    return path


def prefixed(root: ET.Element, prefix: str) -> list[ET.Element]:
    """Return copies of the links and joints of ``root`` with names prefixed by ``prefix``."""
    out = []
    for el in root:
        if el.tag not in ("link", "joint"):
            continue
        el = ET.fromstring(ET.tostring(el))
        el.set("name", prefix + el.get("name"))
        if el.tag == "joint":
            for tag in ("parent", "child"):
                sub = el.find(tag)
                sub.set("link", prefix + sub.get("link"))
            mimic = el.find("mimic")
            if mimic is not None:
                mimic.set("joint", prefix + mimic.get("joint"))
        out.append(el)
    return out


def fixed_joint(name: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0)) -> ET.Element:
    """Return a ``<joint type="fixed">`` element."""
    j = ET.Element("joint", name=name, type="fixed")
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    ET.SubElement(j, "origin", xyz=" ".join(map(str, xyz)), rpy=" ".join(map(str, rpy)))
    return j


def box_inertia(inertial: ET.Element, mass: float, size, fmt=str) -> ET.Element:
    """Add the ``<inertia>`` of a uniform box to ``inertial``: full extents ``size`` (m).

    Args:
        inertial: the ``<inertial>`` element.
        mass: mass (kg).
        size: the box's full extents (m).
        fmt: how a number is written.
    """
    sx, sy, sz = size
    return ET.SubElement(
        inertial,
        "inertia",
        ixx=fmt(mass * (sy**2 + sz**2) / 12),
        iyy=fmt(mass * (sx**2 + sz**2) / 12),
        izz=fmt(mass * (sx**2 + sy**2) / 12),
        ixy="0",
        ixz="0",
        iyz="0",
    )


def box_link(name: str, size, xyz, mass: float, rgba=(0.6, 0.5, 0.4, 1.0)) -> ET.Element:
    """Return a ``<link>`` with one box as visual and collision and its box inertia."""
    link = ET.Element("link", name=name)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=" ".join(map(str, xyz)), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=str(mass))
    box_inertia(inertial, mass, size)
    for tag in ("visual", "collision"):
        el = ET.SubElement(link, tag)
        ET.SubElement(el, "origin", xyz=" ".join(map(str, xyz)), rpy="0 0 0")
        geom = ET.SubElement(el, "geometry")
        ET.SubElement(geom, "box", size=" ".join(map(str, size)))
        if tag == "visual":
            mat = ET.SubElement(el, "material", name=f"{name}_material")
            ET.SubElement(mat, "color", rgba=" ".join(map(str, rgba)))
    return link


def empty_link(name: str) -> ET.Element:
    """Return a ``<link>`` without inertia or geometry (a pure frame)."""
    return ET.Element("link", name=name)
