"""The teacher's assistant: suggestions, context identification, model cards and comparison.

- ``GET /api/sessions/{sid}/models/{mid}/suggestions``: where to teach next.
- ``GET /api/sessions/{sid}/models/{mid}/card`` and ``GET /api/sessions/{sid}/models-comparison``.
- ``GET /api/sessions/{sid}/demonstrations/{did}/identification``,
  ``POST /api/sessions/{sid}/identification`` (uploaded arrays) and
  ``GET /api/recording/identification`` (the live recording so far).
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field

from learning.evaluation import ModelCard
from learning.identification import Identification
from sessions import DemoArrays, NotFound

from .. import schemas as S
from ..deps import DemoDep, ModelDep, ServicesDep, SessionDep
from .common import ERRORS

router = APIRouter(tags=["assistant"])


# -- response and request models --------------------------------------------------------
class SuggestionOut(BaseModel):
    """A context to demonstrate next."""

    rank: int = Field(description="1 for the most uncertain context")
    context: dict[str, Any]
    variance: float = Field(description="the criterion's variance there (m²)")
    std_cm: float = Field(description="its square root (cm)")
    predictive_variance: float | None = Field(
        description="the model's predicted position variance there (m²); null for 'epistemic'"
    )


class UncertaintyMapOut(BaseModel):
    """The variance on the grid: ``variance[category][i][j]…`` over the real axes."""

    real_axes: dict[str, list[float]]
    categories: list[dict[str, str]]
    variance: list[Any]


class SuggestionsOut(BaseModel):
    """``GET …/models/{mid}/suggestions``."""

    model_id: str
    criterion: str
    suggestions: list[SuggestionOut]
    map: UncertaintyMapOut
    demonstrated: list[dict[str, Any]]


class ContextScoreOut(BaseModel):
    """Held-out reproduction error of one context."""

    label: str
    context: dict[str, Any]
    n_demonstrations: int
    position_mae: float = Field(description="m")
    rotation_mae: float | None = Field(description="rad")
    pairs: dict[str, float] = Field(description="position MAE per frame pair (m)")


class ModelCardOut(BaseModel):
    """A model card (see ``learning.evaluation.ModelCard``)."""

    model_config = ConfigDict(protected_namespaces=())

    model_id: str
    kind: str
    hyperparameters: dict[str, Any]
    n_demonstrations: int
    n_contexts: int
    n_samples: int
    contexts: list[dict[str, Any]]
    demonstrations: list[str]
    fit_time_s: float
    score: float | None = Field(description="mean held-out position MAE (m)")
    rotation_score: float | None
    per_context: list[ContextScoreOut]
    per_pair: dict[str, float]
    baselines: dict[str, float]
    flags: list[str]
    note: str


class ComparisonOut(BaseModel):
    """``GET …/models-comparison``: the models ranked by held-out score."""

    ranking: list[str]
    scores: dict[str, float | None]
    recommended: str | None
    flags: dict[str, list[str]]
    reason: str
    without_card: list[str] = Field(description="models fitted before model cards existed")
    cards: list[ModelCardOut]


class RealEstimateOut(BaseModel):
    """Estimate of a real context variable."""

    mean: float
    std: float


class IdentificationOut(BaseModel):
    """The identified context of a (partial) motion."""

    categorical: dict[str, dict[str, float]]
    real: dict[str, RealEstimateOut]
    context: dict[str, Any]
    novelty: float
    novel: bool
    phase: float
    posterior: dict[str, float]


class LiveIdentificationOut(BaseModel):
    """``GET /api/recording/identification``."""

    session_id: str
    identification: IdentificationOut | None = Field(
        description="None while too few samples are recorded"
    )


class IdentifyIn(S.Strict):
    """``POST …/identification``: a demonstration's arrays and how much of it to use."""

    arrays: S.DemoArraysIn
    fraction: float = Field(1.0, gt=0.0, le=1.0)


def _card_out(model_id: str, card: ModelCard) -> ModelCardOut:
    return ModelCardOut(model_id=model_id, **card.to_dict())


def _ident_out(res: Identification) -> IdentificationOut:
    return IdentificationOut(
        categorical=res.categorical,
        real={k: RealEstimateOut(mean=v.mean, std=v.std) for k, v in res.real.items()},
        context=res.context,
        novelty=res.novelty,
        novel=res.novel,
        phase=res.phase,
        posterior=res.posterior,
    )


Fraction = Annotated[float, Query(gt=0.0, le=1.0, description="part of the motion used")]


# -- routes ---------------------------------------------------------------------------------
@router.get(
    "/api/sessions/{sid}/models/{mid}/suggestions", response_model=SuggestionsOut, responses=ERRORS
)
async def suggestions(
    model: ModelDep,
    services: ServicesDep,
    n: Annotated[int, Query(ge=1, le=50)] = 5,
    criterion: Annotated[str, Query(pattern="^(coverage|epistemic|predictive)$")] = "coverage",
    n_grid: Annotated[int, Query(ge=2, le=51)] = 11,
) -> SuggestionsOut:
    """Where to teach next: the model's uncertainty map and the contexts to demonstrate."""
    umap, demonstrated = await run_in_threadpool(
        services.assistant.uncertainty, model.session_id, model.id, criterion, n_grid
    )
    return SuggestionsOut(
        model_id=model.id,
        criterion=criterion,
        suggestions=[
            SuggestionOut(
                rank=s.rank,
                context=s.context,
                variance=s.variance,
                std_cm=100 * s.variance**0.5,
                predictive_variance=s.predictive_variance,
            )
            for s in umap.suggestions(n, exclude=demonstrated)
        ],
        map=UncertaintyMapOut(
            real_axes=umap.real_axes, categories=umap.categories, variance=umap.variance.tolist()
        ),
        demonstrated=demonstrated,
    )


@router.get("/api/sessions/{sid}/models/{mid}/card", response_model=ModelCardOut, responses=ERRORS)
def model_card(model: ModelDep, services: ServicesDep) -> ModelCardOut:
    """The model card: data, hyper-parameters, held-out score per context and pair, fit time."""
    card = services.assistant.card(model.session_id, model.id)
    if card is None:
        raise NotFound(f"model {model.id} was fitted before model cards; refit it for one")
    return _card_out(model.id, card)


@router.get("/api/sessions/{sid}/models-comparison", response_model=ComparisonOut, responses=ERRORS)
def models_comparison(session: SessionDep, services: ServicesDep) -> ComparisonOut:
    """Rank the session's models by held-out score and recommend one."""
    result, cards = services.assistant.comparison(session.id)
    return ComparisonOut(
        ranking=result.ranking,
        scores=result.scores,
        recommended=result.recommended,
        flags=result.flags,
        reason=result.reason,
        without_card=[k for k, c in cards.items() if c is None],
        cards=[_card_out(k, c) for k, c in cards.items() if c is not None],
    )


@router.get(
    "/api/sessions/{sid}/demonstrations/{did}/identification",
    response_model=IdentificationOut,
    responses=ERRORS,
)
async def identify_demonstration(
    demo: DemoDep, services: ServicesDep, fraction: Fraction = 1.0
) -> IdentificationOut:
    """Which context a stored demonstration shows, from its first ``fraction``."""
    res = await run_in_threadpool(
        services.assistant.identify_demonstration, demo.session_id, demo.id, fraction
    )
    return _ident_out(res)


@router.post(
    "/api/sessions/{sid}/identification", response_model=IdentificationOut, responses=ERRORS
)
async def identify_upload(
    session: SessionDep, body: IdentifyIn, services: ServicesDep
) -> IdentificationOut:
    """Which context an uploaded demonstration shows (nothing is stored)."""
    arrays = DemoArrays.from_json(body.arrays.model_dump())
    res = await run_in_threadpool(
        services.assistant.identify_arrays, session.id, arrays, body.fraction
    )
    return _ident_out(res)


@router.get("/api/recording/identification", response_model=LiveIdentificationOut, responses=ERRORS)
async def identify_live(services: ServicesDep) -> LiveIdentificationOut:
    """Which context the running recording shows so far (404 when none runs)."""
    sid, res = await run_in_threadpool(services.assistant.identify_live)
    return LiveIdentificationOut(
        session_id=sid, identification=None if res is None else _ident_out(res)
    )
