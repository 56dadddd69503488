"""The *Optimize priorities* job: CMA-ES over RBF priority functions for one reproduction.

Chapter 5.2 on a session: the model's reproduction for a context gives the task
references (one Cartesian task per frame pair, ``root~tip``) and the seed
priorities (4.10, averaged over each pair's six variables and fitted with
normalized Gaussian RBFs, 5.10–5.11). CMA-ES then tunes the RBF parameters
against one of the costs f1–f4 (5.13–5.16) in kinematic rollouts of the real
WBC (:mod:`learning.optim`). The tracked task of the costs (*keep*) is the
first pair between two end effectors, the goal task (*left*) the first pair
rooted at the session's first task frame (world or base).
The run, its history, the optimized profiles and a side-by-side comparison of the
initial and optimized priorities in the same rollouts are stored with the session.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np
import pinocchio as pin

from sessions import Corrupt, InvalidInput, SessionStore

from .jobs import JobContext, JobKind, model_schema

COSTS = ("f1", "f2", "f3", "f4")


def check_optimize(store: SessionStore, session_id: str | None, params: dict) -> dict:
    """Validate an optimize request; attach the model file and session facts.

    Params: ``model_id``, ``context``, ``cost`` (f1–f4), ``popsize`` (4–200),
    ``generations`` (1–300), ``n_basis`` (RBFs per task, 2–30), ``steps`` (20–400).
    """
    if session_id is None:
        raise InvalidInput("session_id", "an optimize job needs a session")
    session = store.get_session(session_id)
    allowed = {
        "model_id",
        "context",
        "cost",
        "popsize",
        "generations",
        "n_basis",
        "steps",
    }
    extra = set(params) - allowed
    if extra:
        raise InvalidInput(f"params.{sorted(extra)[0]}", "unknown parameter")
    if "model_id" not in params:
        raise InvalidInput("params.model_id", "missing")
    model = store.get_model(session_id, params["model_id"])
    store.verify_file(session_id, model)  # a damaged model is a 409 naming it
    context = session.schema.validate(params.get("context", session.schema.defaults()))
    cost = params.get("cost", "f1")
    if cost not in COSTS:
        raise InvalidInput("params.cost", f"must be one of {COSTS}")
    out = {"model_id": model.id, "context": context, "cost": cost}
    for name, default, lo, hi in (
        ("popsize", 12, 4, 200),
        ("generations", 10, 1, 300),
        ("n_basis", 6, 2, 30),
        ("steps", 100, 20, 400),
    ):
        value = params.get(name, default)
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise InvalidInput(f"params.{name}", f"must be an integer in [{lo}, {hi}]")
        out[name] = value
    pairs = [f"{a}~{b}" for a, b in session.pairs]
    first = session.task_frames[0]
    keep = [f"{a}~{b}" for a, b in session.pairs if a != first]
    goal = [f"{a}~{b}" for a, b in session.pairs if a == first]
    if not keep or not goal:
        raise InvalidInput("session_id", "the costs need a relative pair and a root pair")
    out.update(
        robot=session.robot,
        pairs=pairs,
        keep=keep[0],
        goal=goal[0],
        model_file=str(store.session_dir(session_id) / model.file),
        model_sha256=model.sha256,
        duration_s=float(model.metrics.get("mean_duration_s", 5.0)),
    )
    return out


def optimization_reference(model, context: dict, steps: int):
    """The reproduction an optimization tunes, sampled at its control steps.

    Args:
        model: the fitted model.
        context: a validated context.
        steps: control steps S of the rollouts.

    Returns:
        ``(phase (S,), x (S, M), priorities (S, M))``: normalized time, the predicted
        relative poses (m, rad) and the learned priorities (4.10).
    """
    rep = model.reproduce(context)
    phase = np.linspace(0.0, 1.0, steps)
    src = rep.t / rep.t[-1]
    x = np.stack([np.interp(phase, src, rep.x[:, j]) for j in range(rep.x.shape[1])], axis=1)
    prio = np.stack(
        [np.interp(phase, src, rep.priorities[:, j]) for j in range(rep.priorities.shape[1])],
        axis=1,
    )
    return phase, x, prio


def _cost_terms(keep: str, goal: str) -> dict:
    from learning.optim import costs

    return {
        "tracking": costs.TrackingError(keep),
        "goal": costs.GoalError(goal),
        "kinetic_energy": costs.KineticEnergy(),
        "max_jerk": costs.MaxJerk(),
    }


def _costs(keep: str, goal: str) -> dict:
    from learning.optim import f1, f2, f3, f4

    return {"f1": f1(keep), "f2": f2(keep, goal), "f3": f3(keep, goal), "f4": f4(keep, goal)}


def _finite(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def trace_metrics(trace, keep: str, goal: str) -> dict:
    """What a side-by-side run reports of one rollout (units: m, rad, s).

    Returns:
        ``costs`` (f1–f4, 5.13–5.16), ``terms`` (the cost terms of 5.12: tracking of
        *keep*, goal error of *goal*, kinetic energy, max joint jerk), ``tasks`` (per
        task: mean and max position and rotation error, and the end error), and
        ``diverged``. A diverged rollout's costs are None (infinite).
    """
    tasks = {}
    for name, e in trace.errors.items():
        pos, rot = np.linalg.norm(e[:, :3], axis=1), np.linalg.norm(e[:, 3:], axis=1)
        tasks[name] = {
            "position_mean": float(pos.mean()),
            "position_max": float(pos.max()),
            "position_end": float(pos[-1]),
            "rotation_mean": float(rot.mean()),
            "rotation_max": float(rot.max()),
            "rotation_end": float(rot[-1]),
        }
    return {
        "costs": {k: _finite(c(trace)) for k, c in _costs(keep, goal).items()},
        "terms": {k: _finite(c(trace)) for k, c in _cost_terms(keep, goal).items()},
        "tasks": tasks,
        "diverged": bool(trace.diverged),
        "duration_s": float(trace.n_samples * trace.dt),
    }


def build_problem(params: dict, model):
    """The CMA-ES problem of a run: references, seed priorities, rollouts, cost.

    Args:
        params: the checked optimize parameters (see :func:`check_optimize`).
        model: the fitted model.

    Returns:
        ``(problem, phase)``: the :class:`~learning.optim.problems.PriorityProblem`
        (its seed, the learned priorities, is the origin of the parameters) and the
        normalized time of its steps.
    """
    from learning.optim import PriorityEncoding, RBFPriority
    from learning.optim.problems import PriorityProblem
    from learning.optim.rollouts import RolloutConfig, TaskReference, WBCParameters

    steps = params["steps"]
    phase, x, prio = optimization_reference(model, params["context"], steps)
    tasks, seeds = [], {}
    for k, name in enumerate(params["pairs"]):
        root, tip = name.split("~")
        block = x[:, 6 * k : 6 * k + 6]
        rotations = np.array([pin.exp3(r) for r in block[:, 3:]])
        tasks.append(TaskReference(name, root, tip, block[:, :3], rotations))
        seeds[name] = RBFPriority.fit(
            phase, prio[:, 6 * k : 6 * k + 6].mean(axis=1), params["n_basis"]
        )
    config = RolloutConfig(params["robot"], tuple(tasks), dt=params["duration_s"] / steps)
    names = params["pairs"]
    wbc = WBCParameters(
        kp=dict.fromkeys(names, 2.0),
        weight=dict.fromkeys(names, 1.0),
        saturation=dict.fromkeys(names, 0.5),
    )
    cost = _costs(params["keep"], params["goal"])[params["cost"]]
    return PriorityProblem(config, PriorityEncoding(seeds), cost, wbc), phase


def side_by_side(problem, profiles: dict[str, np.ndarray], keep: str, goal: str) -> dict:
    """Roll out priority profiles in the same conditions and report their metrics.

    Two conditions, each the same for every profile: the optimizer's own kinematic
    rollouts, and the same WBC on the MuJoCo simulation with joint servos (6.2.2),
    where the commanded motion meets the robot's dynamics.

    Args:
        problem: the run's problem (references, gains, start posture).
        profiles: label -> priorities (tasks, S).
        keep: the tracked task of the costs.
        goal: the goal task of the costs.

    Returns:
        ``{"kinematic": {label: metrics}, "physics": {label: metrics}}`` (see
        :func:`trace_metrics`).
    """
    from learning.optim.rollouts import Rollout

    config = problem.config
    # the physics rate: about 1 kHz, a whole number of steps per control period
    substeps = max(1, int(round(config.dt * 1000.0)))
    physics = dataclasses.replace(config, integrator="mujoco", physics_hz=substeps / config.dt)
    out = {}
    for label, cfg in (("kinematic", config), ("physics", physics)):
        rollout = Rollout(cfg)
        out[label] = {
            name: trace_metrics(rollout.run(problem.params, w), keep, goal)
            for name, w in profiles.items()
        }
    return out


def run_optimize(params: dict, ctx: JobContext) -> dict:
    """Job body: reproduce, seed the priorities, run CMA-ES, compare, log every generation."""
    import rerun as rr

    from learning.optim import CMAES, make_backend

    from .learn import model_from_bytes
    from .rerun_timeline import log_profiles

    data = Path(params["model_file"]).read_bytes()
    if hashlib.sha256(data).hexdigest() != params["model_sha256"]:
        raise Corrupt(f"model {params['model_id']}: its file fails its SHA-256 check (damaged)")
    model = model_from_bytes(data)
    problem, phase = build_problem(params, model)
    names = params["pairs"]
    z0 = np.zeros(problem.dimension)
    seed_cost = float(problem.cost(problem.trace(z0)))
    rec = ctx.rerun()
    generations = params["generations"]

    def on_generation(g) -> None:
        ctx.check_cancel()
        rec.set_time("generation", sequence=g.generation)
        rec.log("cmaes/best", rr.Scalars(g.best))
        rec.log("cmaes/median", rr.Scalars(g.generation_median))
        ctx.progress(
            0.05 + 0.85 * (g.generation + 1) / generations,
            f"generation {g.generation + 1}/{generations}: best {g.best:.4g}",
        )

    ctx.progress(0.05, f"seed cost {seed_cost:.4g}")
    es = CMAES(
        sigma0=1.0,
        popsize=params["popsize"],
        max_generations=generations,
        seed=0,
        callback=on_generation,
    )
    with make_backend(params.get("ray_address"), n_workers=1) as backend:
        result = es.minimize(problem, z0, backend)
    best_x, best_cost = result.best_x, float(result.best_cost)
    # CMA-ES samples around the seed but never evaluates it: when no candidate beats
    # it (in the single rollout the side-by-side run repeats), the learned priorities
    # are the answer, never a worse profile.
    seed_kept = not float(problem.cost(problem.trace(best_x))) < seed_cost
    if seed_kept:
        best_x, best_cost = z0, seed_cost
    profiles = problem.priorities(best_x[None])[0]
    seed_profiles = problem.priorities(z0[None])[0]
    ctx.check_cancel()
    ctx.progress(0.92, "side-by-side: initial and optimized priorities in the same rollouts")
    comparison = side_by_side(
        problem, {"initial": seed_profiles, "optimized": profiles}, params["keep"], params["goal"]
    )
    curves = {}
    for j, name in enumerate(names):
        curves[f"priorities/{name}/seed"] = seed_profiles[j]
        curves[f"priorities/{name}/optimized"] = profiles[j]
    log_profiles(rec, phase * params["duration_s"], curves)
    return {
        "config": {
            k: params[k]
            for k in ("model_id", "context", "cost", "popsize", "generations", "n_basis", "steps")
        },
        "seed_cost": seed_cost,
        "best_cost": best_cost,
        "seed_kept": seed_kept,
        "rollouts": int(result.rollouts),
        "stopped": result.stopped,
        "history": [
            {"generation": g.generation, "best": g.best, "median": g.generation_median}
            for g in result.history
        ],
        "tasks": names,
        "keep": params["keep"],
        "goal": params["goal"],
        "duration_s": params["duration_s"],
        "phase": phase.tolist(),
        "seed_priorities": seed_profiles.tolist(),
        "priorities": profiles.tolist(),
        "comparison": comparison,
    }


def finish_optimize(store: SessionStore, job, result: dict) -> dict:
    """Store the run with the session; the job keeps the summary."""
    run = store.add_optimization_run(
        job.session_id, result["config"], result, model_id=result["config"]["model_id"]
    )
    keys = ("seed_cost", "best_cost", "seed_kept", "rollouts", "stopped", "tasks")
    summary = {k: result[k] for k in keys}
    return {**summary, "optimization_run_id": run.id}


OPTIMIZE = JobKind(
    "server.optimize:run_optimize",
    finish=finish_optimize,
    check=check_optimize,
    params_schema=model_schema("server.schemas:OptimizeIn"),
    needs_session=True,
)
