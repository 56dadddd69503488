"""Experiment ``learning-curves``: MAE vs number of training samples (fig. 4.8).

Rotate Object, contexts R11…R15 and R21…R25, leave-one-context-out: for each
held-out context the models are trained on the others with ``d`` demonstrations
per context and reproduce the held-out one. GMR (Algorithm 1, started at the
mean start pose) is compared with the time-indexed scikit-learn regressors GBR,
RFR, DTR, GPR, SVR and MLP (fig. 4.8b). The number of training samples is
``d · S_fit · (contexts − 1)`` with the demonstrations thinned to ``S_fit`` = 50
samples for fitting.

Hyper-parameters are tuned as in the thesis ("grid search and leave-one-out
cross validation"), nested so that the held-out context never takes part: inside
each outer fold and at each size, every model (GMR and each regressor) picks its
parameters from a grid of the same number of candidates (``GRIDS``) by
leave-one-context-out on the training contexts only
(:func:`learning.selection.grid_search`), and the winner is refitted on all
training contexts. To keep the run within minutes on two cores the inner search
holds out ``INNER_FOLDS`` of the nine training contexts (spread over them), not
each of them. The selected parameters of every cell are written to
``selected_params.json``.

GMR starts from ``common.REPRODUCTION`` (K = 10 upper bound, the Dirichlet process
leaves out what the data do not support) and searches the covariance
regularization, the setting that decided the small sizes (one held-out width, one
demonstration per context: 2.3 / 1.2 / 1.1 cm at reg_covar 0.1 / 0.2 / 0.4).

Full run (5 outer folds, 8 min on two shared cores), MAE in cm at 450 / 900 / 2250
/ 4500 samples: GMR 1.15 / 0.82 / 0.55 / 0.45, GBR 1.06 / 0.90 / 0.76 / 0.76, MLP
1.00 / 0.98 / 0.65 / 0.67, SVR 1.83 / 0.97 / 1.25 / 1.17, RFR, DTR 1.3-1.6, GPR
2.84 / 2.26 / 1.14 / 0.83. GMR is best from 900 samples on; at the smallest size
MLP and GBR are below it, so the thesis's finding (check
``gmr_best_at_smallest_size``) is not reproduced. The searches pick reg_covar 0.4
at one demonstration per context and 0.1 at ten.
"""

from __future__ import annotations

import json
import multiprocessing
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from ..models.baselines import REGRESSORS, RegressorPolicy
from ..preprocessing import TrajectorySet
from ..selection import grid_search
from .common import (
    REPRODUCTION,
    figure,
    gmr_model,
    load_set,
    mae,
    metric,
    position_columns,
    save,
    single_threaded,
    thin,
)

CONTEXTS = ("R11", "R12", "R13", "R14", "R15", "R21", "R22", "R23", "R24", "R25")
#: held-out contexts (half of them: interior and edge widths, both directions)
FOLDS = ("R11", "R13", "R15", "R22", "R24")
QUICK_FOLDS = ("R13", "R23")
#: candidates of each model's inner search, the same number for every model; the
#: first two are the quick mode's. Regressors: ``RegressorPolicy(params=...)``.
GRIDS: dict[str, list[dict[str, Any]]] = {
    "gmr": [{"reg_covar": 0.2}, {"reg_covar": 0.4}, {"reg_covar": 0.1}],
    "gbr": [{"n_estimators": 30, "max_depth": 3}, {"n_estimators": 60, "max_depth": 2},
            {"n_estimators": 30, "max_depth": 4}],
    "rfr": [{"n_estimators": 40, "n_jobs": 1},
            {"n_estimators": 40, "n_jobs": 1, "min_samples_leaf": 5},
            {"n_estimators": 40, "n_jobs": 1, "max_features": 0.5}],
    "dtr": [{}, {"min_samples_leaf": 5}, {"max_depth": 8}],
    "gpr": [{}, {"alpha": 1e-2}, {"alpha": 1e-4}],
    "svr": [{"C": 3.0, "epsilon": 0.01}, {"C": 10.0, "epsilon": 0.01},
            {"C": 1.0, "epsilon": 0.05}],
    "mlp": [{"hidden_layer_sizes": (64, 64), "max_iter": 300},
            {"hidden_layer_sizes": (64, 64), "max_iter": 300, "alpha": 1e-2},
            {"hidden_layer_sizes": (32, 32), "max_iter": 300}],
}
#: training contexts held out by the inner search (full run, quick mode)
INNER_FOLDS = (2, 1)


def _search_space(name: str, n_candidates: int):
    """Return the unfitted model and the ``grid_search`` grid of ``name``."""
    cands = GRIDS[name][:n_candidates]
    if name == "gmr":
        model = gmr_model(**REPRODUCTION, n_components=10)
        return model, {k: [c[k] for c in cands] for k in cands[0]}
    return RegressorPolicy(name, cands[0], max_train=3000), {"params": cands}


def _cell(train: TrajectorySet, kappa: np.ndarray, ref: np.ndarray, cols: np.ndarray,
          n_candidates: int, inner_folds: int) -> dict[str, tuple[float, dict]]:
    """Tune, refit and score every model on one (size, held-out context) cell."""
    out = {}
    for name in ("gmr", *REGRESSORS):
        model, grid = _search_space(name, n_candidates)
        res = grid_search(model, grid, train, columns=cols, max_folds=inner_folds)
        rep = res.best_model.reproduce(kappa, x0=ref[0])
        out[name] = (mae(rep.x, ref, cols), res.best_params)
    return out


def _run_cells(cells: Sequence[Mapping[str, Any]], n_jobs: int) -> list[dict]:
    if n_jobs <= 1:
        return [_cell(**c) for c in cells]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=n_jobs, mp_context=ctx) as pool:
        return [f.result() for f in [pool.submit(_cell, **c) for c in cells]]


@single_threaded
def run(out_dir: Path, quick: bool = False, n_jobs: int = 2) -> dict:
    """Write ``learning_curves.png`` and ``selected_params.json``; metrics: MAE per model.

    Args:
        out_dir: output folder.
        quick: fewer sizes, folds, samples and candidates (tests).
        n_jobs: worker processes over the (size, held-out context) cells.
    """
    out_dir = Path(out_dir)
    sizes = (1, 3) if quick else (1, 2, 5, 10)
    folds = QUICK_FOLDS if quick else FOLDS
    n_samples = 25 if quick else 50
    data, index = load_set("rotate_object", CONTEXTS, max(sizes))
    cols = position_columns(data.names)
    models = ["gmr", *REGRESSORS]
    n_candidates = 2 if quick else 3
    inner = INNER_FOLDS[1] if quick else INNER_FOLDS[0]
    cells, keys = [], []
    for si, d in enumerate(sizes):
        for fi, held in enumerate(folds):
            train = np.concatenate([index[c][:d] for c in CONTEXTS if c != held])
            cells.append({
                "train": thin(data.subset(train), n_samples),
                "kappa": data.kappa[index[held][0]],
                "ref": data.x[index[held]].mean(axis=0),
                "cols": cols, "n_candidates": n_candidates, "inner_folds": inner,
            })
            keys.append((si, fi))
    curves = {m: np.zeros((len(sizes), len(folds))) for m in models}
    selected: dict[str, dict[str, Any]] = {}
    for (si, fi), res in zip(keys, _run_cells(cells, n_jobs), strict=True):
        for m, (err, params) in res.items():
            curves[m][si, fi] = err
            selected.setdefault(m, {})[f"{sizes[si]}demos/{folds[fi]}"] = params
    n_train = [d * n_samples * (len(CONTEXTS) - 1) for d in sizes]
    fig, axes = figure(1, 2, (11, 3.6))
    ax = axes[0][0]
    mean_g, std_g = curves["gmr"].mean(1), curves["gmr"].std(1)
    ax.errorbar(n_train, mean_g, yerr=std_g, marker="o", capsize=3, label="GMR")
    ax.set_xlabel("training samples")
    ax.set_ylabel("MAE (m)")
    ax.set_title("(a) GMR, leave-one-context-out")
    ax = axes[0][1]
    for m in models:
        ax.plot(n_train, curves[m].mean(1), marker="o", label=m.upper())
    ax.set_xlabel("training samples")
    ax.set_ylabel("MAE (m)")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax.set_title("(b) GMR vs other regressors")
    save(fig, out_dir, "learning_curves.png")
    (out_dir / "selected_params.json").write_text(json.dumps(selected, indent=1))
    metrics = {}
    for m in models:
        for si in range(len(sizes)):
            metrics[f"mae_{m}_{n_train[si]}_m"] = metric(float(curves[m][si].mean()), "m")
    metrics["mae_m"] = metric(float(curves["gmr"][-1].mean()), "m", "≈0.02 (fig. 4.8a)")
    small = {m: float(curves[m][0].mean()) for m in models}
    others = [small[m] for m in REGRESSORS]
    return {
        "metrics": metrics,
        "checks": {
            "gmr_best_at_smallest_size": bool(small["gmr"] < min(others)),
            "gmr_improves_or_holds_with_data": bool(
                curves["gmr"][-1].mean() <= 1.1 * curves["gmr"][0].mean()),
        },
    }
