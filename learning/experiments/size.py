"""Experiment ``size``: generalize over the object width (fig. 4.6a).

Rotate Object, clockwise with both arms: the DP-GMM/GMR model is trained on the
widths 0.30, 0.40, 0.50 m (R11, R13, R15) and reproduces the unseen widths
0.35 and 0.45 m (R12, R14) from the mean start pose of their demonstrations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import (
    figure,
    gmr_model,
    load_set,
    mae,
    metric,
    plot_positions,
    position_columns,
    reproduce_context,
    save,
    single_threaded,
    thin,
)

TRAIN = ("R11", "R13", "R15")
TEST = ("R12", "R14")
PAIRS = ("base-left_hand", "base-right_hand")


@single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Fit on R11/R13/R15, reproduce R12/R14; write ``size.png``."""
    out_dir = Path(out_dir)
    n = 3 if quick else 10
    data, index = load_set("rotate_object", TRAIN + TEST, n)
    train = np.concatenate([index[c] for c in TRAIN])
    model = gmr_model().fit_set(thin(data.subset(train)))
    cols = position_columns(data.names)
    errors, reps, ends = {}, {}, {}
    for c in TEST:
        rep, ref = reproduce_context(model, data, index[c])
        errors[c] = mae(rep.x, ref, cols)
        reps[c] = rep.x
        ends[c] = float(np.abs(rep.x[-1, cols] - ref[-1, cols]).mean())
    # The reproduction must follow the unseen width, not a demonstrated neighbour.
    neighbour = {}
    for c, other in (("R12", "R11"), ("R14", "R15")):
        neighbour[c] = mae(reps[c], data.x[index[other]].mean(axis=0), cols)
    fig, axes = figure(1, 3, (12, 3.2))
    plot_positions(axes[0], data, {c: index[c] for c in TEST}, reps, PAIRS)
    axes[0][0].set_title("Rotate Object: unseen widths R12, R14")
    save(fig, out_dir, "size.png")
    mean = float(np.mean(list(errors.values())))
    return {
        "metrics": {
            "mae_m": metric(mean, "m", "≈0.02 (fig. 4.6a, 4.8a)"),
            **{f"mae_{c}_m": metric(v, "m") for c, v in errors.items()},
            **{f"goal_error_{c}_m": metric(v, "m") for c, v in ends.items()},
            "gmr_components": metric(model.n_active_, ""),
        },
        "checks": {
            "mae_below_2cm": mean <= 0.02,
            "closer_to_unseen_width_than_to_neighbour": all(
                errors[c] < neighbour[c] for c in TEST),
        },
    }
