"""Hyper-parameter grid search with leave-one-context-out cross-validation (4.5.2, 4.6.2).

Each fold holds out all demonstrations of one context, fits on the others and
scores the mean absolute error (MAE) between the reproduction for the held-out
context, started at the mean start pose of its demonstrations, and the mean of
those demonstrations. Folds run in worker processes (``spawn`` context, so no
state of the caller leaks into them); a callback reports progress.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sklearn.base import clone
from sklearn.model_selection import LeaveOneGroupOut, ParameterGrid

from .lifetime import worker_pool
from .models.base import ConstraintModel
from .preprocessing import TrajectorySet

Progress = Callable[[int, int, str], None]


def reproduction_abs_error(model: ConstraintModel, held_out: TrajectorySet) -> np.ndarray:
    """Return the absolute error of the reproduction against the mean of ``held_out``.

    The reproduction starts at the mean start pose of the demonstrations of the
    single context ``held_out`` and is resampled to their time grid.

    Returns:
        The error per sample and constraint variable, shape (S, M) (m, rad).
    """
    ref = held_out.x.mean(axis=0)
    rep = model.reproduce(held_out.kappa[0], x0=ref[0])
    x = rep.x
    if len(x) != len(ref):
        grid = np.linspace(0.0, 1.0, len(x))
        x = np.stack([np.interp(held_out.t, grid, x[:, j]) for j in range(x.shape[1])], axis=1)
    return np.abs(x - ref)


def reproduction_mae(
    model: ConstraintModel, held_out: TrajectorySet, columns: Sequence[int] | None = None
) -> float:
    """Return the MAE between the reproduction and the mean of ``held_out`` (one context).

    Args:
        model: fitted model.
        held_out: demonstrations of a single context.
        columns: constraint variables to score (default: all).
    """
    cols = slice(None) if columns is None else np.asarray(columns, dtype=int)
    return float(np.mean(reproduction_abs_error(model, held_out)[:, cols]))


def _fold(
    model: ConstraintModel,
    params: Mapping[str, Any],
    data: TrajectorySet,
    train: np.ndarray,
    test: np.ndarray,
    columns,
) -> float:
    m = clone(model).set_params(**params)
    m.schema_, m.names_ = None, list(data.names)
    m.fit_set(data.subset(train))
    return reproduction_mae(m, data.subset(test), columns)


@dataclass
class SearchResult:
    """Outcome of :func:`grid_search`.

    Attributes:
        best_params: hyper-parameters with the lowest mean fold MAE.
        best_score: that MAE (units of the scored variables).
        candidates: every parameter set with its fold scores, mean and std.
        best_model: the model with ``best_params`` fitted on all demonstrations.
    """

    best_params: dict[str, Any]
    best_score: float
    candidates: list[dict[str, Any]] = field(default_factory=list)
    best_model: ConstraintModel | None = None


def param_grid(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Return all combinations of a grid ``{name: [values]}`` (scikit-learn's ``ParameterGrid``).

    Raises:
        ValueError: a hyper-parameter with no values; the message names it.
    """
    for name, values in grid.items():
        if len(values) == 0:
            raise ValueError(f"grid[{name!r}]: needs at least one value")
    return list(ParameterGrid(dict(grid)))


def context_folds(data: TrajectorySet) -> list[np.ndarray]:
    """Return the held-out indices of leave-one-context-out (``LeaveOneGroupOut``).

    One fold per context, in the order the contexts first appear.
    """
    groups = data.context_groups()
    labels = np.empty(data.n_demos, dtype=int)
    for i, g in enumerate(groups):
        labels[g] = i  # labels in order of appearance: the folds come in that order
    if len(groups) < 2:
        return groups
    return [test for _, test in LeaveOneGroupOut().split(labels, groups=labels)]


def grid_search(
    model: ConstraintModel,
    grid: Mapping[str, Sequence[Any]],
    data: TrajectorySet,
    n_jobs: int = 1,
    progress: Progress | None = None,
    columns: Sequence[int] | None = None,
    refit: bool = True,
    max_folds: int | None = None,
    groups: Sequence[np.ndarray] | None = None,
) -> SearchResult:
    """Select hyper-parameters by leave-one-context-out cross-validation.

    Args:
        model: an (unfitted) model whose hyper-parameters are searched.
        grid: ``{hyper-parameter: [values]}``.
        data: preprocessed demonstrations of at least two contexts.
        n_jobs: worker processes (1: run in this process).
        progress: called as ``progress(done, total, message)`` after every fold.
        columns: constraint variables scored (default: all).
        refit: fit the best parameters on all data.
        max_folds: hold out at most this many contexts, evenly spread over the
            contexts in order of appearance and excluding the first and last (nested
            searches, where every candidate costs one fit per fold); default: all.
        groups: the folds' held-out demonstration indices instead of one per context,
            e.g. one demonstration each to select for unseen start poses in a single
            context (each group should hold demonstrations of one context).

    Raises:
        ValueError: fewer than two contexts, or an unknown hyper-parameter.
    """
    if groups is None:
        groups = context_folds(data)
        if len(groups) < 2:
            raise ValueError(f"data: leave-one-context-out needs >= 2 contexts, got {len(groups)}")
    else:
        groups = [np.asarray(g, dtype=int) for g in groups]
        bad = [g for g in groups if len(g) == 0 or g.min() < 0 or g.max() >= data.n_demos]
        if len(groups) < 2 or bad:
            raise ValueError(
                f"groups: need >= 2 non-empty groups of indices below {data.n_demos}, "
                f"got {len(groups)} ({len(bad)} invalid)"
            )
    if max_folds is not None:
        if max_folds < 1:
            raise ValueError(f"max_folds: must be >= 1, got {max_folds}")
        if max_folds < len(groups):
            pick = np.round(np.linspace(0, len(groups) - 1, max_folds + 2)[1:-1]).astype(int)
            groups = [groups[i] for i in pick]
    combos = param_grid(grid)
    for name in grid:
        if name not in model.get_params():
            raise ValueError(f"grid: {type(model).__name__} has no hyper-parameter {name!r}")
    all_idx = np.arange(data.n_demos)
    tasks = [
        (ci, gi, np.setdiff1d(all_idx, g), g)
        for ci in range(len(combos))
        for gi, g in enumerate(groups)
    ]
    scores = np.full((len(combos), len(groups)), np.nan)
    total = len(tasks)
    done = 0

    def report(ci: int, gi: int) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(
                done,
                total,
                f"params {combos[ci]} fold {gi + 1}/{len(groups)}: MAE {scores[ci, gi]:.4g}",
            )

    if n_jobs <= 1:
        for ci, gi, tr, te in tasks:
            scores[ci, gi] = _fold(model, combos[ci], data, tr, te, columns)
            report(ci, gi)
    else:
        with worker_pool(int(n_jobs)) as pool:  # workers die with this process
            futures = {
                pool.submit(_fold, clone(model), combos[ci], data, tr, te, columns): (ci, gi)
                for ci, gi, tr, te in tasks
            }
            for fut in as_completed(futures):
                ci, gi = futures[fut]
                scores[ci, gi] = fut.result()
                report(ci, gi)
    means = scores.mean(axis=1)
    best = int(np.argmin(means))
    candidates = [
        {
            "params": combos[i],
            "scores": scores[i].tolist(),
            "mean": float(means[i]),
            "std": float(scores[i].std()),
        }
        for i in range(len(combos))
    ]
    result = SearchResult(dict(combos[best]), float(means[best]), candidates)
    if refit:
        m = clone(model).set_params(**combos[best])
        m.schema_, m.names_ = getattr(model, "schema_", None), list(data.names)
        result.best_model = m.fit_set(data)
    return result
