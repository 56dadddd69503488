"""What the routers share: the error responses they document."""

from __future__ import annotations

from .. import schemas as S
from ..live import LoopStats

#: error statuses a route may answer, each with the JSON error body
ERRORS = {
    404: {"model": S.ErrorBody},
    409: {"model": S.ErrorBody},
    413: {"model": S.ErrorBody},
    422: {"model": S.ErrorBody},
}


def stats_out(s: LoopStats) -> S.LoopStatsOut:
    """The loop's counters and health as the API shows them."""
    return S.LoopStatsOut(
        rate_hz=s.rate_hz,
        measured_hz=s.measured_hz,
        cycles=s.cycles,
        missed_deadlines=s.missed_deadlines,
        last_cycle_us=s.last_cycle_us,
        diverged=s.diverged,
        fallbacks=s.fallbacks,
        overruns=s.overruns,
        impl=s.impl,
        alive=s.alive,
        stalled=s.stalled,
        restarts=s.restarts,
        fallen=s.fallen,
        base_height=s.base_height,
        loop_residual=s.loop_residual,
        mapping_residual=s.mapping_residual,
    )
