"""The viser scene server with its own per-start token, checked on every connection.

viser has no access control, and a TCP port on 127.0.0.1 is open to every local
process and to every web page the user visits (a page may open a websocket to any
port). So the studio starts viser with a random token that only the studio knows:
every HTTP request and websocket handshake reaching viser's port must carry it in
:data:`TOKEN_HEADER`, or gets 403. Browsers never see the token: the page loads the
scene through the studio's own port (:mod:`server.viser_proxy`), where the studio's
Host, Origin and token checks apply, and the proxy adds the header upstream.
"""

from __future__ import annotations

import hmac
import http
import http.client
import secrets
import threading
from collections.abc import Callable

__all__ = ["TOKEN_HEADER", "start_viser"]

#: the header that carries viser's token (sent by the proxy only)
TOKEN_HEADER = "X-WBC-Viser-Token"
# viser builds its websockets server inside ViserServer's constructor: the check is
# installed for that call only, and one start at a time.
_STARTING = threading.Lock()


def _checked(token: str, inner: Callable | None) -> Callable:
    """A websockets ``process_request`` that refuses a handshake without ``token``."""

    def process_request(connection, request):
        sent = request.headers.get(TOKEN_HEADER, "")
        if not hmac.compare_digest(sent.encode(), token.encode()):
            return connection.respond(http.HTTPStatus.FORBIDDEN, "viser token missing or wrong\n")
        return None if inner is None else inner(connection, request)

    return process_request


def start_viser(port: int = 0):
    """Start a ``viser.ViserServer`` on 127.0.0.1 that answers only with its token.

    Args:
        port: the TCP port (0: a free one).

    Returns:
        ``(server, token)``: the running server and the token every connection to its
        port must send in :data:`TOKEN_HEADER`.
    """
    import viser
    import websockets.asyncio.server as ws_server

    token = secrets.token_urlsafe(32)
    serve = ws_server.serve

    def token_checked_serve(handler, *args, process_request=None, **kwargs):
        return serve(handler, *args, process_request=_checked(token, process_request), **kwargs)

    with _STARTING:
        ws_server.serve = token_checked_serve
        try:
            server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
        finally:
            ws_server.serve = serve
    # Fail closed: if viser ever builds its server another way, the check is not in place.
    if _status_without_token(server.get_port()) != http.HTTPStatus.FORBIDDEN:
        server.stop()
        raise RuntimeError("viser's port answers without its token: the check is not installed")
    return server, token


def _status_without_token(port: int) -> int:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        conn.request("GET", "/")
        return conn.getresponse().status
    finally:
        conn.close()
