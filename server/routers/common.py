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
    return S.LoopStatsOut.model_validate(s, from_attributes=True)
