"""Which model to trust: leave-one-context-out scores, model cards, comparison (thesis 7.2).

Every fitted model is scored the way section 4.5.2 selects hyper-parameters: each
fold holds out all demonstrations of one context, fits a clone of the model on the
others and measures the reproduction error of the held-out context (the model
started at the mean start pose of its demonstrations, compared with their mean).
The error is the mean absolute error of the position variables (m) and, reported
beside it, of the rotation variables (rad), per context and per frame pair.

A score means little without something to compare it with. Two models simpler than
any learned one are scored on the same folds:

- :class:`NearestDemonstration`: the mean trajectory of the nearest demonstrated
  context (z-scored κ), shifted to the start pose and blended back to it;
- :class:`ContextMean`: the mean of all training demonstrations, ignoring the context.

A model whose held-out score is worse than one of them is flagged. Fixed priorities
(:class:`~learning.models.baselines.FixedPriorities`) reproduce exactly the
constraints of their base model, so their reproduction error equals the base's:
they differ in execution only, which the ``prioritization`` experiment measures.
"""

from __future__ import annotations

import abc
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .models.base import ConstraintModel, Reproduction, path_reproduction, pose_quantities
from .preprocessing import TrajectorySet
from .selection import reproduction_abs_error

__all__ = [
    "BASELINES",
    "Comparison",
    "ContextMean",
    "ContextScore",
    "ModelCard",
    "NearestDemonstration",
    "compare",
    "evaluate",
    "loco_errors",
]


class _TemplateModel(ConstraintModel):
    """Shared parts of the template baselines: per-context mean trajectories."""

    def __init__(self):
        pass  # no hyper-parameters: get_params() is empty and clone() a fresh instance

    def fit_set(self, data: TrajectorySet) -> _TemplateModel:
        """Store the mean trajectory of every demonstrated context; return self."""
        groups = data.context_groups()
        self.contexts_ = np.array([data.kappa[g[0]] for g in groups]).reshape(len(groups), -1)
        self.means_ = np.array([data.x[g].mean(axis=0) for g in groups])
        self.variances_ = np.array([data.x[g].var(axis=0) for g in groups])
        self.t_ = data.t.copy()
        self.context_dim_ = data.kappa.shape[1]
        self.n_dims_ = data.x.shape[2]
        scale = self.contexts_.std(axis=0) if len(groups) > 1 else np.ones(self.context_dim_)
        self.kappa_scale_ = np.where(scale > 1e-12, scale, 1.0)
        return self

    @abc.abstractmethod
    def _template(self, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the template trajectory (S, M) and its variance for encoded ``kappa``."""

    def reproduce(self, context=None, x0=None) -> Reproduction:
        """Return the template for the context, shifted to start at ``x0`` (if given).

        The offset ``x0 − template(0)`` fades out linearly over the motion, so the
        reproduction starts where asked and ends at the template's goal.
        """
        self._check_fitted()
        kappa = self.encode_context(context)
        x, var = self._template(kappa)
        x = x.copy()
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float).reshape(-1)
            if x0.shape != (self.n_dims_,) or not np.all(np.isfinite(x0)):
                raise ValueError(f"x0: expected {self.n_dims_} finite values, got {x0.shape}")
            x += (1.0 - self.t_)[:, None] * (x0 - x[0])
        return path_reproduction(self.t_.copy(), x, var)


class NearestDemonstration(_TemplateModel):
    """The mean demonstration of the nearest demonstrated context (z-scored κ distance)."""

    kind = "nearest_demonstration"

    def _template(self, kappa):
        d2 = np.sum(((self.contexts_ - kappa) / self.kappa_scale_) ** 2, axis=1)
        i = int(np.argmin(d2))
        return self.means_[i], self.variances_[i]


class ContextMean(_TemplateModel):
    """The mean of all training demonstrations, whatever the context."""

    kind = "context_mean"

    def _template(self, kappa):
        return self.means_.mean(axis=0), self.variances_.mean(axis=0)


#: the simpler models every learned model is compared with
BASELINES: dict[str, type[ConstraintModel]] = {
    "nearest_demonstration": NearestDemonstration,
    "context_mean": ContextMean,
}


def _pairs(names: Sequence[str]) -> list[str]:
    out: list[str] = []
    for n in names:
        pair = n.split("/")[0]
        if pair not in out:
            out.append(pair)
    return out


def _position_mask(names: Sequence[str], m: int) -> np.ndarray:
    q = pose_quantities(m)
    if q is not None:
        return q == 0
    return np.ones(m, dtype=bool)


@dataclass
class ContextScore:
    """Held-out reproduction error of one context (one fold).

    Attributes:
        label: label of the context's first demonstration (or ``context i``).
        context: the context values.
        n_demonstrations: demonstrations held out.
        position_mae: mean absolute position error (m).
        rotation_mae: mean absolute rotation error (rad); ``None`` without rotations.
        pairs: position MAE (m) per frame pair ``root-tip``.
    """

    label: str
    context: dict[str, Any]
    n_demonstrations: int
    position_mae: float
    rotation_mae: float | None
    pairs: dict[str, float]


def loco_errors(
    model: ConstraintModel, data: TrajectorySet, groups: Sequence[np.ndarray] | None = None
) -> list[ContextScore]:
    """Return the leave-one-context-out score of every context (fold).

    Args:
        model: a model (fitted or not: only its hyper-parameters are used).
        data: preprocessed demonstrations of at least two contexts.
        groups: held-out demonstration indices per fold (default: one per context).

    Raises:
        ValueError: fewer than two contexts.
    """
    groups = data.context_groups() if groups is None else [np.asarray(g) for g in groups]
    if len(groups) < 2:
        raise ValueError(f"data: leave-one-context-out needs >= 2 contexts, got {len(groups)}")
    m = data.x.shape[2]
    pos = _position_mask(data.names, m)
    pairs = _pairs(data.names) if len(data.names) == m else []
    out = []
    for i, g in enumerate(groups):
        train = np.setdiff1d(np.arange(data.n_demos), g)
        fold = model.clone()
        fold.schema_, fold.names_ = getattr(model, "schema_", None), list(data.names)
        fold.fit_set(data.subset(train))
        err = reproduction_abs_error(fold, data.subset(g))
        per_pair = {}
        for b, pair in enumerate(pairs):
            cols = np.zeros(m, dtype=bool)
            cols[6 * b : 6 * b + 6] = True
            per_pair[pair] = float(err[:, cols & pos].mean())
        rot = ~pos
        out.append(
            ContextScore(
                label=(data.labels[g[0]] if data.labels and data.labels[g[0]] else f"context {i}"),
                context=dict(data.contexts[g[0]]) if data.contexts else {},
                n_demonstrations=len(g),
                position_mae=float(err[:, pos].mean()),
                rotation_mae=float(err[:, rot].mean()) if rot.any() else None,
                pairs=per_pair,
            )
        )
    return out


def _mean(scores: Sequence[ContextScore]) -> float:
    return float(np.mean([s.position_mae for s in scores]))


@dataclass
class ModelCard:
    """What a fitted model is, what it was fitted on, and how well it generalizes.

    Attributes:
        kind: model kind (``gmr``, ``promp``, …).
        hyperparameters: constructor arguments (JSON-compatible ones).
        n_demonstrations: demonstrations fitted on.
        n_contexts: distinct contexts among them.
        n_samples: samples per demonstration after resampling.
        contexts: the distinct context values with their demonstration counts.
        demonstrations: ids of the demonstrations (when known).
        fit_time_s: wall time of the fit on all data (s).
        score: mean held-out position MAE over the folds (m); ``None`` with one context.
        rotation_score: the same for the rotations (rad).
        per_context: the fold scores.
        per_pair: mean held-out position MAE per frame pair (m).
        baselines: the mean held-out position MAE of each baseline (m).
        flags: why the model should not be trusted (empty when none).
        note: why there is no score, if there is none.
    """

    kind: str
    hyperparameters: dict[str, Any]
    n_demonstrations: int
    n_contexts: int
    n_samples: int
    contexts: list[dict[str, Any]]
    demonstrations: list[str] = field(default_factory=list)
    fit_time_s: float = 0.0
    score: float | None = None
    rotation_score: float | None = None
    per_context: list[ContextScore] = field(default_factory=list)
    per_pair: dict[str, float] = field(default_factory=dict)
    baselines: dict[str, float] = field(default_factory=dict)
    flags: list[str] = field(default_factory=list)
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-compatible dictionary."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ModelCard:
        """Inverse of :meth:`to_dict`."""
        d = dict(data)
        d["per_context"] = [ContextScore(**s) for s in d.get("per_context", [])]
        return cls(**d)


def _jsonable(v: Any) -> bool:
    return v is None or isinstance(v, str | bool | int | float)


def evaluate(
    model: ConstraintModel,
    data: TrajectorySet,
    demonstrations: Sequence[str] = (),
    fit_time_s: float | None = None,
    baselines: Mapping[str, type[ConstraintModel]] | None = None,
) -> ModelCard:
    """Return the model card of ``model`` on ``data`` (leave-one-context-out, baselines).

    Args:
        model: the model (its hyper-parameters are scored; a fitted model is not refitted
            on all data unless ``fit_time_s`` is None, which times a fit).
        data: the preprocessed demonstrations the model is (to be) fitted on.
        demonstrations: their ids, for the card.
        fit_time_s: the measured fit time (s); ``None``: fit a clone on all data to time it.
        baselines: simpler models to compare with (default :data:`BASELINES`).
    """
    baselines = BASELINES if baselines is None else baselines
    if fit_time_s is None:
        start = time.perf_counter()
        clone = model.clone()
        clone.schema_, clone.names_ = getattr(model, "schema_", None), list(data.names)
        clone.fit_set(data)
        fit_time_s = time.perf_counter() - start
    groups = data.context_groups()
    contexts = [
        {"context": dict(data.contexts[g[0]]) if data.contexts else {}, "n": len(g)} for g in groups
    ]
    card = ModelCard(
        kind=model.kind,
        hyperparameters={k: v for k, v in model.get_params().items() if _jsonable(v)},
        n_demonstrations=data.n_demos,
        n_contexts=len(groups),
        n_samples=len(data.t),
        contexts=contexts,
        demonstrations=list(demonstrations),
        fit_time_s=float(fit_time_s),
    )
    if len(groups) < 2:
        card.note = "one demonstrated context: no leave-one-context-out score"
        return card
    card.per_context = loco_errors(model, data, groups)
    card.score = _mean(card.per_context)
    rots = [s.rotation_mae for s in card.per_context if s.rotation_mae is not None]
    card.rotation_score = float(np.mean(rots)) if rots else None
    for pair in card.per_context[0].pairs:
        card.per_pair[pair] = float(np.mean([s.pairs[pair] for s in card.per_context]))
    for name, cls in baselines.items():
        base = cls()
        base.schema_ = getattr(model, "schema_", None)
        card.baselines[name] = _mean(loco_errors(base, data, groups))
        if card.score > card.baselines[name]:
            card.flags.append(
                f"held-out error {100 * card.score:.2f} cm is worse than the {name} "
                f"baseline's {100 * card.baselines[name]:.2f} cm"
            )
    return card


@dataclass
class Comparison:
    """The models of a session ranked by held-out score.

    Attributes:
        ranking: model ids, best (lowest score) first; unscored models last.
        scores: held-out position MAE per model id (m), ``None`` if unscored.
        recommended: the best model that carries no flag, else the best scored one;
            ``None`` when no model has a score.
        flags: the flags of each model.
        reason: one sentence on the recommendation.
    """

    ranking: list[str]
    scores: dict[str, float | None]
    recommended: str | None
    flags: dict[str, list[str]]
    reason: str


def compare(cards: Mapping[str, ModelCard]) -> Comparison:
    """Rank model cards by held-out score and recommend one.

    Scores are comparable only when the cards were scored on the same demonstrations;
    the recommendation names the best unflagged model, so a model worse than a
    baseline is never recommended while a better one exists.
    """
    scored = sorted((c.score, mid) for mid, c in cards.items() if c.score is not None)
    unscored = [mid for mid, c in cards.items() if c.score is None]
    ranking = [mid for _, mid in scored] + unscored
    flags = {mid: list(c.flags) for mid, c in cards.items()}
    clean = [mid for _, mid in scored if not flags[mid]]
    if clean:
        best = clean[0]
        reason = f"lowest held-out error ({100 * cards[best].score:.2f} cm) among unflagged models"
    elif scored:
        best = scored[0][1]
        reason = "every scored model is worse than a baseline; this one is the least bad"
    else:
        best, reason = None, "no model has a leave-one-context-out score (one context only)"
    return Comparison(
        ranking=ranking,
        scores={mid: c.score for mid, c in cards.items()},
        recommended=best,
        flags=flags,
        reason=reason,
    )
