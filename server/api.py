"""REST API under ``/api/``: robots, sessions, demonstrations, recording, jobs, controller."""

from __future__ import annotations

import asyncio
import json
from typing import Annotated

import numpy as np
import pinocchio as pin
from fastapi import APIRouter, File, Form, Query, Request, UploadFile
from fastapi.responses import Response, StreamingResponse

import robots
import sessions
from sessions import DemoArrays, InvalidInput, NotFound, TooLarge

from . import rerun_proxy
from . import schemas as S
from .learn import validate_model_file
from .studio import Studio

router = APIRouter(prefix="/api")
ERRORS = {
    404: {"model": S.ErrorBody},
    409: {"model": S.ErrorBody},
    413: {"model": S.ErrorBody},
    422: {"model": S.ErrorBody},
}


def studio(request: Request) -> Studio:
    """The running studio."""
    return request.app.state.studio


def _session_out(st: Studio, info: sessions.SessionInfo) -> S.SessionOut:
    return S.SessionOut(
        **info.to_dict(),
        n_demonstrations=len(st.store.list_demonstrations(info.id)),
        n_models=len(st.store.list_models(info.id)),
    )


def _pose_out(m: pin.SE3) -> S.TargetOut:
    q = pin.Quaternion(m.rotation)
    return S.TargetOut(position=m.translation.tolist(), wxyz=[q.w, q.x, q.y, q.z])


async def _read_limited(upload: UploadFile, limit: int) -> bytes:
    data = await upload.read(limit + 1)
    if len(data) > limit:
        raise TooLarge("file", f"over the upload limit of {limit} bytes")
    return data


# -- health, robots, studio ------------------------------------------------------------
@router.get("/health", response_model=S.Health, tags=["studio"])
def health(request: Request) -> S.Health:
    """Liveness and control-loop figures."""
    st = studio(request)
    s = st.loop.stats()
    return S.Health(
        status="ok",
        loop_hz=s.measured_hz,
        loop_rate_hz=s.rate_hz,
        missed_deadlines=s.missed_deadlines,
        cycles=s.cycles,
        last_cycle_us=s.last_cycle_us,
        robot=st.robot_name,
        jobs_running=len(st.jobs.running()),
        rerun=bool(st.hub and st.hub.running),
        viser=st.scene is not None,
        diverged=s.diverged,
        fallbacks=s.fallbacks,
        fallen=s.fallen,
    )


@router.get("/robots", response_model=list[str], tags=["robots"])
def list_robots() -> list[str]:
    """Names of the catalog robots."""
    return robots.names()


@router.get("/robots/{name}", response_model=S.RobotOut, responses=ERRORS, tags=["robots"])
def get_robot(name: str, request: Request) -> S.RobotOut:
    """One catalog robot: task frames and joints."""
    r = studio(request).robot(name)
    return S.RobotOut(
        name=r.name,
        frames=list(r.frames),
        actuated_joints=r.actuated_joints,
        floating_base=r.floating_base,
        nq=r.nq,
        nv=r.nv,
    )


@router.get("/studio", response_model=S.StudioOut, tags=["studio"])
def get_studio(request: Request) -> S.StudioOut:
    """What the scene shows, and where the viewers are."""
    st = studio(request)
    active = st.active_session()
    viser_url = None
    if st.viser_server is not None:
        # Loopback binds embed viser directly; other binds go through the token-checked proxy.
        viser_url = (
            "/viser/"
            if st.config.needs_token
            else f"http://127.0.0.1:{st.viser_server.get_port()}/"
        )
    rerun_url = None
    if st.hub is not None and st.hub.running:
        # the same for the rerun viewer and its gRPC-web stream (server.rerun_proxy)
        rerun_url = rerun_proxy.viewer_url(request) if st.config.needs_token else st.hub.viewer_url
    return S.StudioOut(
        active_session=_session_out(st, active) if active else None,
        robot=st.robot_name,
        viser_url=viser_url,
        rerun_url=rerun_url,
        token_required=st.config.needs_token,
        controlled_by=st.controller_client,
    )


@router.put("/studio/session", response_model=S.SessionOut, responses=ERRORS, tags=["studio"])
def set_active_session(body: S.ActiveIn, request: Request) -> S.SessionOut:
    """Show a session in the scene (switches the live robot to the session's robot)."""
    st = studio(request)
    return _session_out(st, st.activate(body.session_id))


# -- sessions --------------------------------------------------------------------------
@router.get("/sessions", response_model=list[S.SessionOut], tags=["sessions"])
def list_sessions(request: Request) -> list[S.SessionOut]:
    """Every session."""
    st = studio(request)
    return [_session_out(st, s) for s in st.store.list_sessions()]


@router.post(
    "/sessions", response_model=S.SessionOut, status_code=201, responses=ERRORS, tags=["sessions"]
)
def create_session(body: S.SessionIn, request: Request) -> S.SessionOut:
    """Create a session for a catalog robot and some of its task frames."""
    st = studio(request)
    if not st.known_robot(body.robot):
        raise InvalidInput("robot", f"unknown robot {body.robot!r}; known: {robots.names()}")
    robot = st.robot(body.robot)
    for f in body.task_frames:
        if f not in robot.frames:
            raise InvalidInput(
                "task_frames", f"{f!r} is not a frame of {body.robot}: {list(robot.frames)}"
            )
    schema = [v.model_dump(exclude_none=True) for v in body.context_schema]
    for v in schema:
        if not v.get("categories"):
            v.pop("categories", None)
    info = st.store.create_session(
        body.name, body.robot, body.task_frames, schema, body.description
    )
    return _session_out(st, info)


@router.get("/sessions/{sid}", response_model=S.SessionOut, responses=ERRORS, tags=["sessions"])
def get_session(sid: str, request: Request) -> S.SessionOut:
    """One session."""
    st = studio(request)
    return _session_out(st, st.store.get_session(sid))


@router.patch("/sessions/{sid}", response_model=S.SessionOut, responses=ERRORS, tags=["sessions"])
def patch_session(sid: str, body: S.SessionPatch, request: Request) -> S.SessionOut:
    """Rename a session or change its description."""
    st = studio(request)
    return _session_out(st, st.store.update_session(sid, body.name, body.description))


@router.delete("/sessions/{sid}", status_code=204, responses=ERRORS, tags=["sessions"])
def delete_session(sid: str, request: Request) -> Response:
    """Delete a session with everything in it."""
    st = studio(request)
    if st.recording is not None and st.recording.session.id == sid:
        raise InvalidInput("session_id", "a recording of this session is running")
    st.store.delete_session(sid)
    st.notify()
    return Response(status_code=204)


@router.get(
    "/sessions/{sid}/export",
    responses={200: {"content": {"application/zip": {}}}, **ERRORS},
    tags=["sessions"],
)
def export_session(sid: str, request: Request) -> Response:
    """The whole session as one archive (``.wbcs``, a checked zip)."""
    st = studio(request)
    data = sessions.export_session(st.store, sid)
    disposition = f'attachment; filename="{sid}.wbcs"'
    return Response(
        data, media_type="application/zip", headers={"Content-Disposition": disposition}
    )


@router.post(
    "/sessions/import",
    response_model=S.SessionOut,
    status_code=201,
    responses=ERRORS,
    tags=["sessions"],
)
async def import_session(
    request: Request,
    file: Annotated[UploadFile, File(description="an archive made by the export")],
    session_id: Annotated[str | None, Form(description="new id (default: the archive's)")] = None,
) -> S.SessionOut:
    """Import a session archive; every check runs before anything is written."""
    st = studio(request)
    data = await _read_limited(file, sessions.Limits().archive)
    info = await asyncio.to_thread(
        sessions.import_session,
        st.store,
        data,
        session_id=session_id,
        known_robots=st.known_robot,
        validate_model=validate_model_file,
    )
    st.notify()
    return _session_out(st, info)


@router.get(
    "/sessions/{sid}/context-schema", response_model=list[dict], responses=ERRORS, tags=["sessions"]
)
def get_context_schema(sid: str, request: Request) -> list[dict]:
    """The session's context variables."""
    return studio(request).store.get_session(sid).context_schema


@router.put(
    "/sessions/{sid}/context-schema", response_model=list[dict], responses=ERRORS, tags=["sessions"]
)
def put_context_schema(sid: str, body: list[S.ContextVariableIn], request: Request) -> list[dict]:
    """Replace the context variables (every stored demonstration must still fit)."""
    st = studio(request)
    schema = [v.model_dump(exclude_none=True) for v in body]
    for v in schema:
        if not v.get("categories"):
            v.pop("categories", None)
    info = st.store.update_session(sid, context_schema=schema)
    st.notify()
    return info.context_schema


# -- demonstrations --------------------------------------------------------------------
@router.get(
    "/sessions/{sid}/demonstrations",
    response_model=list[S.DemoOut],
    responses=ERRORS,
    tags=["demonstrations"],
)
def list_demonstrations(sid: str, request: Request) -> list[S.DemoOut]:
    """A session's demonstrations."""
    return [S.DemoOut(**d.to_dict()) for d in studio(request).store.list_demonstrations(sid)]


@router.get(
    "/sessions/{sid}/demonstrations/{did}",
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
    tags=["demonstrations"],
)
def get_demonstration(
    sid: str,
    did: str,
    request: Request,
    format: Annotated[str, Query(pattern="^(json|parquet|csv|meta)$")] = "json",
) -> Response:
    """One demonstration: ``json`` (metadata and arrays), ``parquet``, ``csv`` or ``meta``."""
    st = studio(request)
    info = st.store.get_demonstration(sid, did)
    if format == "meta":
        return Response(json.dumps(info.to_dict()), media_type="application/json")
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
    body = {**info.to_dict(), "arrays": arrays.to_json()}
    return Response(json.dumps(body), media_type="application/json")


@router.post(
    "/sessions/{sid}/demonstrations",
    response_model=S.DemoOut,
    status_code=201,
    responses=ERRORS,
    tags=["demonstrations"],
)
def upload_demonstration(sid: str, body: S.DemoIn, request: Request) -> S.DemoOut:
    """Store a demonstration given as arrays (JSON)."""
    st = studio(request)
    arrays = DemoArrays.from_json(body.arrays.model_dump())
    info = st.store.add_demonstration(sid, arrays, body.context, body.label, source="uploaded")
    st.notify()
    return S.DemoOut(**info.to_dict())


@router.post(
    "/sessions/{sid}/demonstrations/parquet",
    response_model=S.DemoOut,
    status_code=201,
    responses=ERRORS,
    tags=["demonstrations"],
)
async def upload_demonstration_parquet(
    sid: str,
    request: Request,
    file: Annotated[UploadFile, File(description="a demonstration file (documented columns)")],
    context: Annotated[str, Form(description="the context as a JSON object")],
    label: Annotated[str, Form()] = "",
) -> S.DemoOut:
    """Store a demonstration given as a Parquet file."""
    st = studio(request)
    data = await _read_limited(file, st.config.max_upload_bytes)
    try:
        ctx = json.loads(context)
    except json.JSONDecodeError as exc:
        raise InvalidInput("context", f"not JSON ({exc})") from None
    arrays = sessions.read_parquet(data)
    info = st.store.add_demonstration(sid, arrays, ctx, label, source="uploaded")
    st.notify()
    return S.DemoOut(**info.to_dict())


@router.patch(
    "/sessions/{sid}/demonstrations/{did}",
    response_model=S.DemoOut,
    responses=ERRORS,
    tags=["demonstrations"],
)
def relabel_demonstration(sid: str, did: str, body: S.DemoPatch, request: Request) -> S.DemoOut:
    """Change a demonstration's label or context."""
    st = studio(request)
    info = st.store.relabel_demonstration(sid, did, body.label, body.context)
    st.notify()
    return S.DemoOut(**info.to_dict())


@router.delete(
    "/sessions/{sid}/demonstrations/{did}",
    status_code=204,
    responses=ERRORS,
    tags=["demonstrations"],
)
def delete_demonstration(sid: str, did: str, request: Request) -> Response:
    """Delete a demonstration."""
    st = studio(request)
    st.store.delete_demonstration(sid, did)
    st.notify()
    return Response(status_code=204)


# -- recording -------------------------------------------------------------------------
def _recording_out(st: Studio) -> S.RecordingOut:
    rec = st.recording
    if rec is None:
        return S.RecordingOut(recording=False)
    return S.RecordingOut(
        recording=True,
        session_id=rec.session.id,
        context=rec.context,
        label=rec.label,
        n_samples=rec.n_samples,
        duration=rec.duration,
    )


@router.get("/recording", response_model=S.RecordingOut, tags=["recording"])
def get_recording(request: Request) -> S.RecordingOut:
    """Whether a recording runs, its context and sample count."""
    return _recording_out(studio(request))


@router.post(
    "/recording/start", response_model=S.RecordingOut, responses=ERRORS, tags=["recording"]
)
def start_recording(body: S.RecordingStart, request: Request) -> S.RecordingOut:
    """Start recording the live robot for a session, with a context."""
    st = studio(request)
    st.start_recording(body.session_id, body.context, body.label)
    return _recording_out(st)


@router.put(
    "/recording/context", response_model=S.RecordingOut, responses=ERRORS, tags=["recording"]
)
def set_recording_context(body: S.RecordingContext, request: Request) -> S.RecordingOut:
    """Change the context of the running recording."""
    st = studio(request)
    st.set_recording_context(body.context)
    return _recording_out(st)


@router.post("/recording/stop", response_model=S.DemoOut, responses=ERRORS, tags=["recording"])
def stop_recording(request: Request, body: S.RecordingStop | None = None) -> S.DemoOut:
    """Stop recording and store the demonstration."""
    st = studio(request)
    info = st.stop_recording(None if body is None else body.label)
    return S.DemoOut(**info.to_dict())


# -- models and reproduction ----------------------------------------------------------
@router.post(
    "/sessions/{sid}/models/fit",
    response_model=S.JobOut,
    status_code=202,
    responses=ERRORS,
    tags=["models"],
)
def fit_model(sid: str, body: S.FitIn, request: Request) -> S.JobOut:
    """Start a fit job (grid search by leave-one-context-out CV when ``grid`` is given)."""
    st = studio(request)
    params = body.model_dump(exclude_none=True)
    job = st.jobs.submit("fit", params, sid)
    st.notify()
    return S.JobOut(**job.to_dict())


@router.get(
    "/sessions/{sid}/models", response_model=list[S.ModelOut], responses=ERRORS, tags=["models"]
)
def list_models(sid: str, request: Request) -> list[S.ModelOut]:
    """A session's fitted models."""
    return [S.ModelOut(**m.to_dict()) for m in studio(request).store.list_models(sid)]


@router.get(
    "/sessions/{sid}/models/{mid}", response_model=S.ModelOut, responses=ERRORS, tags=["models"]
)
def get_model(sid: str, mid: str, request: Request) -> S.ModelOut:
    """One model's metadata (hyper-parameters, scores)."""
    return S.ModelOut(**studio(request).store.get_model(sid, mid).to_dict())


@router.get(
    "/sessions/{sid}/models/{mid}/file",
    responses={200: {"content": {"application/octet-stream": {}}}, **ERRORS},
    tags=["models"],
)
def get_model_file(sid: str, mid: str, request: Request) -> Response:
    """The model file (npz: arrays and JSON, loadable with ``learning.persistence``)."""
    data = studio(request).store.model_bytes(sid, mid)
    disposition = f'attachment; filename="{mid}.npz"'
    return Response(
        data, media_type="application/octet-stream", headers={"Content-Disposition": disposition}
    )


@router.post(
    "/sessions/{sid}/reproduce", response_model=S.ReproductionOut, responses=ERRORS, tags=["models"]
)
def reproduce(sid: str, body: S.ReproduceIn, request: Request) -> S.ReproductionOut:
    """Predict the constraints and priorities for a context; optionally run them."""
    st = studio(request)
    result = st.reproduce(
        sid, body.model_id, body.context, execute=body.execute, from_robot=body.from_robot
    )
    return S.ReproductionOut(**result)


@router.post(
    "/sessions/{sid}/optimize",
    response_model=S.JobOut,
    status_code=202,
    responses=ERRORS,
    tags=["models"],
)
def optimize(sid: str, body: S.OptimizeIn, request: Request) -> S.JobOut:
    """Start an *Optimize priorities* job (CMA-ES, costs f1–f4 of 5.13–5.16)."""
    st = studio(request)
    params = body.model_dump(exclude_none=True)
    if st.config.ray_address:
        params["ray_address"] = st.config.ray_address
    job = st.jobs.submit("optimize", params, sid)
    st.notify()
    return S.JobOut(**job.to_dict())


@router.get(
    "/sessions/{sid}/optimizations", response_model=list[dict], responses=ERRORS, tags=["models"]
)
def list_optimizations(sid: str, request: Request) -> list[dict]:
    """A session's finished optimization runs (configuration, history, profiles)."""
    return [r.to_dict() for r in studio(request).store.list_optimization_runs(sid)]


# -- jobs ------------------------------------------------------------------------------
@router.get("/jobs", response_model=list[S.JobOut], tags=["jobs"])
def list_jobs(request: Request, session_id: str | None = None) -> list[S.JobOut]:
    """Jobs, newest first (of one session when ``session_id`` is given)."""
    return [S.JobOut(**j.to_dict()) for j in studio(request).store.list_jobs(session_id)]


@router.post("/jobs", response_model=S.JobOut, status_code=202, responses=ERRORS, tags=["jobs"])
def submit_job(body: S.JobIn, request: Request) -> S.JobOut:
    """Queue a job of any registered kind (``fit``, ``optimize``, ``experiment``)."""
    st = studio(request)
    params = dict(body.params)
    if body.kind == "experiment" and st.config.ray_address and "ray_address" not in params:
        params["ray_address"] = st.config.ray_address  # `serve --ray-address` is the default
    job = st.jobs.submit(body.kind, params, body.session_id)
    st.notify()
    return S.JobOut(**job.to_dict())


@router.get("/jobs/{jid}", response_model=S.JobOut, responses=ERRORS, tags=["jobs"])
def get_job(jid: str, request: Request) -> S.JobOut:
    """One job."""
    return S.JobOut(**studio(request).store.get_job(jid).to_dict())


@router.get(
    "/jobs/{jid}/recording",
    responses={200: {"content": {"application/octet-stream": {}}}, **ERRORS},
    tags=["jobs"],
)
def get_job_recording(jid: str, request: Request) -> Response:
    """The job's rerun recording (``.rrd``; open it with ``rerun <file>``)."""
    st = studio(request)
    path = st.store.job_recording_path(st.store.get_job(jid))
    if not path.is_file():
        raise NotFound(f"job {jid} has no recording")
    disposition = f'attachment; filename="{jid}.rrd"'
    return Response(
        path.read_bytes(),
        media_type="application/octet-stream",
        headers={"Content-Disposition": disposition},
    )


@router.post("/jobs/{jid}/cancel", response_model=S.JobOut, responses=ERRORS, tags=["jobs"])
def cancel_job(jid: str, request: Request) -> S.JobOut:
    """Cancel a job (cooperative, then terminate after a grace period)."""
    return S.JobOut(**studio(request).jobs.cancel(jid).to_dict())


@router.get(
    "/jobs/{jid}/events",
    responses={200: {"content": {"text/event-stream": {}}}, **ERRORS},
    tags=["jobs"],
)
async def job_events(jid: str, request: Request) -> StreamingResponse:
    """Server-sent events: the job as JSON on every change, until it ends."""
    st = studio(request)
    st.store.get_job(jid)

    async def stream():
        last = None
        while True:
            job = st.store.get_job(jid)
            key = (job.state, job.progress, job.message)
            if key != last:
                last = key
                yield f"event: job\ndata: {json.dumps(job.to_dict())}\n\n"
            if job.state in ("succeeded", "failed", "cancelled"):
                yield "event: end\ndata: {}\n\n"
                return
            if await request.is_disconnected():
                return
            await asyncio.sleep(0.1)

    return StreamingResponse(
        stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"}
    )


# -- controller ------------------------------------------------------------------------
@router.get("/controller", response_model=S.ControllerOut, tags=["controller"])
def get_controller(request: Request) -> S.ControllerOut:
    """State of the live robot: joints, end-effector targets and poses, loop figures."""
    st = studio(request)
    loop = st.loop
    t, q, v = loop.state()
    poses = loop.poses()
    s = loop.stats()
    return S.ControllerOut(
        robot=st.robot_name,
        time=t,
        q=q.tolist(),
        qd=v.tolist(),
        driven_frames=loop.frames,
        targets={f: _pose_out(m) for f, m in loop.targets().items()},
        poses={f: _pose_out(m) for f, m in poses.items()},
        playing=loop.playing,
        obstacle=None if loop.obstacle is None else loop.obstacle.tolist(),
        controller=loop.controller_name,
        scene=loop.scene_name,
        solver=loop.solver_name,
        torque_mode=loop.torque_mode,
        task_weights=loop.task_weights(),
        stats={
            "rate_hz": s.rate_hz,
            "measured_hz": s.measured_hz,
            "cycles": s.cycles,
            "missed_deadlines": s.missed_deadlines,
            "last_cycle_us": s.last_cycle_us,
            "diverged": s.diverged,
            "fallbacks": s.fallbacks,
            "fallen": s.fallen,
            "base_height": s.base_height,
        },
    )


@router.get("/controller/scenes", response_model=list[S.ControllerChoiceOut], tags=["controller"])
def list_controller_choices(request: Request) -> list[S.ControllerChoiceOut]:
    """Every live scene with every solver, and whether it fits the live robot (why not)."""
    return [S.ControllerChoiceOut(**c) for c in studio(request).controller_choices()]


@router.put(
    "/controller/scene", response_model=S.ControllerOut, responses=ERRORS, tags=["controller"]
)
def put_controller_scene(body: S.ControllerChoiceIn, request: Request) -> S.ControllerOut:
    """Switch the live scene and/or solver between two control cycles.

    Targets and task settings carry over; torque-level scenes drive the simulation in
    torque mode. A combination that does not fit the robot is a 422 with the reason.
    """
    studio(request).set_controller(body.scene, body.solver)
    return get_controller(request)


@router.put(
    "/controller/targets/{frame}", response_model=S.TargetOut, responses=ERRORS, tags=["controller"]
)
def put_target(frame: str, body: S.TargetIn, request: Request) -> S.TargetOut:
    """Move an end-effector target; the robot follows."""
    st = studio(request)
    st.set_target(frame, body.position, body.wxyz)
    return _pose_out(st.loop.targets()[frame])


@router.put(
    "/controller/obstacle", response_model=S.ControllerOut, responses=ERRORS, tags=["controller"]
)
def put_obstacle(body: S.ObstacleIn, request: Request) -> S.ControllerOut:
    """Place the spherical obstacle; the hands keep away from it (potential fields, 5.1–5.3)."""
    st = studio(request)
    try:
        st.loop.set_obstacle(np.asarray(body.position, dtype=float))
    except ValueError as exc:
        raise InvalidInput("position", str(exc).partition(": ")[2]) from None
    if st.scene is not None:
        st.scene.obstacle_moved()
    return get_controller(request)


@router.delete("/controller/obstacle", response_model=S.ControllerOut, tags=["controller"])
def delete_obstacle(request: Request) -> S.ControllerOut:
    """Remove the obstacle."""
    st = studio(request)
    st.loop.set_obstacle(None)
    if st.scene is not None:
        st.scene.obstacle_moved()
    return get_controller(request)


@router.get("/controller/tasks", response_model=list[dict], tags=["controller"])
def list_tasks(request: Request) -> list[dict]:
    """The live scene's tasks: type, frames or joints, weights, priority, activation."""
    return studio(request).loop.describe_tasks()


@router.patch(
    "/controller/tasks/{name}", response_model=dict, responses=ERRORS, tags=["controller"]
)
def patch_task(name: str, body: S.TaskPatch, request: Request) -> dict:
    """Change a task's weights or activation while the robot runs."""
    try:
        return studio(request).loop.set_task(name, body.weights, body.activation)
    except KeyError as exc:
        raise NotFound(str(exc.args[0])) from None
    except ValueError as exc:
        field, _, reason = str(exc).partition(": ")
        raise InvalidInput(field, reason) from None


@router.post("/controller/reset", response_model=S.ControllerOut, tags=["controller"])
def reset_controller(request: Request) -> S.ControllerOut:
    """Put the robot back to its default posture."""
    st = studio(request)
    st.loop.reset()
    if st.scene is not None:
        st.scene.targets_reset()
    return get_controller(request)
