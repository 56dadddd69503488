"""Experiment ``direction``: generalize to an unseen rotation direction (fig. 4.6b).

Training: clockwise with both arms (R11…R15) and both directions with a single
arm (R31, R32, R41, R42). Test: anticlockwise with both arms (R21…R25), a
combination of context values never demonstrated together.

The single-arm demonstrations are what shows the anticlockwise turn of each
hand, so the GMR model has one DP-GMM per frame pair (``factorize="pair"``):
the Base-Left EE mixture learns the left hand's anticlockwise turn from R31 and
its independence of the right arm from R1x against R32, whatever the right hand
did meanwhile. One mixture over both hands cannot compose them: there every
component ties the left hand's motion to the right hand's, and conditioned on
(anticlockwise, both arms) it followed the clockwise two-arm demonstrations at
every width (MAE 4.5–7.8 cm against 0.6–1.5 cm to R1x).

Which demonstrations count as "near" an unseen context is decided by the context
metric. With z-scored κ, (anticlockwise, both arms, 0.30 m) is as far from
(clockwise, both arms, 0.30 m) as from (anticlockwise, left arm, 0.50 m), and at
0.30–0.40 m the reproduction followed the clockwise demonstration of the same
width (MAE 4.8–5.8 cm, 0.6–0.9 cm from clockwise). The learned metric
(``context_metric="relevance"`` in ``REPRODUCTION``) weighs each κ entry by what
it does to each frame pair: for the left hand the right arm's flag has no effect
(R15 against R32) while the direction has a large one (R31 against R32), so R31
is the nearest demonstration of the left hand and both hands turn anticlockwise
at every width (full run: 1.3–2.5 cm, 4.8–6.8 cm from clockwise). How the turn
scales with the width (the hand ends ``w/2`` above the centre) is still in no
demonstration: at 0.30 m the hands turn as far as at 0.50 m, which is most of
the remaining error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import common

TRAIN = ("R11", "R12", "R13", "R14", "R15", "R31", "R32", "R41", "R42")
TEST = ("R21", "R22", "R23", "R24", "R25")
QUICK_TEST = ("R21", "R25")
PAIRS = ("base-left_hand", "base-right_hand")


@common.single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Fit on R1x and R3x/R4x, reproduce R2x; write ``direction.png``."""
    out_dir = Path(out_dir)
    test = QUICK_TEST if quick else TEST
    data, index = common.load_set("rotate_object", TRAIN + test, 3 if quick else 10)
    model = common.fit_contexts(common.gmr_model(**common.REPRODUCTION), data, index, TRAIN)
    cols = common.position_columns(data.names)
    errors, reps = common.reproduce_contexts(model, data, index, test, cols)
    # The same width turned clockwise: what the model would give if it ignored direction.
    wrong = {c: common.mae(reps[c], data.x[index[f"R1{c[-1]}"]].mean(axis=0), cols) for c in test}
    common.plot_contexts(
        out_dir,
        "direction.png",
        "Rotate Object: anticlockwise, both arms (unseen)",
        data,
        index,
        reps,
        PAIRS,
    )
    return {
        "metrics": {
            "mae_m": common.metric(
                float(np.mean(list(errors.values()))), "m", "figure only (fig. 4.6b)"
            ),
            "mae_vs_clockwise_m": common.metric(float(np.mean(list(wrong.values()))), "m"),
            **{f"mae_{c}_m": common.metric(v, "m") for c, v in errors.items()},
            **{f"mae_vs_clockwise_{c}_m": common.metric(v, "m") for c, v in wrong.items()},
        },
        "checks": {
            "reproduces_anticlockwise": all(errors[c] < wrong[c] for c in test),
        },
    }
