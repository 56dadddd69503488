"""``/api/sessions/{sid}/demonstrations``: list, read, upload, relabel, delete, trim.

A delete moves the demonstration to the trash (``…/demonstrations/trash``), where it
can be restored or purged; a trim stores a new version and trashes the original.
"""

from __future__ import annotations

import hashlib
import json
from typing import Annotated

from fastapi import APIRouter, File, Form, Path, Query, UploadFile
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

import sessions
from sessions import DemoArrays, InvalidInput
from sessions.store import check_id

from .. import schemas as S
from ..deps import DemoDep, ServicesDep, SessionDep, StudioDep
from ..services import robot_fit
from ..services.demonstrations import IDLE_SPEED
from .common import ERRORS
from .sessions import read_limited, robot_sizes

router = APIRouter(prefix="/api/sessions/{sid}/demonstrations", tags=["demonstrations"])


@router.get("", response_model=list[S.DemoOut], responses=ERRORS)
def list_demonstrations(session: SessionDep, services: ServicesDep) -> list[S.DemoOut]:
    """A session's demonstrations."""
    return [S.DemoOut(**d.to_dict()) for d in services.demonstrations.list(session.id)]


def _range_out(span) -> S.TrimRangeOut:
    return S.TrimRangeOut.model_validate(span, from_attributes=True)


@router.post("/nearest", response_model=list[S.NearDemoOut], responses=ERRORS)
def nearest_demonstrations(
    session: SessionDep, body: S.NearestIn, services: ServicesDep
) -> list[S.NearDemoOut]:
    """The demonstrations whose contexts are nearest a context, nearest first.

    The scene draws a reproduction against these.
    """
    return [
        S.NearDemoOut(demonstration=S.DemoOut(**n.demo.to_dict()), distance=n.distance)
        for n in services.demonstrations.nearest(session.id, body.context, body.k)
    ]


# The trash routes come before "/{did}", which would otherwise take "trash" for an id.
@router.get("/trash", response_model=list[S.TrashedDemoOut], responses=ERRORS)
def list_trash(session: SessionDep, services: ServicesDep) -> list[S.TrashedDemoOut]:
    """The session's trashed demonstrations, most recently trashed first."""
    return [S.TrashedDemoOut(**t.to_dict()) for t in services.demonstrations.trash(session.id)]


@router.post("/trash/{did}/restore", response_model=S.DemoOut, responses=ERRORS)
def restore_demonstration(
    session: SessionDep,
    did: Annotated[str, Path(description="id of the trashed demonstration")],
    services: ServicesDep,
) -> S.DemoOut:
    """Undo a delete (or a trim: the trimmed version goes to the trash in its place)."""
    info = services.demonstrations.restore(session.id, check_id(did, "did"))
    return S.DemoOut(**info.to_dict())


@router.delete("/trash/{did}", status_code=204, responses=ERRORS)
def purge_demonstration(
    session: SessionDep,
    did: Annotated[str, Path(description="id of the trashed demonstration")],
    services: ServicesDep,
) -> Response:
    """Delete a trashed demonstration and its file for good (cannot be undone)."""
    services.demonstrations.purge(session.id, check_id(did, "did"))
    return Response(status_code=204)


@router.get(
    "/{did}",
    responses={
        200: {
            "content": {
                "application/json": {},
                "application/vnd.apache.parquet": {},
                "text/csv": {},
            }
        },
        **ERRORS,
    },
)
def get_demonstration(
    demo: DemoDep,
    st: StudioDep,
    format: Annotated[str, Query(pattern="^(json|parquet|csv|meta)$")] = "json",
) -> Response:
    """One demonstration: ``json`` (metadata and arrays), ``parquet``, ``csv`` or ``meta``."""
    sid, did = demo.session_id, demo.id
    if format == "meta":
        return Response(json.dumps(demo.to_dict()), media_type="application/json")
    if format == "parquet":
        disposition = f'attachment; filename="{did}.parquet"'
        return Response(
            st.store.demonstration_bytes(sid, did),
            media_type="application/vnd.apache.parquet",
            headers={"Content-Disposition": disposition},
        )
    arrays = st.store.load_demonstration(sid, did)
    if format == "csv":
        return Response(arrays.to_csv(), media_type="text/csv")
    body = {**demo.to_dict(), "arrays": arrays.to_json()}
    return Response(json.dumps(body), media_type="application/json")


@router.post("", response_model=S.DemoOut, status_code=201, responses=ERRORS)
def upload_demonstration(session: SessionDep, body: S.DemoIn, st: StudioDep) -> S.DemoOut:
    """Store a demonstration given as arrays (JSON)."""
    arrays = DemoArrays.from_json(body.arrays.model_dump())
    robot_fit.check_demonstration(st.robot(session.robot), arrays)
    info = st.store.add_demonstration(
        session.id, arrays, body.context, body.label, source="uploaded"
    )
    st.notify()
    return S.DemoOut(**info.to_dict())


def _store_parquet(st, session, data: bytes, ctx: dict, label: str) -> sessions.DemoInfo:
    # The footer's declared sizes are checked against the file and the robot before
    # any column is decoded (sessions.demofile.check_layout).
    arrays = sessions.read_parquet(data, *robot_sizes(st, session.robot))
    robot_fit.check_demonstration(st.robot(session.robot), arrays)
    info = st.store.add_demonstration(session.id, arrays, ctx, label, source="uploaded")
    st.notify()
    return info


@router.post("/parquet", response_model=S.DemoOut, status_code=201, responses=ERRORS)
async def upload_demonstration_parquet(
    session: SessionDep,
    st: StudioDep,
    file: Annotated[UploadFile, File(description="a demonstration file (documented columns)")],
    context: Annotated[str, Form(description="the context as a JSON object")],
    label: Annotated[str, Form()] = "",
    sha256: Annotated[
        str | None,
        Form(
            pattern="^[0-9a-fA-F]{64}$",
            description="the file's SHA-256 (hex) as the client sent it; checked on arrival",
        ),
    ] = None,
) -> S.DemoOut:
    """Store a demonstration given as a Parquet file.

    With ``sha256``, the bytes as received are hashed and compared before they are
    parsed or stored, so a file damaged on the way is refused (422, field ``sha256``).
    """
    data = await read_limited(file, st.config.max_upload_bytes)
    if sha256 is not None:
        received = await run_in_threadpool(lambda: hashlib.sha256(data).hexdigest())
        if received != sha256.lower():
            raise InvalidInput(
                "sha256", f"the file as received hashes to {received}, not {sha256.lower()}"
            )
    try:
        ctx = json.loads(context)
    except json.JSONDecodeError as exc:
        raise InvalidInput("context", f"not JSON ({exc})") from None
    info = await run_in_threadpool(_store_parquet, st, session, data, ctx, label)
    return S.DemoOut(**info.to_dict())


@router.patch("/{did}", response_model=S.DemoOut, responses=ERRORS)
def relabel_demonstration(demo: DemoDep, body: S.DemoPatch, st: StudioDep) -> S.DemoOut:
    """Change a demonstration's label or context."""
    info = st.store.relabel_demonstration(demo.session_id, demo.id, body.label, body.context)
    st.notify()
    return S.DemoOut(**info.to_dict())


@router.delete("/{did}", status_code=204, responses=ERRORS)
def delete_demonstration(demo: DemoDep, services: ServicesDep) -> Response:
    """Move a demonstration to the trash (its data stays; ``…/trash/{did}/restore`` undoes it)."""
    services.demonstrations.delete(demo.session_id, demo.id)
    return Response(status_code=204)


@router.get("/{did}/trim", response_model=S.TrimRangeOut, responses=ERRORS)
def suggest_trim(
    demo: DemoDep,
    services: ServicesDep,
    speed_threshold: Annotated[
        float, Query(ge=0.0, le=10.0, description="idle below this joint speed (rad/s, m/s)")
    ] = IDLE_SPEED,
) -> S.TrimRangeOut:
    """The automatic idle trim: the range without the still periods at both ends."""
    span = services.demonstrations.suggest_trim(demo.session_id, demo.id, speed_threshold)
    return _range_out(span)


@router.post("/{did}/trim", response_model=S.TrimOut, status_code=201, responses=ERRORS)
def trim_demonstration(demo: DemoDep, body: S.TrimIn, services: ServicesDep) -> S.TrimOut:
    """Keep the samples between ``start`` and ``end`` (s) as a new version.

    The original goes to the trash (restoring it undoes the trim); a fit uses the new
    version. A bad range gets 422 naming ``start`` or ``end`` and stores nothing.
    """
    info, span = services.demonstrations.trim(demo.session_id, demo.id, body.start, body.end)
    return S.TrimOut(
        demonstration=S.DemoOut(**info.to_dict()), replaces=demo.id, range=_range_out(span)
    )
