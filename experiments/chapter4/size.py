"""Experiment ``size``: generalize over the object width (fig. 4.6a).

Rotate Object, clockwise with both arms: the DP-GMM/GMR model is trained on the
widths 0.30, 0.40, 0.50 m (R11, R13, R15) and reproduces the unseen widths
0.35 and 0.45 m (R12, R14) from the mean start pose of their demonstrations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import common

TRAIN = ("R11", "R13", "R15")
TEST = ("R12", "R14")
PAIRS = ("base-left_hand", "base-right_hand")


@common.single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Fit on R11/R13/R15, reproduce R12/R14; write ``size.png``."""
    out_dir = Path(out_dir)
    data, index = common.load_set("rotate_object", TRAIN + TEST, 3 if quick else 10)
    model = common.fit_contexts(common.gmr_model(**common.REPRODUCTION), data, index, TRAIN)
    cols = common.position_columns(data.names)
    errors, reps = common.reproduce_contexts(model, data, index, TEST, cols)
    ends = {
        c: float(np.abs(reps[c][-1, cols] - data.x[index[c]].mean(0)[-1, cols]).mean())
        for c in TEST
    }
    # The reproduction must follow the unseen width, not a demonstrated neighbour.
    neighbour = {
        c: common.mae(reps[c], data.x[index[other]].mean(axis=0), cols)
        for c, other in (("R12", "R11"), ("R14", "R15"))
    }
    common.plot_contexts(
        out_dir, "size.png", "Rotate Object: unseen widths R12, R14", data, index, reps, PAIRS
    )
    mean = float(np.mean(list(errors.values())))
    return {
        "metrics": {
            "mae_m": common.metric(mean, "m", "≈0.02 (fig. 4.6a, 4.8a)"),
            **{f"mae_{c}_m": common.metric(v, "m") for c, v in errors.items()},
            **{f"goal_error_{c}_m": common.metric(v, "m") for c, v in ends.items()},
            "gmr_components": common.metric(model.n_active_, ""),
        },
        "checks": {
            "mae_below_2cm": mean <= 0.02,
            "closer_to_unseen_width_than_to_neighbour": all(errors[c] < neighbour[c] for c in TEST),
        },
    }
