"""Forwarding to loopback-only viewers (viser, rerun) behind the studio's token.

The viewers have no access control of their own and listen on 127.0.0.1 only;
their pages, assets and streams reach a non-loopback user through the studio's
port, where the HTTP middleware checks the token. Responses are streamed through
(the rerun viewer's wasm is ~40 MB; its gRPC-web stream never ends by itself).
"""

from __future__ import annotations

from collections.abc import Callable

import httpx
from fastapi import Request
from fastapi.responses import StreamingResponse

# Hop-by-hop headers, and what must not reach the loopback viewer (the token) or come
# back with a body re-chunked by Starlette.
_HOP = {"connection", "keep-alive", "transfer-encoding", "te", "upgrade", "content-length"}
_PRIVATE = {"host", "cookie", "authorization"}


async def forward(
    request: Request,
    url: str,
    on_chunk: Callable[[int], None] | None = None,
    upstream_headers: dict[str, str] | None = None,
) -> StreamingResponse:
    """Send ``request`` (method, query, body, headers) to ``url`` and stream the answer back.

    Args:
        request: the incoming request (its token was checked by the middleware).
        url: the loopback URL to send it to.
        on_chunk: called with the size (bytes) of every chunk passed back.
        upstream_headers: headers added for the viewer only (its own token).

    Returns:
        The upstream status, headers (hop-by-hop ones dropped) and body, streamed.
    """
    extra = upstream_headers or {}
    dropped = _HOP | _PRIVATE | {k.lower() for k in extra}  # a client's copy never passes
    headers = {k: v for k, v in request.headers.items() if k.lower() not in dropped}
    headers.update(extra)
    body = await request.body() if request.method in ("POST", "PUT", "PATCH") else None
    client = httpx.AsyncClient(timeout=httpx.Timeout(None, connect=10.0))
    params = [(k, v) for k, v in request.query_params.multi_items() if k != "token"]
    upstream_request = client.build_request(
        request.method, url, params=params, headers=headers, content=body
    )
    try:
        upstream = await client.send(upstream_request, stream=True)
    except httpx.HTTPError:
        await client.aclose()
        raise

    async def chunks():
        try:
            async for chunk in upstream.aiter_raw():
                if on_chunk is not None:
                    on_chunk(len(chunk))
                yield chunk
        finally:
            await upstream.aclose()
            await client.aclose()

    out = {k: v for k, v in upstream.headers.items() if k.lower() not in _HOP}
    return StreamingResponse(chunks(), status_code=upstream.status_code, headers=out)
