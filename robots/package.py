"""Robot packages: a user's robot as a zip of a spec, a URDF and its meshes.

A package holds ``robot.yaml`` (a :class:`~robots.spec.RobotSpec` whose descriptions
are ``path`` sources inside the package) at its top, beside the URDF and meshes it
names. :func:`install_package` checks it completely before it is kept: member paths
stay inside the package, sizes are limited, the spec validates, the URDF parses, the
meshes exist and convert, the frames the spec names exist, and pinocchio and MuJoCo
agree on every task frame. Only then is the checked folder renamed into the user
robot folder (one rename: a failed check leaves nothing behind).
"""

from __future__ import annotations

import io
import os
import shutil
import stat
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import yaml

from .agreement import AGREEMENT_TOLERANCE, pin_mujoco_agreement
from .build import build_robot
from .catalog import SPEC_FILE, names
from .robot import Robot
from .spec import RobotSpecError, parse_spec

#: largest member of a package, uncompressed (bytes)
MAX_MEMBER_BYTES = 32 * 2**20
#: largest package, all members uncompressed (bytes)
MAX_TOTAL_BYTES = 128 * 2**20
#: most members in a package
MAX_MEMBERS = 2000


class PackageError(ValueError):
    """A robot package that cannot be kept.

    Attributes:
        field: what is wrong (``package``, ``package/meshes/a.stl``, ``frames.hand``).
        reason: why.
        kind: ``invalid`` (HTTP 422), ``too_large`` (413) or ``conflict`` (409).
    """

    def __init__(self, field: str, reason: str, kind: str = "invalid"):
        self.field, self.reason, self.kind = field, reason, kind
        super().__init__(f"{field}: {reason}")


@dataclass(frozen=True)
class InstalledRobot:
    """A package kept in the user robot folder.

    Attributes:
        name: catalog name.
        folder: where it lies.
        members: number of files.
        bytes: their total size.
        pose_error: largest pinocchio–MuJoCo site-pose difference of the check.
        jacobian_error: largest Jacobian difference of the check.
    """

    name: str
    folder: Path
    members: int
    bytes: int
    pose_error: float
    jacobian_error: float


def _member_path(info: zipfile.ZipInfo) -> PurePosixPath:
    name = info.filename
    field = f"package/{name}"
    if "\\" in name or "\x00" in name:
        raise PackageError(field, "member names use '/' and no NUL")
    path = PurePosixPath(name)
    if path.is_absolute() or (path.parts and ":" in path.parts[0]):
        raise PackageError(field, "absolute member path")
    if any(part == ".." for part in path.parts):
        raise PackageError(field, "member path leaves the package ('..')")
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise PackageError(field, "links are not allowed in a package")
    return path


def _extract(data: bytes, target: Path) -> tuple[int, int]:
    """Check every member of the zip ``data`` and write it below ``target``."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except zipfile.BadZipFile as exc:
        raise PackageError("package", f"not a zip file: {exc}") from None
    infos = [i for i in archive.infolist() if not i.is_dir()]
    if len(infos) > MAX_MEMBERS:
        raise PackageError("package", f"{len(infos)} members, at most {MAX_MEMBERS}", "too_large")
    paths = [_member_path(i) for i in infos]
    total = 0
    for info in infos:
        if info.file_size > MAX_MEMBER_BYTES:
            raise PackageError(
                f"package/{info.filename}",
                f"{info.file_size} bytes, at most {MAX_MEMBER_BYTES} per file",
                "too_large",
            )
        total += info.file_size
    if total > MAX_TOTAL_BYTES:
        raise PackageError("package", f"{total} bytes, at most {MAX_TOTAL_BYTES}", "too_large")
    if PurePosixPath(SPEC_FILE) not in paths:
        raise PackageError("package", f"no {SPEC_FILE} at the top of the package")
    written = 0
    for info, path in zip(infos, paths, strict=True):
        out = target.joinpath(*path.parts)
        if not out.resolve().is_relative_to(target.resolve()):
            raise PackageError(f"package/{info.filename}", "member path leaves the package")
        out.parent.mkdir(parents=True, exist_ok=True)
        with archive.open(info) as src, out.open("wb") as dst:
            # the declared size may lie: count what is really inflated
            while chunk := src.read(2**20):
                written += len(chunk)
                if written > MAX_TOTAL_BYTES or dst.tell() + len(chunk) > MAX_MEMBER_BYTES:
                    raise PackageError(
                        f"package/{info.filename}", "inflates past the size limits", "too_large"
                    )
                dst.write(chunk)
    return len(infos), written


def check_folder(folder: Path, cache_dir: Path | None = None) -> tuple[Robot, float, float]:
    """Build the robot of an extracted package and check pinocchio against MuJoCo.

    Returns:
        ``(robot, pose_error, jacobian_error)``.

    Raises:
        PackageError: the first problem found, naming the spec field or the file.
    """
    try:
        data = yaml.safe_load((folder / SPEC_FILE).read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise PackageError(SPEC_FILE, f"not valid YAML: {exc}") from None
    try:
        spec = parse_spec(data, SPEC_FILE)
    except RobotSpecError as exc:
        raise PackageError(exc.field or SPEC_FILE, exc.reason) from None
    if spec.builder is not None:
        raise PackageError("builder", "a package describes its robot by a URDF, not a builder")
    try:
        robot = build_robot(spec, folder, cache_dir)
    except RobotSpecError as exc:
        raise PackageError(exc.field or "urdf", exc.reason) from None
    except FileNotFoundError as exc:
        raise PackageError("meshes", _relative(str(exc), folder)) from None
    except ValueError as exc:  # a mesh URI leaving the package, a mesh that does not convert
        raise PackageError("meshes", _relative(str(exc), folder)) from None
    pose, jac = pin_mujoco_agreement(robot)
    if not (pose < AGREEMENT_TOLERANCE and jac < AGREEMENT_TOLERANCE):
        raise PackageError(
            "urdf",
            f"pinocchio and MuJoCo disagree (site pose {pose:.2e}, Jacobian {jac:.2e}, "
            f"tolerance {AGREEMENT_TOLERANCE:.0e})",
        )
    return robot, pose, jac


def _relative(text: str, folder: Path) -> str:
    # name files as the package does, not by the server's folders
    for prefix in (str(folder.resolve()) + os.sep, str(folder) + os.sep):
        text = text.replace(prefix, "")
    return text


def install_package(data: bytes, robots_dir: Path, cache_dir: Path | None = None) -> InstalledRobot:
    """Check a robot package and keep it as ``robots_dir/<name>``.

    Args:
        data: the zip file.
        robots_dir: the user robot folder (:func:`robots.catalog.use_user_dir`).
        cache_dir: mesh conversion cache.

    Raises:
        PackageError: the package is refused; nothing is left in ``robots_dir``.
    """
    robots_dir = Path(robots_dir)
    robots_dir.mkdir(parents=True, exist_ok=True)
    # staged in the same folder, so the final rename is atomic; dot folders are no robots
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=robots_dir))
    try:
        members, size = _extract(data, staging)
        robot, pose, jac = check_folder(staging, cache_dir)
        name = robot.name
        if name in names():
            raise PackageError("name", f"a robot {name!r} is already in the catalog", "conflict")
        final = robots_dir / name
        try:
            os.rename(staging, final)
        except OSError as exc:
            raise PackageError("name", f"cannot keep {name!r}: {exc}", "conflict") from None
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    return InstalledRobot(name, final, members, size, pose, jac)
