"""Experiment ``priorities``: temporal, inter-constraint and context adaptation (fig. 4.9).

(a) Rotate Object in the fixed context R15: the demonstrations start from
    different poses and end at the same one, and the hands hold a rigid object.
    The priorities (4.10) of the base–hand constraints must be low at the start
    and rise towards the end; the relative pose of the hands must keep a high
    priority all along.
(b, c) Human-Robot Collaboration, one model over H11 (no tilt) and H12 (tilt
    allowed): the priority of the board's roll (φ, the rotation about the
    forward axis) must stay high all along without tilt and drop during the
    motion with tilt allowed. Both contexts share one σ̄² in (4.10), the largest
    variance of each quantity the model predicts in either, so that their
    priorities are comparable. (b, c) use the time-indexed GMR (2.25); (a) uses
    Algorithm 1.

(4.10) weighs positions against positions and rotations against rotations
(:func:`~learning.models.base.priorities_from_variance` with the pose
quantities): over all variables, the start-yaw spread of the demonstrations
(rad²) outweighs their start-position spread (m²) and every position priority
stays near 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learning.models.base import pose_quantities, priorities_from_variance, reference_variance

from .common import (
    figure,
    gmr_model,
    load_set,
    metric,
    reproduce_context,
    save,
    single_threaded,
    thin,
)

LEFT_X = "base-left_hand/x"
RIGHT_X = "base-right_hand/x"
REL_X = "left_hand-right_hand/x"
#: the roll of the carried board seen from the base (rotation-vector x of base→left hand)
ROLL = "base-left_hand/rx"


def _window_means(p: np.ndarray, frac: float = 0.15) -> tuple[float, float]:
    k = max(1, int(frac * len(p)))
    return float(p[:k].mean()), float(p[-k:].mean())


@single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Write ``priorities.png``; assert the shapes of fig. 4.9 numerically."""
    out_dir = Path(out_dir)
    n = 10  # the variance patterns need the full D = 10 (the fits are small)
    fig, axes = figure(3, 2, (10, 8.4))
    metrics, checks = {}, {}

    # (a) temporal and inter-constraint adaptation
    data, index = load_set("rotate_object", ("R15",), n)
    model = gmr_model().fit_set(thin(data))
    rep, ref = reproduce_context(model, data, index["R15"])
    t = np.linspace(0, 1, len(rep.x))
    ax, axp = axes[0]
    for name, color in ((LEFT_X, "tab:blue"), (RIGHT_X, "tab:green"), (REL_X, "tab:red")):
        j = data.names.index(name)
        for i in index["R15"]:
            ax.plot(data.t, data.x[i, :, j], color="0.8", lw=0.8)
        sd = np.sqrt(rep.variance[:, j])
        ax.plot(t, rep.x[:, j], color=color, label=name)
        ax.fill_between(t, rep.x[:, j] - 2 * sd, rep.x[:, j] + 2 * sd, color=color, alpha=0.2)
        axp.plot(t, rep.priorities[:, j], color=color, label=name)
    ax.set_title("(a) R15, x: reproduction ± 2σ")
    axp.set_title("(a) priorities (4.10)")
    axp.legend(fontsize=7)
    pl = rep.priorities[:, data.names.index(LEFT_X)]
    pr = rep.priorities[:, data.names.index(RIGHT_X)]
    prel = rep.priorities[:, data.names.index(REL_X)]
    l0, l1 = _window_means(pl)
    r0, r1 = _window_means(pr)
    metrics["left_x_priority_start"] = metric(l0, "")
    metrics["left_x_priority_end"] = metric(l1, "")
    metrics["right_x_priority_start"] = metric(r0, "")
    metrics["right_x_priority_end"] = metric(r1, "")
    metrics["relative_x_priority_min"] = metric(float(prel.min()), "")
    checks["base_hand_priorities_rise"] = l1 > l0 + 0.1 and r1 > r0 + 0.1
    checks["relative_priority_high_all_along"] = float(prel.min()) > 0.9
    start_rel = float(prel[: max(1, len(prel) // 10)].mean())
    checks["relative_above_base_hand_at_start"] = start_rel > max(l0, r0)

    # (b, c) context adaptation
    data, index = load_set("hrc_carry", ("H11", "H12"), n)
    # Time-indexed GMR p(x | t, κ) (2.25): at the common goal the collapsed
    # conditional of Algorithm 1 mixes components of both contexts into the
    # variance, which hides the difference this figure is about.
    model = gmr_model(mode="time").fit_set(thin(data))
    j = data.names.index(ROLL)
    reps = {cid: reproduce_context(model, data, index[cid])[0] for cid in ("H11", "H12")}
    # One σ̄² for both contexts (the largest variance of each quantity the model predicts
    # in either): normalized per context, the least constrained variable of H11 would
    # get priority 0 as well, and the two contexts could not be told apart.
    quantities = pose_quantities(len(data.names))
    ref = reference_variance([r.variance for r in reps.values()], quantities)
    half = {}
    for col, (cid, rep) in enumerate(reps.items()):
        p = priorities_from_variance(rep.variance, quantities, reference=ref)[:, j]
        t = np.linspace(0, 1, len(rep.x))
        ax, axp = axes[1 + col]
        for i in index[cid]:
            ax.plot(data.t, data.x[i, :, j], color="0.8", lw=0.8)
        sd = np.sqrt(rep.variance[:, j])
        ax.plot(t, rep.x[:, j], color="tab:purple")
        ax.fill_between(
            t, rep.x[:, j] - 2 * sd, rep.x[:, j] + 2 * sd, color="tab:purple", alpha=0.2
        )
        ax.set_title(f"({'bc'[col]}) {cid} {ROLL}: reproduction ± 2σ")
        axp.plot(t, p, color="tab:purple")
        axp.set_ylim(-0.05, 1.05)
        axp.set_title(f"({'bc'[col]}) {cid} roll priority")
        half[cid] = float(p[len(p) // 2 :].mean())
        metrics[f"roll_priority_min_{cid}"] = metric(float(p.min()), "")
        metrics[f"roll_priority_second_half_{cid}"] = metric(half[cid], "")
        metrics[f"roll_priority_end_{cid}"] = metric(float(p[-1]), "")
    save(fig, out_dir, "priorities.png")
    # "high throughout the whole motion" without tilt (thesis, fig. 4.9b)
    checks["roll_priority_high_without_tilt"] = metrics["roll_priority_min_H11"]["value"] > 0.7
    checks["roll_priority_drops_with_tilt"] = (
        metrics["roll_priority_end_H12"]["value"] < 0.5 and half["H12"] < half["H11"] - 0.25
    )
    return {"metrics": metrics, "checks": checks}
