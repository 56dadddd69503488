"""Web security of the studio's port: Host, Origin, cross-site requests, token, body size.

One ASGI middleware (:class:`SecurityMiddleware`) guards every HTTP request and every
websocket, whatever the bind:

- **Host** (DNS rebinding): the ``Host`` header must name the bound address, a
  loopback name (``localhost``, ``127.0.0.1``, ``::1``) or a name given with
  ``serve --allowed-host``. A wildcard bind (``0.0.0.0``, ``::``) accepts any name, as
  it always requires the token.
- **Origin** (cross-site requests, cross-site websocket hijacking): a request that
  carries ``Origin`` must come from the studio's own origin (the Origin's host and
  port equal the ``Host`` header); ``Origin: null`` is refused.
- **State changes** (``POST``, ``PUT``, ``PATCH``, ``DELETE``) need the custom header
  :data:`CLIENT_HEADER` (any value) or a valid ``Authorization: Bearer`` token. A web
  page of another site cannot add a custom header without a CORS preflight, which the
  studio never grants, and a browser never adds ``Authorization`` on its own; so a
  cross-site form or ``fetch`` cannot change anything, even without ``Origin``.
- **Token**: required on every request when the bind is not loopback
  (:func:`server.config.is_loopback`); taken from ``Authorization: Bearer`` (also on
  websockets), the ``token`` query parameter (which sets an HttpOnly, SameSite=Strict
  cookie) or that cookie.
- **Body size**: a request body over the limit is refused with 413, counted on the
  bytes as they arrive, so a chunked body without ``Content-Length`` is held to it too.

Query tokens never reach the logs: :class:`RedactTokenFilter` rewrites ``token=…`` in
uvicorn's access log lines.
"""

from __future__ import annotations

import hmac
import json
import logging
import re
import urllib.parse
from collections.abc import Iterable
from http.cookies import SimpleCookie

from sessions import TooLarge

__all__ = [
    "CLIENT_HEADER",
    "BodyTooLarge",
    "TOKEN_COOKIE",
    "RedactTokenFilter",
    "SecurityMiddleware",
    "allowed_host_names",
    "caused_by_body_limit",
    "install_log_redaction",
]

#: the custom header a state-changing request must carry (the page's ``fetch`` adds it)
CLIENT_HEADER = "x-wbc-studio"
#: the cookie that carries the token after a ``?token=`` link was opened
TOKEN_COOKIE = "wbc_token"
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
WILDCARD_BINDS = frozenset({"0.0.0.0", "::", ""})
_SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
_TOKEN_IN_TEXT = re.compile(r"(token=)[^&\s\"']+", re.IGNORECASE)


def allowed_host_names(host: str, extra: Iterable[str] = ()) -> frozenset[str] | None:
    """Host names the studio answers to when bound to ``host``; None: any name.

    Args:
        host: the bind address (``serve --host``).
        extra: further names (``serve --allowed-host``), e.g. the machine's DNS name.
    """
    if host in WILDCARD_BINDS:
        return None
    return frozenset({host.lower().strip("[]"), *LOOPBACK_NAMES, *(e.lower() for e in extra)})


def _host_name(netloc: str) -> str:
    """The host part of ``host[:port]`` or ``[v6]:port``, lower-case, without brackets."""
    netloc = netloc.strip().lower()
    if netloc.startswith("["):
        return netloc[1 : netloc.find("]")] if "]" in netloc else netloc
    if netloc.count(":") == 1:
        return netloc.rsplit(":", 1)[0]
    return netloc


def _origin_netloc(origin: str) -> str | None:
    """``host[:port]`` of an Origin header with the scheme's default port dropped."""
    parts = urllib.parse.urlsplit(origin)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return None
    default = {"http": 80, "https": 443}[parts.scheme]
    try:
        port = parts.port
    except ValueError:
        return None
    name = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
    return name if port in (None, default) else f"{name}:{port}"


def _strip_default_port(netloc: str, scheme: str) -> str:
    default = ":443" if scheme in ("https", "wss") else ":80"
    netloc = netloc.strip().lower()
    return netloc[: -len(default)] if netloc.endswith(default) else netloc


class BodyTooLarge(TooLarge):
    """Raised from ``receive`` when a request body passes the byte limit (HTTP 413).

    The application's :class:`~sessions.TooLarge` handler answers it; where a parser
    wraps it (FastAPI turns body errors into a 400), :func:`caused_by_body_limit`
    finds it in the chain.
    """

    def __init__(self, limit: int):
        super().__init__("body", f"request body over {limit} bytes")


class SecurityMiddleware:
    """The checks of this module, in front of the whole application.

    Args:
        app: the ASGI application.
        host: the bind address.
        token: the access token, or None when none is required (loopback binds).
        max_body_bytes: the largest request body (bytes).
        allowed_hosts: further host names to answer to.
        read_only_posts: path prefixes whose ``POST`` only reads (the rerun viewer's
            gRPC-web calls): exempt from the custom-header rule, still same-origin.
    """

    def __init__(
        self,
        app,
        host: str,
        token: str | None,
        max_body_bytes: int,
        allowed_hosts: Iterable[str] = (),
        read_only_posts: Iterable[str] = (),
    ):
        self.app = app
        self.read_only_posts = tuple(read_only_posts)
        self.hosts = allowed_host_names(host, allowed_hosts)
        self.token = token
        self.max_body_bytes = int(max_body_bytes)

    # -- checks -------------------------------------------------------------------------
    def _refusal(self, scope) -> tuple[int, str, str | None] | None:
        """``(status, reason, field)`` when the request must be refused, else None."""
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "")
        if self.hosts is not None and _host_name(host) not in self.hosts:
            reason = "is not served here (allowed: the bound address, loopback, --allowed-host)"
            return 421, f"Host {host!r} {reason}", "host"
        origin = headers.get("origin")
        if origin is not None:
            scheme = scope.get("scheme", "http")
            if _origin_netloc(origin) != _strip_default_port(host, scheme):
                return 403, f"cross-origin request from {origin!r} refused", "origin"
        changes = scope["type"] == "http" and scope["method"] not in _SAFE_METHODS
        reads = any(scope["path"].startswith(p) for p in self.read_only_posts)
        if changes and not reads:
            if CLIENT_HEADER not in headers and not self._bearer_ok(headers):
                return (
                    403,
                    f"state-changing requests need the {CLIENT_HEADER!r} header "
                    "(or an Authorization: Bearer token)",
                    CLIENT_HEADER,
                )
        if self.token is not None and not self._token_ok(scope, headers):
            return 401, "a valid access token is required (printed at start)", "token"
        return None

    def _bearer_ok(self, headers: dict[str, str]) -> bool:
        auth = headers.get("authorization", "")
        if self.token is None or not auth.lower().startswith("bearer "):
            return False
        return hmac.compare_digest(auth[7:].strip().encode(), self.token.encode())

    def _token_ok(self, scope, headers: dict[str, str]) -> bool:
        if self._bearer_ok(headers):
            return True
        query = urllib.parse.parse_qs(scope.get("query_string", b"").decode("latin-1"))
        cookie = SimpleCookie()
        try:
            cookie.load(headers.get("cookie", ""))
        except Exception:  # a malformed cookie header is no token
            cookie = SimpleCookie()
        given = [*query.get("token", [])]
        if TOKEN_COOKIE in cookie:
            given.append(cookie[TOKEN_COOKIE].value)
        return any(hmac.compare_digest(g.encode(), self.token.encode()) for g in given)

    def _query_token(self, scope) -> bool:
        query = urllib.parse.parse_qs(scope.get("query_string", b"").decode("latin-1"))
        return self.token is not None and any(
            hmac.compare_digest(g.encode(), self.token.encode()) for g in query.get("token", [])
        )

    # -- ASGI ---------------------------------------------------------------------------
    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        refusal = self._refusal(scope)
        if refusal is not None:
            status, reason, field = refusal
            if scope["type"] == "websocket":
                await receive()  # the handshake's websocket.connect
                await send({"type": "websocket.close", "code": 1008, "reason": reason[:120]})
                return
            return await _send_error(send, status, reason, field)
        if scope["type"] == "websocket":
            return await self.app(scope, receive, send)
        return await self._http(scope, receive, send)

    async def _http(self, scope, receive, send):
        limit = self.max_body_bytes
        for k, v in scope["headers"]:
            if k.lower() == b"content-length" and v.isdigit() and int(v) > limit:
                return await _send_error(send, 413, f"request body over {limit} bytes", "body")
        received = 0
        started = False
        set_cookie = self._query_token(scope)

        async def limited_receive():
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
            return message

        async def guarded_send(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                if set_cookie:
                    cookie = f"{TOKEN_COOKIE}={self.token}; HttpOnly; SameSite=Strict; Path=/"
                    message = dict(message)
                    message["headers"] = [
                        *message.get("headers", []),
                        (b"set-cookie", cookie.encode("latin-1")),
                    ]
            await send(message)

        try:
            await self.app(scope, limited_receive, guarded_send)
        except BodyTooLarge:
            if not started:
                await _send_error(send, 413, f"request body over {limit} bytes", "body")
        except Exception as exc:
            # A handler that wrapped the overflow in its own exception (e.g. a form parser).
            if caused_by_body_limit(exc) and not started:
                await _send_error(send, 413, f"request body over {limit} bytes", "body")
            else:
                raise


def caused_by_body_limit(exc: BaseException | None) -> BodyTooLarge | None:
    """The :class:`BodyTooLarge` that ``exc`` is or was caused by, else None."""
    seen = 0
    while exc is not None and seen < 10:
        if isinstance(exc, BodyTooLarge):
            return exc
        exc = exc.__cause__ or exc.__context__
        seen += 1
    return None


async def _send_error(send, status: int, detail: str, field: str | None) -> None:
    loc = [] if field is None else [field]
    errors = [{"loc": loc, "field": field, "msg": detail}]
    body = json.dumps({"detail": detail, "field": field, "errors": errors}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


class RedactTokenFilter(logging.Filter):
    """Replace the value of every ``token=`` in a log record by ``***``."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.args:
            args = record.args if isinstance(record.args, tuple) else (record.args,)
            record.args = tuple(
                _TOKEN_IN_TEXT.sub(r"\1***", a) if isinstance(a, str) else a for a in args
            )
        if isinstance(record.msg, str) and "token=" in record.msg.lower():
            record.msg = _TOKEN_IN_TEXT.sub(r"\1***", record.msg)
        return True


def install_log_redaction() -> None:
    """Add :class:`RedactTokenFilter` to uvicorn's loggers (once)."""
    for name in ("uvicorn.access", "uvicorn.error", "uvicorn"):
        logger = logging.getLogger(name)
        if not any(isinstance(f, RedactTokenFilter) for f in logger.filters):
            logger.addFilter(RedactTokenFilter())
