"""``/api/jobs``: background jobs, their recordings and their events (SSE)."""

from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response, StreamingResponse

from sessions import NotFound
from sessions.store import JOB_FINAL

from .. import schemas as S
from ..deps import JobDep, ServicesDep, StudioDep
from .common import ERRORS

router = APIRouter(prefix="/api/jobs", tags=["jobs"])

#: seconds between keep-alive comments on a quiet event stream
KEEPALIVE_S = 15.0


@router.get("", response_model=list[S.JobOut])
def list_jobs(st: StudioDep, session_id: str | None = None) -> list[S.JobOut]:
    """Jobs, newest first (of one session when ``session_id`` is given)."""
    return [S.JobOut(**j.to_dict()) for j in st.store.list_jobs(session_id)]


@router.post("", response_model=S.JobOut, status_code=202, responses=ERRORS)
def submit_job(body: S.JobIn, services: ServicesDep) -> S.JobOut:
    """Queue a job of any registered kind (``fit``, ``optimize``, ``experiment``)."""
    job = services.jobs.submit(body.kind, body.params, body.session_id)
    return S.JobOut(**job.to_dict())


@router.get("/{jid}", response_model=S.JobOut, responses=ERRORS)
def get_job(job: JobDep) -> S.JobOut:
    """One job."""
    return S.JobOut(**job.to_dict())


@router.get(
    "/{jid}/recording",
    responses={200: {"content": {"application/octet-stream": {}}}, **ERRORS},
)
def get_job_recording(job: JobDep, st: StudioDep) -> Response:
    """The job's rerun recording (``.rrd``; open it with ``rerun <file>``)."""
    path = st.store.job_recording_path(job)
    if not path.is_file():
        raise NotFound(f"job {job.id} has no recording")
    disposition = f'attachment; filename="{job.id}.rrd"'
    return Response(
        path.read_bytes(),
        media_type="application/octet-stream",
        headers={"Content-Disposition": disposition},
    )


@router.post("/{jid}/cancel", response_model=S.JobOut, responses=ERRORS)
def cancel_job(job: JobDep, services: ServicesDep) -> S.JobOut:
    """Cancel a job (cooperative, then terminate after a grace period)."""
    return S.JobOut(**services.jobs.cancel(job.id).to_dict())


@router.get(
    "/{jid}/events",
    responses={200: {"content": {"text/event-stream": {}}}, **ERRORS},
)
async def job_events(job: JobDep, st: StudioDep) -> StreamingResponse:
    """Server-sent events: the job as JSON on every change, until it ends.

    The stream is pushed by the job runner's publisher; it never polls the store.
    """
    events = st.job_events
    loop = asyncio.get_running_loop()
    sub = await run_in_threadpool(events.subscribe, job.id, loop, st.store.get_job)

    async def stream():
        last = None
        current = sub.first
        try:
            while True:
                key = (current.state, current.progress, current.message)
                if key != last:
                    last = key
                    yield f"event: job\ndata: {json.dumps(current.to_dict())}\n\n"
                if current.state in JOB_FINAL:
                    yield "event: end\ndata: {}\n\n"
                    return
                try:
                    current = await asyncio.wait_for(sub.queue.get(), KEEPALIVE_S)
                except TimeoutError:
                    yield ": keep-alive\n\n"
        finally:
            events.unsubscribe(sub)

    return StreamingResponse(
        stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"}
    )
