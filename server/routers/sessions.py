"""``/api/sessions``: teaching sessions, their context schema, export and import."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, File, Form, UploadFile
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

import robots
import sessions
from sessions import InvalidInput, TooLarge

from .. import schemas as S
from ..deps import SessionDep, StudioDep
from ..learn import validate_model_file
from ..services import robot_fit
from ..services.controller_spec import validate_archive_spec
from ..studio import Studio
from .common import ERRORS

router = APIRouter(prefix="/api", tags=["sessions"])


def session_out(st: Studio, info: sessions.SessionInfo) -> S.SessionOut:
    """A session with its demonstration and model counts."""
    return S.SessionOut(
        **info.to_dict(),
        n_demonstrations=len(st.store.list_demonstrations(info.id)),
        n_models=len(st.store.list_models(info.id)),
    )


def schema_data(variables: list[S.ContextVariableIn]) -> list[dict]:
    """The stored form of context variables (no empty ``categories``)."""
    schema = [v.model_dump(exclude_none=True) for v in variables]
    for v in schema:
        if not v.get("categories"):
            v.pop("categories", None)
    return schema


async def read_limited(upload: UploadFile, limit: int) -> bytes:
    """The upload's bytes; :class:`TooLarge` (field ``file``) over ``limit`` bytes."""
    data = await upload.read(limit + 1)
    if len(data) > limit:
        raise TooLarge("file", f"over the upload limit of {limit} bytes")
    return data


def robot_sizes(st: Studio, robot: str) -> tuple[int, int]:
    """``(nq, nv)`` of a catalog robot, the sizes every demonstration of it must have."""
    return robot_fit.robot_sizes(st.robot(robot))


@router.get("/sessions", response_model=list[S.SessionOut])
def list_sessions(st: StudioDep) -> list[S.SessionOut]:
    """Every session."""
    return [session_out(st, s) for s in st.store.list_sessions()]


@router.post("/sessions", response_model=S.SessionOut, status_code=201, responses=ERRORS)
def create_session(body: S.SessionIn, st: StudioDep) -> S.SessionOut:
    """Create a session for a catalog robot and some of its task frames."""
    if not st.known_robot(body.robot):
        raise InvalidInput("robot", f"unknown robot {body.robot!r}; known: {robots.names()}")
    robot_fit.check_task_frames(st.robot(body.robot), body.task_frames)
    info = st.store.create_session(
        body.name, body.robot, body.task_frames, schema_data(body.context_schema), body.description
    )
    return session_out(st, info)


@router.get("/sessions/{sid}", response_model=S.SessionOut, responses=ERRORS)
def get_session(session: SessionDep, st: StudioDep) -> S.SessionOut:
    """One session."""
    return session_out(st, session)


@router.patch("/sessions/{sid}", response_model=S.SessionOut, responses=ERRORS)
def patch_session(session: SessionDep, body: S.SessionPatch, st: StudioDep) -> S.SessionOut:
    """Rename a session or change its description."""
    return session_out(st, st.rename_session(session.id, body.name, body.description))


@router.delete("/sessions/{sid}", status_code=204, responses=ERRORS)
def delete_session(session: SessionDep, st: StudioDep) -> Response:
    """Delete a session with everything in it."""
    st.delete_session(session.id)
    return Response(status_code=204)


@router.get(
    "/sessions/{sid}/export",
    responses={200: {"content": {"application/zip": {}}}, **ERRORS},
)
def export_session(session: SessionDep, st: StudioDep) -> Response:
    """The whole session as one archive (``.wbcs``, a checked zip)."""
    data = sessions.export_session(st.store, session.id)
    disposition = f'attachment; filename="{session.id}.wbcs"'
    return Response(
        data, media_type="application/zip", headers={"Content-Disposition": disposition}
    )


@router.post("/sessions/import", response_model=S.SessionOut, status_code=201, responses=ERRORS)
async def import_session(
    st: StudioDep,
    file: Annotated[UploadFile, File(description="an archive made by the export")],
    session_id: Annotated[str | None, Form(description="new id (default: the archive's)")] = None,
) -> S.SessionOut:
    """Import a session archive; every check runs before anything is written."""
    data = await read_limited(file, sessions.Limits().archive)
    info = await run_in_threadpool(
        sessions.import_session,
        st.store,
        data,
        session_id=session_id,
        known_robots=st.known_robot,
        validate_model=validate_model_file,
        validate_controller=validate_archive_spec,
        robot_sizes=lambda robot: robot_sizes(st, robot),
        check_frames=lambda robot, frames: robot_fit.check_task_frames(st.robot(robot), frames),
        check_demonstration=lambda robot, arrays: robot_fit.check_demonstration(
            st.robot(robot), arrays
        ),
    )
    st.notify()
    return await run_in_threadpool(session_out, st, info)


@router.get(
    "/sessions/{sid}/context-schema",
    response_model=list[S.ContextVariableOut],
    responses=ERRORS,
)
def get_context_schema(session: SessionDep) -> list[S.ContextVariableOut]:
    """The session's context variables."""
    return [S.ContextVariableOut(**v) for v in session.context_schema]


@router.put(
    "/sessions/{sid}/context-schema",
    response_model=list[S.ContextVariableOut],
    responses=ERRORS,
)
def put_context_schema(
    session: SessionDep, body: list[S.ContextVariableIn], st: StudioDep
) -> list[S.ContextVariableOut]:
    """Replace the context variables (every stored demonstration must still fit)."""
    info = st.store.update_session(session.id, context_schema=schema_data(body))
    st.notify()
    return [S.ContextVariableOut(**v) for v in info.context_schema]
