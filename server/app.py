"""The FastAPI application: lifespan (studio, viser, live loop, rerun hub), errors, token."""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager
from importlib import resources

from fastapi import FastAPI
from fastapi.responses import HTMLResponse

from . import rerun_proxy, viser_proxy
from .config import StudioConfig
from .errors import install_error_handlers
from .job_schema import install_job_schema
from .jobs import JobKind
from .routers import (
    assistant,
    controller,
    controller_spec,
    demonstrations,
    docs,
    jobs,
    models,
    recording,
    recovery,
    robot_packages,
    robots,
    sessions,
    studio,
)
from .security import SecurityMiddleware, install_log_redaction
from .studio import Studio

log = logging.getLogger("wbc_studio")


def landing_page() -> str:
    """The HTML of ``/``."""
    return (resources.files("web") / "static" / "index.html").read_text()


def _job_kinds(extra: dict[str, JobKind] | None) -> dict[str, JobKind]:
    """The studio's own job kinds, with ``extra`` merged over them."""
    from .tasks import JOB_KINDS

    return {**JOB_KINDS, **(extra or {})}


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
        st = Studio(config, job_kinds=_job_kinds(job_kinds))
        st.start()
        app.state.studio = st
        try:
            yield
        finally:
            st.stop()

    app = FastAPI(
        title="wbc-studio",
        description="Teach whole-body controllers by demonstration (ARC-OPT). Every route "
        "lives under /api/; errors are JSON objects with a reason in `detail`, the "
        "offending field in `field` and every problem in `errors`.",
        version="0.1.0",
        lifespan=lifespan,
        docs_url=None,  # served by routers.docs with local assets
        redoc_url=None,  # ReDoc's bundle loads its logo from a CDN: Swagger UI only
    )
    app.include_router(studio.router)
    app.include_router(robots.router)
    app.include_router(robot_packages.router)
    app.include_router(sessions.router)
    app.include_router(demonstrations.router)
    app.include_router(recording.router)
    app.include_router(recovery.router)
    app.include_router(models.router)
    app.include_router(jobs.router)
    app.include_router(controller.router)
    app.include_router(controller_spec.router)
    app.include_router(assistant.router)
    app.include_router(viser_proxy.router)
    app.include_router(rerun_proxy.router)
    app.include_router(docs.router)
    app.state.rerun_proxy = rerun_proxy.RerunProxyStats()

    install_error_handlers(app)
    install_job_schema(app, lambda: _job_kinds(job_kinds))

    # Host, Origin, cross-site state changes, token and body size (server.security).
    app.add_middleware(
        SecurityMiddleware,
        host=config.host,
        token=config.token,
        max_body_bytes=config.max_upload_bytes,
        allowed_hosts=config.allowed_hosts,
    )
    install_log_redaction()

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def index() -> HTMLResponse:
        return HTMLResponse(landing_page())

    return app
