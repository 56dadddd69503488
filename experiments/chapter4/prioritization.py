"""Experiment ``prioritization``: soft priorities vs fixed weights vs strict fusion (fig. 4.10).

All three evaluation tasks of section 4.5.3 on ``dual_panda``, leave one context
out: the models learn from every other context of the task (the single-arm
ones included) and are evaluated on each held-out context that uses both arms
(Rotate Object R11…R25 learning from R11…R25 as in 4.5.3; Human-Robot
Collaboration H11, H12 learning from H11…H32; Assembly A11 learning from
A11…A31). The robot starts where the teacher started: every executed held-out
demonstration is reproduced conditioned on its own start pose x0 and executed
in closed loop by the WBC on MuJoCo from that pose, with the held objects
welded to their hands (:class:`~.execution.ConstraintExecutor`). Three
constraints of 6 variables each (18 task variables) on 14 arm joints: the
problem is over-constrained, so the prioritization decides which errors the
robot makes. Schemes (4.5.4): ``soft``, the model's priorities (4.10, σ̄² per
quantity over the reproduction, as in fig. 4.9) as WBC task weights; ``fixed``,
w = 1 on all 18 variables with the same gains; ``fusion``, the strict
hierarchies of [Sil+19] fused with their variance weights.

The model is the GMR of the other reproduction experiments
(:data:`~.common.REPRODUCTION`) with the priorities of Algorithm 1: the variances
(4.9) collapse ``p(x | v̂_t, κ)`` with that conditional's own component weights,
the responsibilities of the estimated twist (``priority_weights="velocity"``),
see :data:`MODEL`.

The score is the thesis's: the MAE of the executed relative positions against
the mean of the held-out context's demonstrations, averaged over the executed
demonstrations of a context and then over the held-out contexts (one per
fold); the MAE against each executed demonstration itself is reported beside,
and so are the open-loop errors of the reproduced targets and the mean position
priority of each constraint, which show whether the priorities single out the
constraint whose target is wrong.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learning.demonstrator import family
from learning.models.base import pose_quantities, priorities_from_variance
from learning.models.baselines import StrictHierarchyFusion

from . import common
from .execution import ConstraintExecutor, poses_from_vector

#: per task family: the contexts the models learn from, and the held-out contexts
#: evaluated (those with both arms: 18 constraint variables on 14 joints)
TASKS = {
    "rotate_object": (
        ("R11", "R12", "R13", "R14", "R15", "R21", "R22", "R23", "R24", "R25"),
        ("R11", "R12", "R13", "R14", "R15", "R21", "R22", "R23", "R24", "R25"),
    ),
    "hrc_carry": (("H11", "H12", "H21", "H22", "H31", "H32"), ("H11", "H12")),
    "assembly": (("A11", "A21", "A31"), ("A11",)),
}
#: held-out contexts of the reduced budget: the two of the earlier Rotate Object
#: runs, the context with tilt allowed (fig. 4.9c) and the only Assembly one
QUICK_FOLDS = {"rotate_object": ("R13", "R23"), "hrc_carry": ("H12",), "assembly": ("A11",)}
SCHEMES = ("soft", "fixed", "fusion")
#: demonstrations per context (thesis D = 10); the reduced budget learns from as many
#: (at D = 3 the models are another regime: a held-out context is guessed from two or
#: three demonstrations per context) but executes fewer held-out demonstrations
D = 10
#: held-out demonstrations executed per context: all in the full run
QUICK_EXECUTED = 3
#: GMR of the soft scheme and of the fusion's variances. The reproduction experiments'
#: settings: with the plain joint mixture (z-scored contexts) the reproduced targets
#: were further off (quick run, open loop: Assembly base-hand 4.6/4.9 cm against
#: 2.8/2.2, relative 7.4 against 6.5; HRC H12 base-hand 3.4/3.6 against 2.0/1.9) and the
#: closed-loop MAE was 2.56-2.61 cm against 1.85-1.90. Component weights of (4.9): the
#: thesis's (Algorithm 1, line 9: p(x | v̂_t, κ) with its own weights). The default,
#: the responsibilities of the current state (x_t, t, κ), sit on the component the
#: state lies on (max weight 1.00 for the base-hand pairs at the start of A11), so the
#: collapse keeps little of the spread between components (A11 relative pose at the
#: start: 1.2 cm std against 4.6 cm), and the rigidly held object of Rotate Object,
#: whose reproduced relative pose is the most accurate target (0.05 cm open loop, the
#: base-hand ones 1.6-1.7 cm), got the lowest priority (0.45 against 0.63-0.64; with
#: the twist's weights 0.77 against 0.69-0.70).
MODEL = {**common.REPRODUCTION, "priority_weights": "velocity"}
#: constraint labels, in the order of the frame pairs
LABELS = ("base-left", "base-right", "left-right")


def inconsistency(x: np.ndarray) -> float:
    """Mean gap (m) between the reproduced and the implied relative hand position.

    The base-hand reproductions imply a relative pose of the hands; its distance to
    the reproduced relative one is the part of the 18 targets that no joint motion
    can meet at once, where the priorities decide which constraint gives way.

    Args:
        x: reproduced poses ``[base-left, base-right, left-right]`` (n, 18).
    """
    gaps = []
    for row in x:
        left, right, rel = poses_from_vector(row)
        gaps.append(np.linalg.norm((left.inverse() * right).translation - rel.translation))
    return float(np.mean(gaps))


@common.single_threaded
def run(out_dir: Path, quick: bool = False) -> dict:
    """Write ``prioritization.png`` and every run's MAE (``prioritization_runs.json``).

    Metrics: closed-loop MAE (m) per scheme, overall, per task and per held-out context.
    """
    out_dir = Path(out_dir)
    n_exec = QUICK_EXECUTED if quick else D
    folds: dict[str, dict[str, np.ndarray]] = {}  # task -> context -> (scheme, demo) errors
    own: dict[str, dict[str, np.ndarray]] = {}
    per_constraint = {s: np.zeros(3) for s in SCHEMES}
    conflict: dict[str, list[float]] = {}  # task -> inconsistency of the targets per fold
    # task -> per fold, per constraint: open-loop target error (m), mean position priority
    target_err: dict[str, list[np.ndarray]] = {}
    prio_mean: dict[str, list[np.ndarray]] = {}
    n_folds = 0
    for task, (contexts, held_out) in TASKS.items():
        held_out = QUICK_FOLDS[task] if quick else held_out
        data, index = common.load_set(task, contexts, D)
        fam = family(task)
        executor = ConstraintExecutor(fam)
        cols = common.position_columns(data.names)
        folds[task], own[task] = {}, {}
        for held in held_out:
            train = np.concatenate([index[c] for c in contexts if c != held])
            fusion = StrictHierarchyFusion(base=common.gmr_model(**MODEL)).fit_set(
                common.thin(data.subset(train))
            )
            ref = data.x[index[held]].mean(axis=0)
            carriers = executor.carriers(fam.context(held))
            errs = np.zeros((len(SCHEMES), n_exec))
            errs_own = np.zeros_like(errs)
            gaps, t_err, p_mean = [], np.zeros(3), np.zeros(3)
            for j, i in enumerate(index[held][:n_exec]):
                # The robot starts where the teacher started; the model is conditioned there.
                out = fusion.reproduce_hierarchies(data.kappa[i], x0=data.x[i, 0])
                rep = out.reproduction
                # The base model's own priorities (4.10) from the same reproduction; the
                # fusion's reproduction carries its hierarchy weights in their place.
                prio = priorities_from_variance(rep.variance, pose_quantities(rep.x.shape[1]))
                gaps.append(inconsistency(rep.x))
                for c in range(3):
                    t_err[c] += common.mae(rep.x, ref, cols[cols // 6 == c]) / n_exec
                    p_mean[c] += float(prio[:, 6 * c : 6 * c + 3].mean()) / n_exec
                for k, scheme in enumerate(SCHEMES):
                    executed = executor.run(
                        rep.x,
                        float(data.durations[i]),
                        scheme,
                        priorities=prio,
                        alpha=out.weights,
                        carriers=carriers,
                    )
                    errs[k, j] = common.mae(executed, ref, cols)
                    errs_own[k, j] = common.mae(executed, data.x[i], cols)
                    for c in range(3):
                        per_constraint[scheme][c] += (
                            common.mae(executed, ref, cols[cols // 6 == c]) / n_exec
                        )
            folds[task][held], own[task][held] = errs, errs_own
            conflict.setdefault(task, []).append(float(np.mean(gaps)))
            target_err.setdefault(task, []).append(t_err)
            prio_mean.setdefault(task, []).append(p_mean)
            n_folds += 1
    for s in SCHEMES:
        per_constraint[s] /= n_folds

    def fold_means(table):
        return {t: {c: e.mean(axis=1) for c, e in ctx.items()} for t, ctx in table.items()}

    by_fold, by_fold_own = fold_means(folds), fold_means(own)
    all_folds = np.array([m for t in by_fold.values() for m in t.values()])  # (F, schemes)
    all_own = np.array([m for t in by_fold_own.values() for m in t.values()])
    mean = dict(zip(SCHEMES, all_folds.mean(axis=0), strict=True))
    mean_own = dict(zip(SCHEMES, all_own.mean(axis=0), strict=True))

    fig, axes = common.figure(1, 2, (11, 3.4))
    ax = axes[0][0]
    labels_f = [c for t in by_fold.values() for c in t]
    xs = np.arange(len(labels_f))
    for k, s in enumerate(SCHEMES):
        ax.bar(xs + (k - 1) * 0.27, all_folds[:, k], 0.27, label=s)
    ax.set_xticks(xs, labels_f, fontsize=7)
    ax.set_ylabel("closed-loop MAE (m)")
    ax.legend(fontsize=7)
    ax.set_title("Soft priorities vs fixed w=1 vs strict fusion (held-out contexts)")
    ax = axes[0][1]
    labels = list(LABELS)
    for k, s in enumerate(SCHEMES):
        ax.bar(np.arange(3) + (k - 1) * 0.27, per_constraint[s], 0.27, label=s)
    ax.set_xticks(np.arange(3), labels)
    ax.set_ylabel("MAE (m)")
    ax.set_title("per constraint, all folds")
    common.save(fig, out_dir, "prioritization.png")
    import json

    runs = {
        t: {c: {s: folds[t][c][k].tolist() for k, s in enumerate(SCHEMES)} for c in ctx}
        for t, ctx in folds.items()
    }
    (out_dir / "prioritization_runs.json").write_text(json.dumps(runs, indent=1))

    metrics = {
        f"mae_{s}_m": common.metric(mean[s], "m", "soft lowest (fig. 4.10)") for s in SCHEMES
    }
    metrics["mae_m"] = common.metric(mean["soft"], "m", "0.005-0.02")
    for s in SCHEMES:
        metrics[f"mae_{s}_vs_own_demo_m"] = common.metric(mean_own[s], "m")
        for c, lab in enumerate(labels):
            metrics[f"mae_{s}_{lab}_m"] = common.metric(float(per_constraint[s][c]), "m")
    for task, ctx in by_fold.items():
        metrics[f"target_inconsistency_{task}_m"] = common.metric(
            float(np.mean(conflict[task])), "m"
        )
        errs_t, prios_t = np.mean(target_err[task], axis=0), np.mean(prio_mean[task], axis=0)
        for c, lab in enumerate(labels):
            metrics[f"target_error_{lab}_{task}_m"] = common.metric(float(errs_t[c]), "m")
            metrics[f"priority_{lab}_{task}"] = common.metric(float(prios_t[c]), "")
        task_mean = np.mean(list(ctx.values()), axis=0)
        for k, s in enumerate(SCHEMES):
            metrics[f"mae_{s}_{task}_m"] = common.metric(float(task_mean[k]), "m")
        for c, m in ctx.items():
            for k, s in enumerate(SCHEMES):
                metrics[f"mae_{s}_{c}_m"] = common.metric(float(m[k]), "m")
    metrics["folds_soft_below_fixed"] = common.metric(
        float(np.sum(all_folds[:, 0] < all_folds[:, 1])), "count", None
    )
    metrics["folds"] = common.metric(float(len(all_folds)), "count", None)
    return {
        "metrics": metrics,
        "checks": {
            "soft_beats_fixed": bool(mean["soft"] < mean["fixed"]),
            "soft_beats_fusion": bool(mean["soft"] < mean["fusion"]),
        },
    }
