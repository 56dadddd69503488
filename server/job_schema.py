"""The OpenAPI schema of ``POST /api/jobs``: one variant per registered job kind.

The route takes any registered kind, so its pydantic model is open (``kind: str``,
``params: object``) and each kind's ``check`` validates the parameters. The schema the
API publishes states what those checks accept instead: a ``oneOf`` with one object per
kind, its ``kind`` a constant, ``session_id`` required where the kind runs on a
session, and ``params`` the kind's own schema (:attr:`server.jobs.JobKind.params_schema`).
It is built from the app's registered kinds when the schema is first asked for.
"""

from __future__ import annotations

from collections.abc import Callable

from fastapi import FastAPI

from .jobs import JobKind

__all__ = ["install_job_schema", "job_request_schema"]

#: the component name of the route's request body
COMPONENT = "JobIn"
_ID = {"type": "string", "pattern": "^[0-9a-f]{12}$", "description": "12 lowercase hex digits"}


def job_request_schema(kinds: dict[str, JobKind]) -> dict:
    """The JSON schema of a job request: one ``oneOf`` variant per kind in ``kinds``."""
    variants = []
    for name in sorted(kinds):
        kind = kinds[name]
        if kind.params_schema is None:
            params = {"type": "object", "description": f"the parameters of {name!r} jobs"}
        else:
            params = {**kind.params_schema(), "description": f"the parameters of {name!r} jobs"}
        session = _ID if kind.needs_session else {"anyOf": [_ID, {"type": "null"}]}
        required = ["kind", "session_id"] if kind.needs_session else ["kind"]
        if params.get("required"):
            required.append("params")
        variants.append(
            {
                "title": f"{name} job",
                "type": "object",
                "properties": {"kind": {"const": name}, "session_id": session, "params": params},
                "required": required,
                "additionalProperties": False,
            }
        )
    return {"title": COMPONENT, "description": "a job of a registered kind", "oneOf": variants}


def install_job_schema(app: FastAPI, kinds: Callable[[], dict[str, JobKind]]) -> None:
    """Publish :func:`job_request_schema` of ``kinds()`` as the body of ``POST /api/jobs``."""
    build = app.openapi

    def openapi() -> dict:
        if app.openapi_schema is None:
            schema = build()
            schema["components"]["schemas"][COMPONENT] = job_request_schema(kinds())
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi
