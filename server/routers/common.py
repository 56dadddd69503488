"""What the routers share: the error responses they document."""

from __future__ import annotations

from .. import schemas as S

#: error statuses a route may answer, each with the JSON error body
ERRORS = {
    404: {"model": S.ErrorBody},
    409: {"model": S.ErrorBody},
    413: {"model": S.ErrorBody},
    422: {"model": S.ErrorBody},
}
