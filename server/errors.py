"""Error responses: every error is ``{"detail", "field", "errors"}``, the field as data.

``detail`` is one readable line, ``field`` the dotted name of the offending field (or
None), and ``errors`` lists every problem found (``loc``, ``field``, ``msg``), so a
client never has to parse a field name out of the message.
"""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from learning.context import ContextError
from sessions import Conflict, InvalidInput, NotFound, StoreError, TooLarge

from .security import caused_by_body_limit

log = logging.getLogger("wbc_studio")

#: the parts of a request a pydantic ``loc`` starts with; not part of the field name
_LOC_ROOTS = ("body", "query", "path", "header", "cookie")


def error_response(
    status: int, detail: str, field: str | None = None, errors: list[dict] | None = None
) -> JSONResponse:
    """The JSON error body (see :class:`server.schemas.ErrorBody`)."""
    if errors is None:
        errors = [{"loc": [] if field is None else field.split("."), "field": field, "msg": detail}]
    return JSONResponse({"detail": detail, "field": field, "errors": errors}, status_code=status)


def _field_of(loc: tuple) -> str | None:
    parts = [str(x) for x in loc]
    if parts and parts[0] in _LOC_ROOTS:
        parts = parts[1:]
    return ".".join(parts) or None


def validation_errors(exc: RequestValidationError) -> list[dict]:
    """One entry per pydantic error, malformed JSON reported as such (field ``body``)."""
    out = []
    for e in exc.errors():
        loc = tuple(e.get("loc", ()))
        if e.get("type") == "json_invalid":
            # pydantic's loc here is (body, character offset): not a field
            reason = (e.get("ctx") or {}).get("error", "invalid JSON")
            at = loc[1] if len(loc) > 1 else None
            where = f" at character {at}" if isinstance(at, int) else ""
            out.append(
                {"loc": ["body"], "field": "body", "msg": f"malformed JSON{where}: {reason}"}
            )
            continue
        field = _field_of(loc)
        out.append({"loc": [str(x) for x in loc], "field": field, "msg": e.get("msg", "invalid")})
    return out


def install_error_handlers(app: FastAPI) -> None:
    """Map the store's errors and request validation onto the JSON error body."""

    @app.exception_handler(NotFound)
    async def _not_found(_: Request, exc: NotFound):
        return error_response(404, str(exc))

    @app.exception_handler(TooLarge)
    async def _too_large(_: Request, exc: TooLarge):
        return error_response(413, str(exc), exc.field)

    @app.exception_handler(InvalidInput)
    async def _invalid(_: Request, exc: InvalidInput):
        return error_response(422, str(exc), exc.field)

    @app.exception_handler(ContextError)  # a context checked outside the store
    async def _context_invalid(_: Request, exc: ContextError):
        return error_response(422, str(exc), exc.field)

    @app.exception_handler(Conflict)
    async def _conflict(_: Request, exc: Conflict):
        return error_response(409, str(exc), exc.field)

    @app.exception_handler(StoreError)
    async def _store(_: Request, exc: StoreError):
        log.error("store error: %s", exc)
        return error_response(500, str(exc))

    from .loop_process import LoopUnavailable

    @app.exception_handler(LoopUnavailable)
    async def _loop_down(_: Request, exc: LoopUnavailable):
        return error_response(503, str(exc))

    @app.exception_handler(RequestValidationError)
    async def _request_invalid(_: Request, exc: RequestValidationError):
        errors = validation_errors(exc)
        if not errors:
            return error_response(422, "invalid request")
        first = errors[0]
        field = first["field"]
        detail = f"{field}: {first['msg']}" if field and field != "body" else first["msg"]
        return error_response(422, detail, field, errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException):
        too_large = caused_by_body_limit(exc)  # FastAPI wraps body errors into a 400
        if too_large is not None:
            return error_response(413, str(too_large), too_large.field)
        return error_response(exc.status_code, str(exc.detail))
