"""``/api/robots``: the robot catalog."""

from __future__ import annotations

from fastapi import APIRouter

import robots as catalog

from .. import schemas as S
from ..deps import StudioDep
from .common import ERRORS

router = APIRouter(prefix="/api", tags=["robots"])


@router.get("/robots", response_model=list[str])
def list_robots() -> list[str]:
    """Names of the catalog robots."""
    return catalog.names()


@router.get("/robots/{name}", response_model=S.RobotOut, responses=ERRORS)
def get_robot(name: str, st: StudioDep) -> S.RobotOut:
    """One catalog robot: task frames and joints."""
    r = st.robot(name)
    return S.RobotOut(
        name=r.name,
        frames=list(r.frames),
        actuated_joints=r.actuated_joints,
        floating_base=r.floating_base,
        nq=r.nq,
        nv=r.nv,
    )
