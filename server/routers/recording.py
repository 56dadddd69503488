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


@router.post("/stop", response_model=S.RecordedOut, responses=ERRORS)
def stop_recording(services: ServicesDep, body: S.RecordingStop | None = None) -> S.RecordedOut:
    """Stop recording and store the demonstration, its idle start and end trimmed.

    The untrimmed original goes to the trash (``untrimmed_id``): restoring it undoes the
    trim. ``trim_idle: false`` stores the recording as taken.
    """
    body = body or S.RecordingStop()
    stopped = services.recording.stop(body.label, trim_idle=body.trim_idle)
    trim = None
    if stopped.trim is not None:
        trim = S.TrimRangeOut(**asdict(stopped.trim), n_kept=stopped.trim.n_kept)
    return S.RecordedOut(**stopped.demo.to_dict(), trim=trim, untrimmed_id=stopped.untrimmed_id)
