"""The FastAPI application: lifespan (studio, viser, live loop, rerun hub), errors, token."""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager
from importlib import resources

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from sessions import Conflict, InvalidInput, NotFound, StoreError, TooLarge

from . import rerun_proxy, viser_proxy
from .api import router
from .config import StudioConfig
from .jobs import JobKind
from .routers import recovery
from .security import SecurityMiddleware, caused_by_body_limit, install_log_redaction
from .studio import Studio

log = logging.getLogger("wbc_studio")


def _error(status: int, detail: str, field: str | None = None) -> JSONResponse:
    return JSONResponse({"detail": detail, "field": field}, status_code=status)


def _validation_reason(exc: RequestValidationError) -> tuple[str, str | None]:
    errors = exc.errors()
    if not errors:
        return "invalid request", None
    first = errors[0]
    loc = [str(x) for x in first.get("loc", ()) if x not in ("body", "query", "path")]
    field = ".".join(loc) or None
    return f"{field + ': ' if field else ''}{first.get('msg', 'invalid')}", field


def landing_page() -> str:
    """The HTML of ``/``."""
    return (resources.files("web") / "static" / "index.html").read_text()


def create_app(config: StudioConfig, job_kinds: dict[str, JobKind] | None = None) -> FastAPI:
    """Build the studio application.

    Args:
        config: server configuration.
        job_kinds: extra or replacement job kinds, merged over the studio's own.

    Returns:
        The app; its lifespan creates and starts the :class:`Studio` (viser scene, live
        loop, rerun hub, job runner) and stops it on shutdown.
    """

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        from .tasks import JOB_KINDS

        st = Studio(config, job_kinds={**JOB_KINDS, **(job_kinds or {})})
        st.start()
        app.state.studio = st
        try:
            yield
        finally:
            st.stop()

    app = FastAPI(
        title="wbc-studio",
        description="Teach whole-body controllers by demonstration (ARC-OPT). Every route "
        "lives under /api/; errors are JSON objects with a reason in `detail`.",
        version="0.1.0",
        lifespan=lifespan,
    )
    app.include_router(router)
    app.include_router(recovery.router)
    app.include_router(viser_proxy.router)
    app.include_router(rerun_proxy.router)
    app.state.rerun_proxy = rerun_proxy.RerunProxyStats()

    @app.exception_handler(NotFound)
    async def _not_found(_: Request, exc: NotFound):
        return _error(404, str(exc))

    @app.exception_handler(TooLarge)
    async def _too_large(_: Request, exc: TooLarge):
        return _error(413, str(exc), exc.field)

    @app.exception_handler(InvalidInput)
    async def _invalid(_: Request, exc: InvalidInput):
        return _error(422, str(exc), exc.field)

    @app.exception_handler(Conflict)
    async def _conflict(_: Request, exc: Conflict):
        return _error(409, str(exc))

    @app.exception_handler(StoreError)
    async def _store(_: Request, exc: StoreError):
        return _error(500, str(exc))

    @app.exception_handler(RequestValidationError)
    async def _request_invalid(_: Request, exc: RequestValidationError):
        detail, field = _validation_reason(exc)
        return _error(422, detail, field)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException):
        if caused_by_body_limit(exc):  # FastAPI wraps body errors into a 400
            return _error(413, f"request body over {config.max_upload_bytes} bytes", "body")
        return _error(exc.status_code, str(exc.detail))

    # Host, Origin, cross-site state changes, token and body size (server.security).
    app.add_middleware(
        SecurityMiddleware,
        host=config.host,
        token=config.token,
        max_body_bytes=config.max_upload_bytes,
        allowed_hosts=config.allowed_hosts,
        read_only_posts=(f"/{rerun_proxy.MESSAGE_SERVICE}/",),
    )
    install_log_redaction()

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def index() -> HTMLResponse:
        return HTMLResponse(landing_page())

    return app
