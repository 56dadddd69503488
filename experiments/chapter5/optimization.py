"""Experiments of chapter 5: ``avoidance`` (5.1, table 5.1) and ``priority-functions`` (5.2).

Run with ``wbc-studio experiment avoidance --out DIR`` and
``wbc-studio experiment priority-functions --out DIR``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from learning.optim.backends import make_backend
from learning.optim.cmaes import CMAES
from learning.optim.costs import f1, f2, f3, f4, joint_jerk
from learning.optim.fitness import GAFitness
from learning.optim.ga import GeneticAlgorithm
from learning.optim.priority import PriorityEncoding
from learning.optim.problems import ParameterProblem, PriorityProblem
from learning.optim.rollouts import Rollout, WBCParameters

from .scenarios import (
    MANUAL_PARAMETERS,
    dual_arm_step,
    panda_circle,
    rotate_object,
    rotate_object_priorities,
)

__all__ = ["avoidance", "priority_functions"]

#: GA search box for the 9 parameters of (5.7): k_p, w, v̄ (L); k_p, w, v̄ (K); k_p, d0, v̄ (A).
GA_LOWER = np.array([0.001, 0.0, 0.05, 0.001, 0.0, 0.05, 0.001, 0.05, 0.05])
GA_UPPER = np.array([3.0, 1.0, 1.0, 3.0, 1.0, 1.0, 3.0, 0.8, 1.0])


def _metric(value, unit: str, thesis=None) -> dict:
    return {"value": value, "unit": unit, "thesis": thesis}


def _plot(path: Path, draw) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = draw(plt)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def avoidance(out_dir: Path, quick: bool = False, ray_address: str | None = None) -> dict:
    """Collision avoidance in the WBC and GA-optimized parameters (5.1, figs. 5.3–5.7)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics: dict = {}
    checks: dict = {}

    # -- fig. 5.3: circle with an obstacle on the path --------------------------------
    thesis_set = WBCParameters({"hand": 1.5}, {"hand": 1.0}, {"hand": 0.5}, 0.05, 0.5, 0.5)
    firm_set = WBCParameters({"hand": 1.5}, {"hand": 1.0}, {"hand": 0.5}, 1.0, 0.2, 0.5)
    # A 0.2 m circle: about half of it lies outside the firm set's influence
    # distance (0.2 m), so fig. 5.3's "followed accurately until the end effector
    # enters the influence zone" can be measured; the thesis set's d0 = 0.5 m
    # covers all of it.
    radius = 0.2
    base_cfg = panda_circle(radius=radius)
    circle = Rollout(base_cfg)
    far = Rollout(panda_circle(radius=radius, obstacle=np.array([5.0, 5.0, 5.0])))
    free = Rollout(type(base_cfg)(base_cfg.robot, base_cfg.tasks, dt=base_cfg.dt))
    # the same ball without avoidance tasks: the distances show it is on the path
    blind = Rollout(
        type(base_cfg)(base_cfg.robot, base_cfg.tasks, dt=base_cfg.dt, obstacles=base_cfg.obstacles)
    )
    tr_thesis, tr_firm = circle.run(thesis_set), circle.run(firm_set)
    tr_far, tr_free, tr_blind = far.run(firm_set), free.run(firm_set), blind.run(firm_set)
    err = {
        k: np.linalg.norm(tr.errors["hand"][:, :3], axis=1)
        for k, tr in (("thesis", tr_thesis), ("firm", tr_firm), ("free", tr_free))
    }
    metrics["circle_min_distance_without_avoidance"] = _metric(float(tr_blind.distance.min()), "m")
    metrics["circle_start_distance"] = _metric(float(tr_firm.distance[0]), "m")
    metrics["circle_min_distance_thesis_gains"] = _metric(float(tr_thesis.distance.min()), "m")
    metrics["circle_min_distance_firm_gains"] = _metric(float(tr_firm.distance.min()), "m")
    metrics["circle_max_error_thesis_gains"] = _metric(float(err["thesis"].max()), "m")
    metrics["circle_max_error_firm_gains"] = _metric(float(err["firm"].max()), "m")
    metrics["circle_max_error_free"] = _metric(float(err["free"].max()), "m")
    outside = tr_firm.distance >= firm_set.avoid_d0
    err_outside = float(err["firm"][outside].max())
    metrics["circle_fraction_outside_influence_firm_gains"] = _metric(float(outside.mean()), "1")
    metrics["circle_max_error_outside_influence_firm_gains"] = _metric(err_outside, "m")
    checks["circle_tracked_outside_influence_zone"] = err_outside < 0.005
    free_diff = float(np.max(np.abs(tr_far.errors["hand"] - tr_free.errors["hand"])))
    metrics["circle_far_obstacle_error_change"] = _metric(free_diff, "m")
    checks["circle_obstacle_on_the_path"] = bool(tr_blind.distance.min() < 0.0)
    checks["circle_min_distance_above_1cm"] = bool(
        min(tr_firm.distance.min(), tr_thesis.distance.min()) > 0.01
    )
    checks["circle_far_obstacle_does_not_disturb"] = free_diff < 1e-9

    # -- fig. 5.4, table 5.1: GA with and without λ vs the manual set ------------------
    population, generations = (16, 3) if quick else (100, 10)
    cfg = dual_arm_step()
    history: dict = {}
    results = {}
    with make_backend(ray_address) as backend:
        for use_lambda in (True, False):
            fitness = GAFitness(use_regularizer=use_lambda)
            problem = ParameterProblem(cfg, fitness)
            ga = GeneticAlgorithm(
                GA_LOWER, GA_UPPER, population=population, generations=generations, seed=5
            )
            res = ga.maximize(problem, initial=MANUAL_PARAMETERS.to_vector()[None], backend=backend)
            results[use_lambda] = res
            history[use_lambda] = [-r.best for r in res.history]
    reg = GAFitness()
    problem = ParameterProblem(cfg, reg)
    manual_parts = reg.parts(problem.trace(MANUAL_PARAMETERS.to_vector()))
    opt_x = results[True].best_x
    opt_parts = reg.parts(problem.trace(opt_x))
    nolam_x = results[False].best_x
    nolam_parts = GAFitness(use_regularizer=False).parts(problem.trace(nolam_x))
    for label, parts in (
        ("optimized", opt_parts),
        ("manual", manual_parts),
        ("no_lambda", nolam_parts),
    ):
        thesis = {
            "optimized": (0.956, 0.600, 0.611, 0.347),
            "manual": (0.618, 0.600, 0.615, 0.314),
        }.get(label)
        for i, key in enumerate(("left", "keep", "avoid")):
            metrics[f"{label}_f_{'LKA'[i]}"] = _metric(
                parts.task_fitness[key], "1", thesis[i] if thesis else None
            )
        metrics[f"{label}_f"] = _metric(parts.fitness, "1", thesis[3] if thesis else None)
    names = ("kp_L", "w_L", "vmax_L", "kp_K", "w_K", "vmax_K", "kp_A", "d0_A", "vmax_A")
    thesis_opt = (2.651, 1.000, 0.361, 1.578, 0.919, 0.371, 0.001, 0.654, 0.768)
    for n, v, th in zip(names, opt_x, thesis_opt, strict=True):
        metrics[f"optimized_{n}"] = _metric(float(v), "", th)
    for n, v in zip(names, nolam_x, strict=True):
        metrics[f"no_lambda_{n}"] = _metric(float(v), "", 0.0 if n == "w_K" else None)
    # Which task does a GA without λ give up? Switch one task off in the manual set
    # and score it without λ: (5.8) keeps α_j (1 - f^j) of a task that is given
    # up, and a motionless task still earns f_po = S(0) (no overshoot), f^j ≈ 1/3.
    # With α_K = 0.3 > α_L = 0.2 dropping the left task costs less than dropping
    # keep whenever the others then succeed.
    plain = GAFitness(use_regularizer=False)
    for label, index in (("left", 1), ("keep", 4)):
        x = MANUAL_PARAMETERS.to_vector()
        x[index] = 0.0
        parts = plain.parts(problem.trace(x))
        metrics[f"no_lambda_f_{label}_off"] = _metric(parts.fitness, "1")
        metrics[f"no_lambda_task_fitness_{label}_off"] = _metric(parts.task_fitness[label], "1")
    metrics["ga_rollouts"] = _metric(results[True].rollouts + results[False].rollouts, "rollouts")
    checks["ga_beats_manual"] = opt_parts.fitness > manual_parts.fitness
    # Without λ the GA may give up one task entirely (5.1.6: "one task is fully
    # achieved, while the performance of another task becomes small"; there the
    # keep-pose weight went to 0, here the left one does, see above); with λ the
    # weakest task stays better served.
    nolam_reg = reg.parts(problem.trace(nolam_x))
    metrics["no_lambda_min_task_fitness"] = _metric(min(nolam_reg.task_fitness.values()), "1")
    metrics["lambda_min_task_fitness"] = _metric(min(opt_parts.task_fitness.values()), "1")
    # a given-up task keeps at most the 1/3 of f_po = S(0) (plus rounding)
    checks["no_lambda_gives_up_one_task"] = bool(min(nolam_reg.task_fitness.values()) < 0.34)
    checks["lambda_keeps_weakest_task_better"] = bool(
        min(opt_parts.task_fitness.values()) > min(nolam_reg.task_fitness.values())
    )

    # -- fig. 5.7: a moving obstacle crosses the workspace -----------------------------
    moving = Rollout(dual_arm_step(moving=True))
    tr_opt = moving.run(WBCParameters.from_vector(opt_x))
    tr_man = moving.run(MANUAL_PARAMETERS)
    for label, tr in (("optimized", tr_opt), ("manual", tr_man)):
        metrics[f"moving_min_distance_{label}"] = _metric(float(tr.distance.min()), "m")
        metrics[f"moving_mean_left_error_{label}"] = _metric(
            float(np.mean(np.linalg.norm(tr.errors["left"][:, :3], axis=1))), "m"
        )
    checks["moving_obstacle_never_touched"] = bool(tr_opt.distance.min() > 0.0)

    def draw(plt):
        fig, ax = plt.subplots(1, 3, figsize=(15, 4))
        for label, tr in (
            ("thesis gains", tr_thesis),
            ("firm gains", tr_firm),
            ("no obstacle", tr_free),
            ("no avoidance", tr_blind),
        ):
            p = tr.positions["hand"]
            ax[0].plot(p[:, 1], p[:, 2], label=label)
        ax[0].set_title("circle (y-z), fig. 5.3")
        ax[0].legend()
        for lam, h in history.items():
            ax[1].plot(h, label=f"λ {'on' if lam else 'off'}")
        ax[1].set_title("GA best fitness per generation (fig. 5.5)")
        ax[1].legend()
        ax[2].plot(tr_opt.distance, label="optimized")
        ax[2].plot(tr_man.distance, label="manual")
        ax[2].set_title("moving obstacle: min distance (m)")
        ax[2].legend()
        return fig

    _plot(out_dir / "avoidance.png", draw)
    return {"metrics": metrics, "checks": checks}


def priority_functions(out_dir: Path, quick: bool = False, ray_address: str | None = None) -> dict:
    """CMA-ES over RBF priority functions under f1–f4 (5.2, figs. 5.8, 5.9, appendix E).

    Full run: popsize 100 × 300 generations = 30,000 rollouts per cost (the thesis
    says 90,000; 100 × 300 is 30,000). ``quick``: 100 × 10 per cost.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    generations = 10 if quick else 300
    cfg = rotate_object()
    seeds = rotate_object_priorities()
    encoding = PriorityEncoding(seeds)
    params = WBCParameters(
        kp=dict.fromkeys(("left", "right", "keep"), 2.0),
        weight=dict.fromkeys(("left", "right", "keep"), 1.0),
        saturation=dict.fromkeys(("left", "right", "keep"), 0.5),
    )
    costs = {"f1": f1(), "f2": f2(), "f3": f3(), "f4": f4()}
    profiles: dict = {}
    traces: dict = {}
    metrics: dict = {}
    seed_problem = PriorityProblem(cfg, encoding, costs["f1"], params)
    z0 = np.zeros(encoding.dimension)
    profiles["seed"] = seed_problem.priorities(z0[None])[0]
    traces["seed"] = seed_problem.trace(z0)
    with make_backend(ray_address) as backend:
        for name, cost in costs.items():
            problem = PriorityProblem(cfg, encoding, cost, params)
            es = CMAES(
                sigma0=1.0,
                popsize=100,
                max_generations=generations,
                seed=1,
                checkpoint=out_dir / f"cmaes_{name}.ckpt",
            )
            res = es.minimize(problem, z0, backend)
            # Seconds summed over every (resumed) part of the run, from the checkpoint.
            metrics[f"{name}_wall_time"] = _metric(res.history[-1].seconds, "s")
            profiles[name] = problem.priorities(res.best_x[None])[0]
            traces[name] = problem.trace(res.best_x)
            metrics[f"{name}_initial_cost"] = _metric(float(cost(traces["seed"])), "")
            metrics[f"{name}_best_cost"] = _metric(res.best_cost, "")
            metrics[f"{name}_rollouts"] = _metric(res.rollouts, "rollouts", 30000)
    S = cfg.steps
    head, tail = slice(0, S // 4), slice(int(0.8 * S), S)
    tasks = ("left", "right", "keep")
    for name, P in profiles.items():
        for i, task in enumerate(tasks):
            metrics[f"{name}_mean_priority_{task}"] = _metric(float(P[i].mean()), "")
            metrics[f"{name}_end_priority_{task}"] = _metric(float(P[i, tail].mean()), "")
    # Fig. 5.9a plots "the average jerk over all joints" over time; the locked
    # finger joints never move and are left out of the average.
    moving = np.flatnonzero(np.any([np.any(tr.qd != 0.0, axis=0) for tr in traces.values()], 0))
    jerk_curve = {n: np.abs(joint_jerk(tr)[:, moving]).mean(axis=1) for n, tr in traces.items()}
    jerk_start, jerk_max = {}, {}
    for name, tr in traces.items():
        jerk_start[name] = float(jerk_curve[name][head].mean())
        jerk_max[name] = float(np.linalg.norm(joint_jerk(tr), axis=1).max())
        metrics[f"{name}_joint_mean_jerk_first_quarter"] = _metric(jerk_start[name], "rad/s^3")
        metrics[f"{name}_joint_mean_jerk_all"] = _metric(float(jerk_curve[name].mean()), "rad/s^3")
        metrics[f"{name}_max_jerk"] = _metric(jerk_max[name], "rad/s^3")
    others_start = min(jerk_start[n] for n in ("f1", "f2", "f3"))
    metrics["f4_first_quarter_jerk_ratio_to_next_lowest"] = _metric(
        jerk_start["f4"] / others_start, "1"
    )
    for i, task in enumerate(tasks):
        start = float(profiles["f4"][i, : S // 10].mean())
        metrics[f"f4_start_priority_{task}"] = _metric(start, "")
    mean = {n: P.mean(axis=1) for n, P in profiles.items()}
    checks = {
        "f1_keep_priority_highest": bool(mean["f1"][2] > max(mean["f1"][0], mean["f1"][1])),
        "f1_other_priorities_decrease": bool(
            mean["f1"][0] < mean["seed"][0] and mean["f1"][1] < mean["seed"][1]
        ),
        "f2_left_priority_rises_toward_end": bool(
            profiles["f2"][0, tail].mean() > profiles["seed"][0, tail].mean()
        ),
        # fig. 5.9a: "especially in the beginning of the movement, using f4 as cost
        # function produces significantly lower jerk" (average over the joints).
        "f4_lowest_joint_mean_jerk_first_quarter": bool(jerk_start["f4"] < others_start),
        "f4_lowest_max_jerk": bool(jerk_max["f4"] < min(jerk_max[n] for n in ("f1", "f2", "f3"))),
        "costs_improved": all(
            metrics[f"{n}_best_cost"]["value"] < metrics[f"{n}_initial_cost"]["value"]
            for n in costs
        ),
    }
    t = np.arange(S) / (S - 1)
    (out_dir / "profiles.json").write_text(
        json.dumps(
            {
                n: {task: P[i, ::10].round(4).tolist() for i, task in enumerate(tasks)}
                for n, P in profiles.items()
            }
            | {"t": t[::10].round(4).tolist()},
            indent=1,
        )
    )

    def draw(plt):
        fig, ax = plt.subplots(1, 6, figsize=(24, 3.6), sharey=False)
        for k, (name, P) in enumerate(profiles.items()):
            for i, task in enumerate(tasks):
                ax[k].plot(t, P[i], label=task)
            ax[k].set_title(f"priorities: {name}")
            ax[k].set_ylim(-0.05, 1.05)
        ax[0].legend()
        for name, curve in jerk_curve.items():
            ax[5].plot(t[1:-1], curve, label=name)
        ax[5].set_yscale("log")
        ax[5].set_title("average joint jerk, rad/s³ (fig. 5.9a)")
        ax[5].legend()
        return fig

    _plot(out_dir / "priority_functions.png", draw)
    return {"metrics": metrics, "checks": checks}
