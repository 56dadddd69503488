"""``POST /api/robots``: add a user's robot from a package (a zip of spec, URDF, meshes).

Every check of :func:`robots.package.install_package` runs before anything is kept;
a refused package answers 4xx naming the problem and leaves nothing in the data
directory. The robot is then in the catalog (``GET /api/robots``) and sessions can
be created on it.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, File, UploadFile
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel

from robots import package as packages
from sessions import Conflict, InvalidInput, TooLarge

from ..deps import StudioDep
from .common import ERRORS
from .sessions import read_limited

router = APIRouter(prefix="/api", tags=["robots"])


class RobotPackageOut(BaseModel):
    """A robot package kept in the catalog.

    Attributes:
        name: catalog name.
        frames: its task frames.
        actuated_joints: its actuated joints.
        floating_base: whether the root is a free flyer.
        members: files in the package.
        bytes: their total size.
        pose_error: largest pinocchio–MuJoCo site-pose difference in the check.
        jacobian_error: largest Jacobian difference in the check.
    """

    name: str
    frames: list[str]
    actuated_joints: list[str]
    floating_base: bool
    members: int
    bytes: int
    pose_error: float
    jacobian_error: float


def _refusal(err: packages.PackageError) -> Exception:
    if err.kind == "too_large":
        return TooLarge(err.field, err.reason)
    if err.kind == "conflict":
        return Conflict(str(err))
    return InvalidInput(err.field, err.reason)


@router.post("/robots", response_model=RobotPackageOut, status_code=201, responses=ERRORS)
async def add_robot(
    st: StudioDep,
    package: Annotated[UploadFile, File(description="zip: robot.yaml, the URDF and its meshes")],
) -> RobotPackageOut:
    """Add a robot from a package; it is checked completely before it is kept."""
    data = await read_limited(package, packages.MAX_TOTAL_BYTES)
    try:
        kept = await run_in_threadpool(
            packages.install_package, data, st.config.data_dir / "robots"
        )
    except packages.PackageError as err:
        raise _refusal(err) from None
    robot = await run_in_threadpool(st.robot, kept.name)
    return RobotPackageOut(
        name=kept.name,
        frames=list(robot.frames),
        actuated_joints=list(robot.actuated_joints),
        floating_base=robot.floating_base,
        members=kept.members,
        bytes=kept.bytes,
        pose_error=kept.pose_error,
        jacobian_error=kept.jacobian_error,
    )
