"""The rerun web viewer and the job recordings it shows, behind the studio's own port.

The rerun hub (:mod:`server.rerun_hub`) listens on 127.0.0.1 only and serves nothing
but the viewer's page, JavaScript and wasm: no gRPC relay, no recording. The page
embeds the viewer from ``/rerun/`` on the studio's port (forwarded to the hub's web
port) with one ``?url=`` per recent job, each the studio's
``/api/jobs/{id}/recording.rrd``: the job's ``.rrd`` file, streamed and followed
while the job runs, so the viewer draws a running job live. Every request passes
the Host, Origin and token checks of :mod:`server.security`, the hub's port has no
data to give.
"""

from __future__ import annotations

import asyncio
import re
import urllib.parse
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from pathlib import Path

import httpx
from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, JSONResponse, StreamingResponse

from sessions import NotFound
from sessions.store import JOB_FINAL

from .deps import JobDep, StudioDep
from .proxy import forward

router = APIRouter(include_in_schema=False)


@dataclass
class RerunProxyStats:
    """What went through the proxy (for the page's status and the tests).

    Attributes:
        viewer_requests: requests for the viewer's page and assets.
        streams_opened: job recordings opened by viewers.
        bytes_streamed: bytes of those recordings passed to viewers.
    """

    viewer_requests: int = 0
    streams_opened: int = 0
    bytes_streamed: int = 0

    def count(self, n: int) -> None:
        """Add ``n`` streamed bytes."""
        self.bytes_streamed += n


#: the viewer's examples list, served here: the default one is on the internet
MANIFEST_PATH = "/rerun/wbc-studio-examples.json"
#: what the viewer's page loads from the internet: web fonts (it falls back to its own)
_FONT_LINKS = re.compile(r"<link[^>]*fonts\.(?:googleapis|gstatic)\.com[^>]*/?>", re.S)


#: the most job recordings the embedded viewer opens (the newest)
MAX_VIEWER_RECORDINGS = 8
#: seconds between looks at a running job's recording for bytes it has not sent yet
FOLLOW_POLL_S = 0.25
#: bytes read from a recording file at a time
CHUNK_BYTES = 1 << 16


def recording_path(job_id: str) -> str:
    """The studio's route of one job's recording, as the viewer fetches it."""
    return f"/api/jobs/{job_id}/recording.rrd"


def viewer_url(request: Request, job_ids: list[str]) -> str:
    """The proxied viewer, opening the recordings of ``job_ids`` from this request's origin.

    The viewer needs absolute URLs; they name the origin the page was loaded from, so
    the browser sends the studio's cookie with them. The query also hides the welcome
    screen and names a local (empty) examples list: the viewer fetches nothing from
    the internet.
    """
    origin = f"{request.url.scheme}://{request.url.netloc}"
    urls = "".join(
        f"url={urllib.parse.quote(origin + recording_path(j), safe='')}&" for j in job_ids
    )
    return f"/rerun/?{urls}hide_welcome_screen&manifest_url={urllib.parse.quote(MANIFEST_PATH)}"


def viewer_recordings(st) -> list[str]:
    """Ids of the newest jobs the viewer opens: those with a recording or running."""
    ids = []
    for job in st.store.list_jobs():
        if job.state == "running" or st.store.job_recording_path(job).is_file():
            ids.append(job.id)
        if len(ids) == MAX_VIEWER_RECORDINGS:
            break
    return ids


async def follow_file(
    path: Path, running: Callable[[], bool], on_chunk: Callable[[int], None] | None = None
) -> AsyncIterator[bytes]:
    """Yield a file's bytes, then those appended to it, until ``running()`` is False.

    A job's rerun ``FileSink`` appends to its ``.rrd`` while the job runs; the viewer
    decodes a stream, so what it gets it draws. Once the job is over, the rest of
    the file is sent and the stream ends.

    Args:
        path: the recording (it may appear only after the job started).
        running: whether the writer may still append.
        on_chunk: called with the size of each chunk sent.
    """
    while not path.is_file():
        if not running():
            return
        await asyncio.sleep(FOLLOW_POLL_S)
    with path.open("rb") as f:
        while True:
            chunk = f.read(CHUNK_BYTES)
            if chunk:
                if on_chunk is not None:
                    on_chunk(len(chunk))
                yield chunk
            elif running():
                await asyncio.sleep(FOLLOW_POLL_S)
            else:
                # the job may have written its last bytes between the read and the check
                rest = f.read()
                if not rest:
                    return
                if on_chunk is not None:
                    on_chunk(len(rest))
                yield rest


def _hub(request: Request):
    hub = request.app.state.studio.hub
    if hub is None or not hub.running:
        raise NotFound("the rerun hub is not running")
    return hub


def _stats(request: Request) -> RerunProxyStats:
    return request.app.state.rerun_proxy


@router.get(MANIFEST_PATH)
def rerun_examples() -> JSONResponse:
    """The viewer's examples list: none (the studio's recordings come by ``?url=``)."""
    return JSONResponse([])


@router.get("/rerun/{path:path}")
async def rerun_viewer(path: str, request: Request):
    """Forward the viewer's page and assets to the hub's web port.

    The page itself is read whole and its web-font links dropped (offline).
    """
    hub = _hub(request)
    _stats(request).viewer_requests += 1
    url = f"http://{hub.host}:{hub.web_port}/{path}"
    if path not in ("", "index.html"):
        return await forward(request, url)
    async with httpx.AsyncClient(timeout=10.0) as client:
        upstream = await client.get(url)
    if upstream.status_code != 200:
        return HTMLResponse(upstream.text, status_code=upstream.status_code)
    return HTMLResponse(_FONT_LINKS.sub("", upstream.text), headers={"Cache-Control": "no-store"})


@router.get(
    "/api/jobs/{jid}/recording.rrd",
    responses={200: {"content": {"application/octet-stream": {}}}, 404: {}},
    tags=["jobs"],
)
async def stream_job_recording(job: JobDep, st: StudioDep, request: Request) -> StreamingResponse:
    """A job's rerun recording, followed while the job runs (what the viewer opens)."""
    path = st.store.job_recording_path(job)
    if job.state in JOB_FINAL and not path.is_file():
        raise NotFound(f"job {job.id} has no recording")
    _stats(request).streams_opened += 1

    def running() -> bool:
        return st.store.get_job(job.id).state not in JOB_FINAL

    return StreamingResponse(
        follow_file(path, running, _stats(request).count),
        media_type="application/octet-stream",
        headers={"Cache-Control": "no-store"},
    )
