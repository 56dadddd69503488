"""The rerun web viewer and its gRPC-web stream behind the studio's own port.

The rerun hub (:mod:`server.rerun_hub`) listens on 127.0.0.1 only. For a
non-loopback bind the page embeds the viewer from ``/rerun/`` on the studio's
port (its page, JavaScript and wasm forwarded to the hub's web port), pointed
at ``rerun+http://<studio>/proxy``; the viewer then calls the hub's message
proxy as gRPC-web (``POST /rerun.sdk_comms.v1alpha1.MessageProxyService/<method>``
on that origin), which is forwarded to the hub's gRPC port and streamed back.
Every request passes the token check of the HTTP middleware.
"""

from __future__ import annotations

import re
import urllib.parse
from dataclasses import dataclass

import httpx
from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, JSONResponse, StreamingResponse

from sessions import NotFound

from .proxy import forward

router = APIRouter(include_in_schema=False)
#: the gRPC service the viewer reads a proxy URL's recordings from
MESSAGE_SERVICE = "rerun.sdk_comms.v1alpha1.MessageProxyService"


@dataclass
class RerunProxyStats:
    """What went through the proxy (for the page's status and the tests).

    Attributes:
        viewer_requests: requests for the viewer's page and assets.
        streams_opened: gRPC-web calls forwarded to the message proxy.
        bytes_streamed: bytes of those calls' answers passed to viewers.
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


def viewer_url(request: Request) -> str:
    """The proxied viewer, pointed at the proxied gRPC endpoint of this request's origin.

    The query hides the welcome screen and names a local (empty) examples list, so
    the viewer fetches nothing from the internet.
    """
    scheme = "rerun+https" if request.url.scheme == "https" else "rerun+http"
    grpc = f"{scheme}://{request.url.netloc}/proxy"
    return (
        f"/rerun/?url={urllib.parse.quote(grpc)}&hide_welcome_screen"
        f"&manifest_url={urllib.parse.quote(MANIFEST_PATH)}"
    )


def _hub(request: Request):
    hub = request.app.state.studio.hub
    if hub is None or not hub.running:
        raise NotFound("the rerun hub is not running")
    return hub


def _stats(request: Request) -> RerunProxyStats:
    return request.app.state.rerun_proxy


@router.get(MANIFEST_PATH)
def rerun_examples() -> JSONResponse:
    """The viewer's examples list: none (the studio's recordings come over the proxy)."""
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


@router.post(f"/{MESSAGE_SERVICE}/{{method}}")
async def rerun_messages(method: str, request: Request) -> StreamingResponse:
    """Forward a gRPC-web call of the message proxy to the hub and stream its answer."""
    hub = _hub(request)
    stats = _stats(request)
    stats.streams_opened += 1
    url = f"http://{hub.host}:{hub.grpc_port}/{MESSAGE_SERVICE}/{method}"
    return await forward(request, url, on_chunk=stats.count)
