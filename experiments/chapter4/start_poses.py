"""Experiment ``start-poses``: generalize over start poses in a fixed context (fig. 4.6c/d).

Human-Robot Collaboration (H11) and Assembly (A11): the model is trained on six
demonstrations and reproduces each of the four others from its own, unseen,
start pose; the error is scored against that demonstration. The DP-GMM/GMR of
the thesis is reported beside the ProMP conditioned on the start pose (4.12).

Algorithm 1 starts at the unseen pose and integrates the GMR velocity. With six
demonstrations the velocity regression is the weak point: one mixture over all
36 variables fitted its regression matrices to the noise of six starts, and at
the states of an unseen demonstration its velocity was off by more than the
speed itself (MAE 7 cm, five times the spread of the demonstrations). One mixture per
frame pair, the phase as an input and a covariance regularization of 0.2
(z-score units²) make it follow the demonstrated motion from the new start
(``common.REPRODUCTION``).

Both models' hyper-parameters are selected on the six training demonstrations
alone, by leave-one-demonstration-out (each fold reproduces one training
demonstration from its own start): the experiment's own question asked of the
training data, as the thesis selects by cross-validation (4.5.2). Grids: GMR
``n_components`` 3/5/10 (the DP-GMM's upper bound), ``reg_covar`` 0.1/0.2/0.4/0.8
(around ``REPRODUCTION``) and ``attractor_onset`` 0.6/0.8 (the class default and
an earlier blend for short data); ProMP ``n_basis`` 10/15/20. The selections are
written to ``selected_params.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from learning.selection import grid_search

from . import common

CASES = (("hrc_carry", "H11"), ("assembly", "A11"))
PAIRS = ("base-left_hand", "base-right_hand")
GMR_GRID = {
    "n_components": [3, 5, 10],
    "reg_covar": [0.1, 0.2, 0.4, 0.8],
    "attractor_onset": [0.6, 0.8],
}
PROMP_GRID = {"n_basis": [10, 15, 20]}
QUICK_GMR_GRID = {"n_components": [5], "reg_covar": [0.2, 0.4], "attractor_onset": [0.6]}
QUICK_PROMP_GRID = {"n_basis": [15]}


def _select(model, grid, fit, columns):
    """Fit ``model`` with the grid point of the lowest leave-one-demonstration-out MAE."""
    folds = [np.array([i]) for i in range(fit.n_demos)]
    res = grid_search(model, grid, fit, columns=columns, groups=folds)
    return res.best_model, res.best_params


def _case(family: str, context: str, n_train: int, n_test: int, quick: bool):
    data, index = common.load_set(family, (context,), n_train + n_test)
    idx = index[context]
    train, test = idx[:n_train], idx[n_train:]
    fit = common.thin(data.subset(train))
    cols = common.position_columns(data.names)
    model, gmr_params = _select(
        common.gmr_model(**common.REPRODUCTION), QUICK_GMR_GRID if quick else GMR_GRID, fit, cols
    )
    promp, promp_params = _select(
        common.promp_model(n_components=1), QUICK_PROMP_GRID if quick else PROMP_GRID, fit, cols
    )
    selected = {"gmr": gmr_params, "promp": promp_params}
    reps, errors, start_err, goal_err, promp_err = [], [], [], [], []
    for i in test:
        rep = model.reproduce(data.kappa[i], x0=data.x[i, 0])
        reps.append(rep.x)
        errors.append(common.mae(rep.x, data.x[i], cols))
        start_err.append(float(np.abs(rep.x[0, cols] - data.x[i, 0, cols]).max()))
        goal_err.append(float(np.abs(rep.x[-1, cols] - data.x[i, -1, cols]).mean()))
        promp_err.append(
            common.mae(promp.reproduce(data.kappa[i], x0=data.x[i, 0]).x, data.x[i], cols)
        )
    return data, train, test, reps, errors, start_err, goal_err, promp_err, selected


@common.single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Train on 6, test on 4 unseen starts for H11 and A11; write ``start_poses.png``."""
    out_dir = Path(out_dir)
    n_train, n_test = (4, 2) if quick else (6, 4)
    metrics, checks, selected = {}, {}, {}
    fig, axes = common.figure(2, 3, (12, 6.0))
    for row, (fam, ctx) in enumerate(CASES):
        data, train, test, reps, errors, start_err, goal_err, promp_err, selected[ctx] = _case(
            fam, ctx, n_train, n_test, quick
        )
        for k, var in enumerate("xyz"):
            ax = axes[row][k]
            for pi, pair in enumerate(PAIRS):
                j = data.names.index(f"{pair}/{var}")
                color = ("tab:blue", "tab:green")[pi]
                for i in train:
                    ax.plot(data.t, data.x[i, :, j], color="0.75", lw=1)
                for i, x in zip(test, reps, strict=True):
                    ax.plot(data.t, data.x[i, :, j], color=color, lw=1)
                    ax.plot(np.linspace(0, 1, len(x)), x[:, j], "--", color="tab:red", lw=1)
            ax.set_title(f"{ctx} {var}")
        mean = float(np.mean(errors))
        metrics[f"mae_{ctx}_m"] = common.metric(mean, "m", "figure only (fig. 4.6c/d)")
        metrics[f"goal_error_{ctx}_m"] = common.metric(float(np.mean(goal_err)), "m")
        metrics[f"mae_promp_{ctx}_m"] = common.metric(float(np.mean(promp_err)), "m")
        checks[f"{ctx}_gmr_mae_below_2cm"] = mean <= 0.02
        checks[f"{ctx}_promp_mae_below_2cm"] = float(np.mean(promp_err)) <= 0.02
        checks[f"{ctx}_starts_at_unseen_start"] = max(start_err) < 1e-9
    common.save(fig, out_dir, "start_poses.png")
    (out_dir / "selected_params.json").write_text(json.dumps(selected, indent=1))
    metrics["mae_m"] = common.metric(
        float(np.mean([metrics[f"mae_{c}_m"]["value"] for _, c in CASES])), "m"
    )
    return {"metrics": metrics, "checks": checks}
