"""FastAPI dependencies: the running studio, its services, and objects named in the path.

An id in the path that names nothing is a 404, whatever its form: a malformed id
names no stored object either.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Path, Request

import sessions
from sessions import InvalidInput, NotFound

from .services import Services
from .studio import Studio


def get_studio(request: Request) -> Studio:
    """The running studio (created in the app's lifespan)."""
    return request.app.state.studio


StudioDep = Annotated[Studio, Depends(get_studio)]


def get_services(st: StudioDep) -> Services:
    """What the routes and the scene may do with the studio."""
    return st.services


ServicesDep = Annotated[Services, Depends(get_services)]


def _known(lookup, *args):
    try:
        return lookup(*args)
    except InvalidInput as exc:  # a malformed id: nothing by that name exists
        raise NotFound(f"no {exc.field.removesuffix('_id')} {args[-1]!r}") from None


def get_session(
    st: StudioDep, sid: Annotated[str, Path(description="session id")]
) -> sessions.SessionInfo:
    """The session named in the path (404 when there is none)."""
    return _known(st.store.get_session, sid)


SessionDep = Annotated[sessions.SessionInfo, Depends(get_session)]


def get_demonstration(
    st: StudioDep, session: SessionDep, did: Annotated[str, Path(description="demonstration id")]
) -> sessions.DemoInfo:
    """The demonstration named in the path (404 when there is none)."""
    return _known(st.store.get_demonstration, session.id, did)


DemoDep = Annotated[sessions.DemoInfo, Depends(get_demonstration)]


def get_model(
    st: StudioDep, session: SessionDep, mid: Annotated[str, Path(description="model id")]
) -> sessions.ModelInfo:
    """The model named in the path (404 when there is none)."""
    return _known(st.store.get_model, session.id, mid)


ModelDep = Annotated[sessions.ModelInfo, Depends(get_model)]


def get_job(st: StudioDep, jid: Annotated[str, Path(description="job id")]) -> sessions.JobInfo:
    """The job named in the path (404 when there is none)."""
    return _known(st.store.get_job, jid)


JobDep = Annotated[sessions.JobInfo, Depends(get_job)]
