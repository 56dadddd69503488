"""``/api/sessions/{sid}/demonstrations``: list, read, upload, relabel, delete."""

from __future__ import annotations

import hashlib
import json
from typing import Annotated

from fastapi import APIRouter, File, Form, Query, UploadFile
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

import sessions
from sessions import DemoArrays, InvalidInput

from .. import schemas as S
from ..deps import DemoDep, ServicesDep, SessionDep, StudioDep
from ..services import robot_fit
from .common import ERRORS
from .sessions import read_limited, robot_sizes

router = APIRouter(prefix="/api/sessions/{sid}/demonstrations", tags=["demonstrations"])


@router.get("", response_model=list[S.DemoOut], responses=ERRORS)
def list_demonstrations(session: SessionDep, services: ServicesDep) -> list[S.DemoOut]:
    """A session's demonstrations."""
    return [S.DemoOut(**d.to_dict()) for d in services.demonstrations.list(session.id)]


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
    """Delete a demonstration."""
    services.demonstrations.delete(demo.session_id, demo.id)
    return Response(status_code=204)
