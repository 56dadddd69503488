"""The viser scene behind the studio's own port, for non-loopback binds.

viser has no access control; it listens on 127.0.0.1 only and refuses every
connection without its per-start token (:mod:`server.viser_access`). The page loads
the scene from ``/viser/`` on the studio's port: plain HTTP requests are forwarded
to viser, and the scene's websocket (which the viser client opens at the page's own
URL) is bridged to viser's, both with viser's token added. Both pass the studio's
own checks (Host, Origin, its token on non-loopback binds) like every other request.
"""

from __future__ import annotations

import asyncio

import websockets
from fastapi import APIRouter, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import StreamingResponse

from .proxy import forward
from .viser_access import TOKEN_HEADER

router = APIRouter(include_in_schema=False)


def _viser_port(app) -> int:
    st = app.state.studio
    if st.viser_server is None:
        raise RuntimeError("the viser scene is not running")
    return st.viser_server.get_port()


def _viser_headers(app) -> dict[str, str]:
    """What viser's port asks of the proxy: its token."""
    return {TOKEN_HEADER: app.state.studio.viser_token}


@router.get("/viser/{path:path}")
async def viser_http(path: str, request: Request) -> StreamingResponse:
    """Forward a GET to viser (the token was checked by the HTTP middleware)."""
    url = f"http://127.0.0.1:{_viser_port(request.app)}/{path}"
    return await forward(request, url, upstream_headers=_viser_headers(request.app))


@router.websocket("/viser")
async def viser_socket(ws: WebSocket) -> None:
    """Bridge the scene's websocket to viser (Origin and token checked by the middleware)."""
    protocols = ws.scope.get("subprotocols") or []
    upstream_url = f"ws://127.0.0.1:{_viser_port(ws.app)}"
    async with websockets.connect(
        upstream_url,
        subprotocols=protocols or None,
        max_size=None,
        additional_headers=_viser_headers(ws.app),
    ) as upstream:
        await ws.accept(subprotocol=upstream.subprotocol)

        async def down() -> None:
            async for msg in upstream:
                if isinstance(msg, bytes):
                    await ws.send_bytes(msg)
                else:
                    await ws.send_text(msg)

        async def up() -> None:
            try:
                while True:
                    msg = await ws.receive()
                    if msg["type"] == "websocket.disconnect":
                        return
                    await upstream.send(msg.get("bytes") or msg.get("text") or b"")
            except WebSocketDisconnect:
                return

        tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
        _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        for t in pending:
            t.cancel()
