"""Experiment ``direction``: generalize to an unseen rotation direction (fig. 4.6b).

Training: clockwise with both arms (R11…R15) and both directions with a single
arm (R31, R32, R41, R42). Test: anticlockwise with both arms (R21…R25), a
combination of context values never demonstrated together.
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

TRAIN = ("R11", "R12", "R13", "R14", "R15", "R31", "R32", "R41", "R42")
TEST = ("R21", "R22", "R23", "R24", "R25")
QUICK_TEST = ("R21", "R25")
PAIRS = ("base-left_hand", "base-right_hand")


@single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Fit on R1x and R3x/R4x, reproduce R2x; write ``direction.png``."""
    out_dir = Path(out_dir)
    n = 3 if quick else 10
    test = QUICK_TEST if quick else TEST
    data, index = load_set("rotate_object", TRAIN + test, n)
    train = np.concatenate([index[c] for c in TRAIN])
    model = gmr_model().fit_set(thin(data.subset(train)))
    cols = position_columns(data.names)
    errors, wrong, reps = {}, {}, {}
    for c in test:
        rep, ref = reproduce_context(model, data, index[c])
        errors[c] = mae(rep.x, ref, cols)
        # The same width turned clockwise: what the model would give if it ignored direction.
        cw = f"R1{c[-1]}"
        wrong[c] = mae(rep.x, data.x[index[cw]].mean(axis=0), cols)
        reps[c] = rep.x
    fig, axes = figure(1, 3, (12, 3.2))
    plot_positions(axes[0], data, {c: index[c] for c in test}, reps, PAIRS)
    axes[0][0].set_title("Rotate Object: anticlockwise, both arms (unseen)")
    save(fig, out_dir, "direction.png")
    mean = float(np.mean(list(errors.values())))
    return {
        "metrics": {
            "mae_m": metric(mean, "m", "figure only (fig. 4.6b)"),
            "mae_vs_clockwise_m": metric(float(np.mean(list(wrong.values()))), "m"),
            **{f"mae_{c}_m": metric(v, "m") for c, v in errors.items()},
        },
        "checks": {
            "reproduces_anticlockwise": all(errors[c] < wrong[c] for c in test),
        },
    }
