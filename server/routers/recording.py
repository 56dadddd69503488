"""``/api/recording``: record the live robot as a demonstration."""

from __future__ import annotations

from dataclasses import asdict

from fastapi import APIRouter

from .. import schemas as S
from ..deps import ServicesDep
from .common import ERRORS

router = APIRouter(prefix="/api/recording", tags=["recording"])


def recording_out(services) -> S.RecordingOut:
    """The recorder's state."""
    return S.RecordingOut(**asdict(services.recording.status()))


@router.get("", response_model=S.RecordingOut)
def get_recording(services: ServicesDep) -> S.RecordingOut:
    """Whether a recording runs, its context and sample count."""
    return recording_out(services)


@router.post("/start", response_model=S.RecordingOut, responses=ERRORS)
def start_recording(body: S.RecordingStart, services: ServicesDep) -> S.RecordingOut:
    """Start recording the live robot for a session, with a context."""
    services.recording.start(body.session_id, body.context, body.label)
    return recording_out(services)


@router.put("/context", response_model=S.RecordingOut, responses=ERRORS)
def set_recording_context(body: S.RecordingContext, services: ServicesDep) -> S.RecordingOut:
    """Change the context of the running recording."""
    services.recording.set_context(body.context)
    return recording_out(services)


@router.post("/stop", response_model=S.DemoOut, responses=ERRORS)
def stop_recording(services: ServicesDep, body: S.RecordingStop | None = None) -> S.DemoOut:
    """Stop recording and store the demonstration."""
    info = services.recording.stop(None if body is None else body.label)
    return S.DemoOut(**info.to_dict())
