"""``/api/health`` and ``/api/studio``: liveness, loop figures, what the page shows."""

from __future__ import annotations

from fastapi import APIRouter, Request

from .. import rerun_proxy
from .. import schemas as S
from ..deps import StudioDep
from .common import ERRORS, stats_out
from .sessions import session_out

router = APIRouter(prefix="/api", tags=["studio"])


@router.get("/health", response_model=S.Health)
def health(st: StudioDep) -> S.Health:
    """Liveness and control-loop figures."""
    s = st.loop.stats()
    diverged_since_reset, fallbacks_since_reset = st.services.live.alerts_since_reset()
    return S.Health(
        status="ok" if s.alive and not s.stalled else "degraded",
        loop_hz=s.measured_hz,
        loop_rate_hz=s.rate_hz,
        missed_deadlines=s.missed_deadlines,
        cycles=s.cycles,
        last_cycle_us=s.last_cycle_us,
        robot=st.robot_name,
        jobs_running=len(st.jobs.running()),
        rerun=bool(st.hub and st.hub.running),
        viser=st.scene is not None,
        diverged=s.diverged,
        fallbacks=s.fallbacks,
        diverged_since_reset=diverged_since_reset,
        fallbacks_since_reset=fallbacks_since_reset,
        fallen=s.fallen,
        loop_impl=s.impl,
        loop_alive=s.alive,
        loop_stalled=s.stalled,
        loop_heartbeat_age_s=s.heartbeat_age_s,
        loop_restarts=s.restarts,
        web_stalls=s.web_stalls,
    )


@router.get("/studio", response_model=S.StudioOut)
def get_studio(request: Request, st: StudioDep) -> S.StudioOut:
    """What the scene shows, and where the viewers are."""
    active = st.active_session()
    viser_url = None
    if st.viser_server is not None:
        # Always through the studio's checked proxy: viser's own port wants its token.
        viser_url = "/viser/"
    rerun_url = None
    if st.hub is not None and st.hub.running:
        # the same for the rerun viewer and the job recordings it opens (server.rerun_proxy)
        # always through the studio: the proxy drops the viewer page's web-font links
        rerun_url = rerun_proxy.viewer_url(request, rerun_proxy.viewer_recordings(st))
    return S.StudioOut(
        active_session=session_out(st, active) if active else None,
        robot=st.robot_name,
        viser_url=viser_url,
        rerun_url=rerun_url,
        token_required=st.config.needs_token,
        controlled_by=st.controller_client,
        loop=stats_out(st.loop.stats()),
    )


@router.put("/studio/session", response_model=S.SessionOut, responses=ERRORS)
def set_active_session(body: S.ActiveIn, st: StudioDep) -> S.SessionOut:
    """Show a session in the scene (switches the live robot to the session's robot)."""
    return session_out(st, st.activate(body.session_id))
