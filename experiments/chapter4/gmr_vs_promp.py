"""Experiment ``gmr-vs-promp``: accuracy and prediction time of GMM-GMR vs ProMP (fig. 4.14).

Rotate Object, contexts R11…R15 and R21…R25. Both models are tuned by grid
search with leave-one-context-out cross-validation (4.5.2): every context is
held out once, the model is fitted on the others and scored by the MAE of the
position variables against the held-out demonstrations' mean; the fold scores
of the best parameter set are reported (as in fig. 4.14, the held-out context
takes part in choosing the hyper-parameters, not in fitting).

Prediction time per step: GMR advances Algorithm 1 by one step
(:meth:`~learning.models.gmr_policy.Stepper.step`, context folded in once); the
ProMP predicts the next data point the way section 4.6.2 describes, i.e. GMR
on the context mixture (4.11) for the weights, then mean and variance of
``x_t`` from the basis functions (4.12).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from learning.models.promp import rbf_basis
from learning.selection import grid_search

from . import common

CONTEXTS = ("R11", "R12", "R13", "R14", "R15", "R21", "R22", "R23", "R24", "R25")
QUICK_CONTEXTS = ("R11", "R13", "R15", "R21", "R23")
GMR_GRID = {"n_components": [5, 10]}
PROMP_GRID = {"n_basis": [10, 20]}


def _step_times(gmr, promp, kappa: np.ndarray, x0: np.ndarray, repeats: int) -> tuple:
    st = gmr.stepper(kappa)
    x = x0.copy()
    t_gmr = []
    for k in range(repeats):
        t0 = time.perf_counter()
        v, _, _ = st.step(x, (k % 200) * st.dt)
        t_gmr.append(time.perf_counter() - t0)
        x = x + v * st.dt if k % 200 else x0.copy()
    t_promp = []
    m = promp.n_dims_
    for k in range(repeats):
        t0 = time.perf_counter()
        mu, cov = promp.weight_distribution(kappa)
        phi = rbf_basis(np.array([(k % 200) / 199.0]), promp.n_basis, promp.width)[0]
        w = mu.reshape(promp.n_basis, m)
        _ = phi @ w
        c4 = cov.reshape(promp.n_basis, m, promp.n_basis, m)
        _ = np.einsum("b,c,bcj->j", phi, phi, np.einsum("bjcj->bcj", c4))
        t_promp.append(time.perf_counter() - t0)
    return float(np.median(t_gmr)), float(np.median(t_promp))


@common.single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Write ``gmr_vs_promp.png``; metrics: MAE mean ± std per model, time per step."""
    out_dir = Path(out_dir)
    n = 3 if quick else 10
    contexts = QUICK_CONTEXTS if quick else CONTEXTS
    data, index = common.load_set("rotate_object", contexts, n)
    fit_data = common.thin(data)
    cols = common.position_columns(data.names)
    gmr_grid = {"n_components": [10]} if quick else GMR_GRID
    promp_grid = {"n_basis": [15]} if quick else PROMP_GRID
    scores, best, fitted = {}, {}, {}
    models = (
        ("gmr", common.gmr_model(**common.REPRODUCTION), gmr_grid),
        ("promp", common.promp_model(), promp_grid),
    )
    for name, model, grid in models:
        # Leave-one-context-out over all contexts: every context is held out once;
        # the fold scores of the best parameter set are the unseen-context errors.
        res = grid_search(model, grid, fit_data, n_jobs=1, columns=cols)
        cand = next(c for c in res.candidates if c["params"] == res.best_params)
        scores[name] = cand["scores"]
        best[name] = res.best_params
        fitted[name] = res.best_model
    labels = [data.labels[g[0]] for g in fit_data.context_groups()]
    t_gmr, t_promp = _step_times(
        fitted["gmr"], fitted["promp"], data.kappa[0], data.x[0, 0], 200 if quick else 2000
    )
    fig, axes = common.figure(1, 2, (10, 3.4))
    ax = axes[0][0]
    xs = np.arange(len(labels))
    ax.bar(xs - 0.2, scores["gmr"], 0.4, label="GMM-GMR")
    ax.bar(xs + 0.2, scores["promp"], 0.4, label="ProMP")
    ax.set_xticks(xs, labels, fontsize=7)
    ax.set_ylabel("MAE (m)")
    ax.legend()
    ax.set_title("Leave-one-context-out, Rotate Object")
    ax = axes[0][1]
    ax.bar(["GMR step", "ProMP step"], [t_gmr * 1e6, t_promp * 1e6], color=["C0", "C1"])
    ax.set_ylabel("µs per step")
    ax.set_title("Prediction time")
    common.save(fig, out_dir, "gmr_vs_promp.png")
    g, p = np.array(scores["gmr"]), np.array(scores["promp"])
    return {
        "metrics": {
            "mae_gmr_m": common.metric(float(g.mean()), "m", 0.0269),
            "mae_gmr_std_m": common.metric(float(g.std()), "m", 0.0116),
            "mae_promp_m": common.metric(float(p.mean()), "m", 0.0270),
            "mae_promp_std_m": common.metric(float(p.std()), "m", 0.0151),
            "mae_m": common.metric(float(g.mean()), "m", 0.0269),
            "gmr_step_us": common.metric(t_gmr * 1e6, "us", "5000-10000 (10x ProMP)"),
            "promp_step_us": common.metric(t_promp * 1e6, "us", "500-1000"),
            "promp_over_gmr_time": common.metric(t_promp / t_gmr, "", 0.1),
        },
        "checks": {
            "gmr_mae_below_2cm": float(g.mean()) <= 0.02,
            "promp_mae_below_2cm": float(p.mean()) <= 0.02,
            "gmr_step_faster_than_promp": t_gmr < t_promp,
            "gmr_step_below_500us": t_gmr < 5e-4,
        },
        "best_params": best,
        "folds": labels,
    }
