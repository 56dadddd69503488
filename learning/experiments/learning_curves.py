"""Experiment ``learning-curves``: MAE vs number of training samples (fig. 4.8).

Rotate Object, contexts R11…R15 and R21…R25, leave-one-context-out: for each
held-out context the models are trained on the others with ``d`` demonstrations
per context and reproduce the held-out one. GMR (Algorithm 1, started at the
mean start pose) is compared with the time-indexed scikit-learn regressors GBR,
RFR, DTR, GPR, SVR and MLP (fig. 4.8b). The number of training samples is
``d · S_fit · (contexts − 1)`` with the demonstrations thinned to ``S_fit`` = 50
samples for fitting.

GMR has the settings of the other reproduction experiments
(``common.REPRODUCTION``) and the same upper bound K = 10 at every size: the
Dirichlet process leaves out what the data do not support. The former rule
K = 2 + 2d gave four components to one demonstration per context, and one
mixture over all 36 + C dimensions with reg_covar = 1e-3: 5.7 cm at the smallest
size, against 1.0 cm for GBR.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..models.baselines import REGRESSORS, RegressorPolicy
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
#: small settings of the regressors (fig. 4.8b uses scikit-learn's implementations)
PARAMS = {
    "gbr": {"n_estimators": 30, "max_depth": 3},
    "rfr": {"n_estimators": 40, "n_jobs": 1},
    "dtr": {},
    "gpr": {},
    "svr": {"C": 3.0, "epsilon": 0.01},
    "mlp": {"hidden_layer_sizes": (64, 64), "max_iter": 300},
}


@single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Write ``learning_curves.png``; metrics: MAE per model at each size."""
    out_dir = Path(out_dir)
    sizes = (1, 3) if quick else (1, 2, 5, 10)
    folds = QUICK_FOLDS if quick else FOLDS
    n_samples = 25 if quick else 50
    data, index = load_set("rotate_object", CONTEXTS, max(sizes))
    cols = position_columns(data.names)
    models = ["gmr", *REGRESSORS]
    curves = {m: np.zeros((len(sizes), len(folds))) for m in models}
    for si, d in enumerate(sizes):
        for fi, held in enumerate(folds):
            train = np.concatenate([index[c][:d] for c in CONTEXTS if c != held])
            sub = thin(data.subset(train), n_samples)
            ref = data.x[index[held]].mean(axis=0)
            kappa = data.kappa[index[held][0]]
            for m in models:
                model = (gmr_model(**REPRODUCTION, n_components=10) if m == "gmr"
                         else RegressorPolicy(m, PARAMS[m], max_train=3000))
                model.fit_set(sub)
                rep = model.reproduce(kappa, x0=ref[0])
                curves[m][si, fi] = mae(rep.x, ref, cols)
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
