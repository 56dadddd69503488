"""Interrupted recordings (crash recovery): list them, keep one as a demonstration, discard."""

from __future__ import annotations

from fastapi import APIRouter, Path
from fastapi.responses import Response
from pydantic import BaseModel, Field

from .. import schemas as S
from ..deps import ServicesDep

router = APIRouter(prefix="/api/recording/interrupted", tags=["recording"])
ERRORS = {404: {"model": S.ErrorBody}, 422: {"model": S.ErrorBody}}
JournalId = Path(pattern="^[0-9a-f]{12}$", description="id of the interrupted recording")


class InterruptedOut(BaseModel):
    """A recording that a crash or a shutdown interrupted; its samples are on disk."""

    id: str
    session_id: str
    context: dict
    label: str
    started: float = Field(description="start time (Unix time, s)")
    n_samples: int
    duration: float = Field(description="recorded time (s)")


class KeepIn(BaseModel):
    """``POST /api/recording/interrupted/{id}/keep``."""

    model_config = {"extra": "forbid"}
    label: str | None = Field(None, max_length=200, description="default: the recording's label")


@router.get("", response_model=list[InterruptedOut])
def list_interrupted(services: ServicesDep) -> list[InterruptedOut]:
    """Recordings interrupted by a crash or a shutdown, oldest first."""
    return [InterruptedOut(**r.to_dict()) for r in services.recording.interrupted()]


@router.post("/{jid}/keep", response_model=S.DemoOut, status_code=201, responses=ERRORS)
def keep_interrupted(
    services: ServicesDep, jid: str = JournalId, body: KeepIn | None = None
) -> S.DemoOut:
    """Store the interrupted recording as a demonstration (source ``interrupted``)."""
    info = services.recording.keep_interrupted(jid, None if body is None else body.label)
    return S.DemoOut(**info.to_dict())


@router.delete("/{jid}", status_code=204, responses=ERRORS)
def discard_interrupted(services: ServicesDep, jid: str = JournalId) -> Response:
    """Delete the interrupted recording."""
    services.recording.discard_interrupted(jid)
    return Response(status_code=204)
