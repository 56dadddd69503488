"""``/api/sessions/{sid}/models``, ``reproduce`` and ``optimize``: learning from a session."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response
from pydantic import ValidationError

from sessions import Conflict

from .. import schemas as S
from ..deps import ModelDep, ServicesDep, SessionDep, StudioDep
from ..learn import model_kinds
from .common import ERRORS

router = APIRouter(prefix="/api/sessions/{sid}", tags=["models"])


@router.post("/models/fit", response_model=S.JobOut, status_code=202, responses=ERRORS)
def fit_model(session: SessionDep, body: S.FitIn, services: ServicesDep) -> S.JobOut:
    """Start a fit job (grid search by leave-one-context-out CV when ``grid`` is given)."""
    job = services.fit.submit(session.id, body.model_dump(exclude_none=True))
    return S.JobOut(**job.to_dict())


def model_out(model) -> S.ModelOut:
    """A model with its model card's leave-one-context-out score at the top."""
    card = model.metrics.get("card") or {}
    return S.ModelOut(
        **model.to_dict(),
        loco_mae=card.get("score", model.metrics.get("loco_mae")),
        loco_rotation_mae=card.get("rotation_score"),
        flags=card.get("flags", []),
    )


@router.get("/models", response_model=list[S.ModelOut], responses=ERRORS)
def list_models(session: SessionDep, st: StudioDep) -> list[S.ModelOut]:
    """A session's fitted models (oldest first)."""
    return [model_out(m) for m in st.store.list_models(session.id)]


@router.get("/models/kinds", response_model=list[S.ModelKindOut], responses=ERRORS)
def list_model_kinds(session: SessionDep) -> list[S.ModelKindOut]:
    """The model kinds this session can fit, their hyper-parameters and defaults."""
    n = len(session.task_frames)
    return [S.ModelKindOut(**k) for k in model_kinds(n * (n - 1) // 2)]


def active_out(active) -> S.ActiveModelOut:
    """A session's active model."""
    model = None if active.model is None else model_out(active.model)
    return S.ActiveModelOut(
        model_id=None if model is None else model.id, chosen=active.chosen, model=model
    )


@router.get("/models/active", response_model=S.ActiveModelOut, responses=ERRORS)
def get_active_model(session: SessionDep, services: ServicesDep) -> S.ActiveModelOut:
    """The model Reproduce and Optimize use (page and scene): the picked one, else the newest."""
    return active_out(services.models.active(session.id))


@router.put("/models/active", response_model=S.ActiveModelOut, responses=ERRORS)
def set_active_model(
    session: SessionDep, body: S.ActiveModelIn, services: ServicesDep
) -> S.ActiveModelOut:
    """Pick the model Reproduce and Optimize use; the scene's picker follows."""
    return active_out(services.models.set_active(session.id, body.model_id))


@router.get("/models/{mid}", response_model=S.ModelOut, responses=ERRORS)
def get_model(model: ModelDep) -> S.ModelOut:
    """One model's metadata (hyper-parameters, scores)."""
    return model_out(model)


@router.get(
    "/models/{mid}/file",
    responses={200: {"content": {"application/octet-stream": {}}}, **ERRORS},
)
def get_model_file(model: ModelDep, st: StudioDep) -> Response:
    """The model file (npz: arrays and JSON, loadable with ``learning.persistence``)."""
    data = st.store.model_bytes(model.session_id, model.id)
    disposition = f'attachment; filename="{model.id}.npz"'
    return Response(
        data, media_type="application/octet-stream", headers={"Content-Disposition": disposition}
    )


@router.post("/reproduce", response_model=S.ReproductionOut, responses=ERRORS)
def reproduce(session: SessionDep, body: S.ReproduceIn, services: ServicesDep) -> S.ReproductionOut:
    """Predict the constraints and priorities for a context; optionally run them."""
    result = services.reproduction.reproduce(
        session.id, body.model_id, body.context, execute=body.execute, from_robot=body.from_robot
    )
    return S.ReproductionOut(**result)


@router.post("/optimize", response_model=S.JobOut, status_code=202, responses=ERRORS)
def optimize(session: SessionDep, body: S.OptimizeIn, services: ServicesDep) -> S.JobOut:
    """Start an *Optimize priorities* job (CMA-ES, costs f1–f4 of 5.13–5.16)."""
    job = services.optimize.submit(session.id, body.model_dump(exclude_none=True))
    return S.JobOut(**job.to_dict())


@router.get("/optimizations", response_model=list[S.OptimizationRunOut], responses=ERRORS)
def list_optimizations(session: SessionDep, services: ServicesDep) -> list[S.OptimizationRunOut]:
    """A session's finished optimization runs (configuration, history, profiles)."""
    return [S.OptimizationRunOut(**r.to_dict()) for r in services.optimize.runs(session.id)]


@router.get("/optimizations/{rid}", response_model=S.OptimizationOut, responses=ERRORS)
def get_optimization(session: SessionDep, rid: str, services: ServicesDep) -> S.OptimizationOut:
    """A run's initial and optimized priority functions, its costs and side-by-side metrics."""
    view = services.optimize.view(session.id, rid)
    try:
        return S.OptimizationOut(**view)
    except ValidationError:  # an imported run of another shape
        raise Conflict(f"optimization run {rid}: not a priority optimization") from None


@router.post(
    "/optimizations/{rid}/compare", response_model=S.JobOut, status_code=202, responses=ERRORS
)
def compare_optimization(session: SessionDep, rid: str, services: ServicesDep) -> S.JobOut:
    """Start a job computing a stored run's side-by-side metrics (runs stored without them)."""
    return S.JobOut(**services.optimize.compare(session.id, rid).to_dict())


@router.post("/optimizations/{rid}/apply", response_model=S.ApplyOut, responses=ERRORS)
def apply_optimization(
    session: SessionDep, rid: str, body: S.ApplyIn, services: ServicesDep
) -> S.ApplyOut:
    """Run a run's priorities on the live robot: its task weights follow the profile."""
    return S.ApplyOut(**services.optimize.apply(session.id, rid, body.profile))
