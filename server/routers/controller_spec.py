"""``/api/controller/spec``: the live controller as a :class:`~wbc.spec.ControllerSpec`."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from pydantic import BaseModel, ConfigDict, model_validator

from sessions import InvalidInput

from ..services import controller_spec as service

router = APIRouter(prefix="/api", tags=["controller"])


class ControllerSpecOut(BaseModel):
    """The live controller spec, as data and as YAML text."""

    spec: dict[str, Any]
    yaml: str
    session_id: str | None


class ControllerSpecIn(BaseModel):
    """A new controller spec: ``spec`` (plain data) or ``yaml`` (YAML or JSON text)."""

    model_config = ConfigDict(extra="forbid")

    spec: dict[str, Any] | None = None
    yaml: str | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.spec is None) == (self.yaml is None):
            raise ValueError("give exactly one of spec and yaml")
        return self


def _out(request: Request) -> ControllerSpecOut:
    st = request.app.state.studio
    spec = service.current_spec(st)
    return ControllerSpecOut(
        spec=spec.to_dict(), yaml=spec.to_yaml(), session_id=st.active_session_id
    )


@router.get("/controller/spec", response_model=ControllerSpecOut)
def get_controller_spec(request: Request) -> ControllerSpecOut:
    """The live controller: robot, tasks (frames, weights, priorities, gains), scene, solver."""
    return _out(request)


@router.put(
    "/controller/spec",
    response_model=ControllerSpecOut,
    responses={422: {"description": "invalid spec; `field` names the bad field"}},
)
def put_controller_spec(body: ControllerSpecIn, request: Request) -> ControllerSpecOut:
    """Replace the live controller between two cycles and save it with the active session.

    The refusal rules are those of a scene switch (``PUT /api/controller/scene``); an
    invalid spec is a 422 naming the field (``spec.tasks[2].weights``) and changes nothing.
    """
    data = body.spec if body.spec is not None else body.yaml
    if data is None:
        raise InvalidInput("spec", "give exactly one of spec and yaml")
    service.apply_spec(request.app.state.studio, data)
    return _out(request)
