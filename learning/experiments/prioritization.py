"""Experiment ``prioritization``: soft priorities vs fixed weights vs strict fusion (fig. 4.10).

Rotate Object, both arms (R11…R15, R21…R25), leave-one-context-out: the model
is fitted on the other contexts, reproduces the held-out one from the mean
start of its demonstrations, and the reproduction is executed in closed loop by
the WBC on the simulated ``dual_panda`` with the object welded to both hands
(:class:`~.execution.ConstraintExecutor`). Three constraints of 6 variables
each (18 task variables) on 14 arm joints: the problem is over-constrained, so
the prioritization decides which errors the robot makes. The score is the MAE
of the executed relative positions against the held-out demonstrations' mean.
The soft priorities are the model's own (4.10, σ̄² per quantity over the
reproduction, as in fig. 4.9); σ̄² per step is reported beside them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..demonstrator import family
from ..demonstrator.dual_arm import GRASP
from ..models.base import pose_quantities, priorities_from_variance
from ..models.baselines import StrictHierarchyFusion
from .common import (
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
from .execution import ConstraintExecutor

CONTEXTS = ("R11", "R12", "R13", "R14", "R15", "R21", "R22", "R23", "R24", "R25")
QUICK_FOLDS = ("R13", "R23")
SCHEMES = ("soft", "fixed", "fusion")
#: extra run: priorities (4.10) with σ̄² the largest variance at each step instead
PER_STEP = "soft_per_step"


@single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Write ``prioritization.png``; metrics: closed-loop MAE per scheme."""
    import pinocchio as pin

    out_dir = Path(out_dir)
    n = 3 if quick else 10
    folds = QUICK_FOLDS if quick else CONTEXTS
    data, index = load_set("rotate_object", CONTEXTS, n)
    fam = family("rotate_object")
    executor = ConstraintExecutor(fam)
    cols = position_columns(data.names)
    errors = {s: [] for s in (*SCHEMES, PER_STEP)}
    per_constraint = {s: np.zeros(3) for s in SCHEMES}
    for held in folds:
        train = np.concatenate([index[c] for c in CONTEXTS if c != held])
        fusion = StrictHierarchyFusion(base=gmr_model()).fit_set(thin(data.subset(train)))
        ref = data.x[index[held]].mean(axis=0)
        out = fusion.reproduce_hierarchies(data.kappa[index[held][0]], x0=ref[0])
        base_rep = fusion.base_.reproduce(data.kappa[index[held][0]], x0=ref[0])
        alpha = out.weights
        duration = float(np.mean(data.durations[index[held]]))
        width = fam.context(held)["width"]
        body = fam.object_for_width(width)
        grasp = pin.SE3(GRASP, np.array([0.0, width / 2, 0.0]))
        # The soft priorities are the model's, as in fig. 4.9 and the studio: (4.10)
        # per quantity, σ̄² over the whole reproduction.
        quantities = pose_quantities(base_rep.variance.shape[-1])
        per_step = priorities_from_variance(base_rep.variance, quantities, per_sample=True)
        for scheme in (*SCHEMES, PER_STEP):
            prio = per_step if scheme == PER_STEP else base_rep.priorities
            executed = executor.run(base_rep.x, duration, "soft" if scheme == PER_STEP else scheme,
                                    priorities=prio, alpha=alpha, body=body, grasp=grasp)
            errors[scheme].append(mae(executed, ref, cols))
            if scheme == PER_STEP:
                continue
            for c in range(3):
                per_constraint[scheme][c] += mae(executed, ref, cols[cols // 6 == c]) / len(folds)
    fig, axes = figure(1, 2, (10, 3.4))
    ax = axes[0][0]
    xs = np.arange(len(folds))
    for i, s in enumerate(SCHEMES):
        ax.bar(xs + (i - 1) * 0.27, errors[s], 0.27, label=s)
    ax.set_xticks(xs, folds, fontsize=7)
    ax.set_ylabel("closed-loop MAE (m)")
    ax.legend(fontsize=7)
    ax.set_title("Soft priorities vs fixed w=1 vs strict fusion")
    ax = axes[0][1]
    labels = ["base-left", "base-right", "left-right"]
    for i, s in enumerate(SCHEMES):
        ax.bar(np.arange(3) + (i - 1) * 0.27, per_constraint[s], 0.27, label=s)
    ax.set_xticks(np.arange(3), labels)
    ax.set_ylabel("MAE (m)")
    ax.set_title("per constraint")
    save(fig, out_dir, "prioritization.png")
    mean = {s: float(np.mean(errors[s])) for s in (*SCHEMES, PER_STEP)}
    metrics = {f"mae_{s}_m": metric(mean[s], "m", "soft lowest (fig. 4.10)") for s in SCHEMES}
    metrics[f"mae_{PER_STEP}_m"] = metric(mean[PER_STEP], "m")
    metrics["mae_m"] = metric(mean["soft"], "m", "0.005-0.02")
    for s in SCHEMES:
        for c, lab in enumerate(labels):
            metrics[f"mae_{s}_{lab}_m"] = metric(float(per_constraint[s][c]), "m")
    return {
        "metrics": metrics,
        "checks": {
            "soft_beats_fixed": mean["soft"] < mean["fixed"],
            "soft_beats_fusion": mean["soft"] < mean["fusion"],
        },
    }
