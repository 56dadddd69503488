"""The *Optimize priorities* job: CMA-ES over RBF priority functions for one reproduction.

Chapter 5.2 on a session: the model's reproduction for a context gives the task
references (one Cartesian task per frame pair, ``root~tip``) and the seed
priorities (4.10, averaged over each pair's six variables and fitted with
normalized Gaussian RBFs, 5.10–5.11). CMA-ES then tunes the RBF parameters
against one of the costs f1–f4 (5.13–5.16) in kinematic rollouts of the real
WBC (:mod:`learning.optim`). The tracked task of the costs (*keep*) is the
first pair between two end effectors, the goal task (*left*) the first pair
rooted at the session's first task frame (world or base).
The run, its history and the optimized profiles are stored with the session.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pinocchio as pin

from sessions import Corrupt, InvalidInput, SessionStore

from .jobs import JobContext, JobKind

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


def run_optimize(params: dict, ctx: JobContext) -> dict:
    """Job body: reproduce, seed the priorities, run CMA-ES, log every generation."""
    import rerun as rr

    from learning.optim import CMAES, PriorityEncoding, RBFPriority, f1, f2, f3, f4, make_backend
    from learning.optim.problems import PriorityProblem
    from learning.optim.rollouts import RolloutConfig, TaskReference, WBCParameters

    from .learn import model_from_bytes

    data = Path(params["model_file"]).read_bytes()
    if hashlib.sha256(data).hexdigest() != params["model_sha256"]:
        raise Corrupt(f"model {params['model_id']}: its file fails its SHA-256 check (damaged)")
    model = model_from_bytes(data)
    rep = model.reproduce(params["context"])
    steps = params["steps"]
    phase = np.linspace(0.0, 1.0, steps)
    src = rep.t / rep.t[-1]
    x = np.stack([np.interp(phase, src, rep.x[:, j]) for j in range(rep.x.shape[1])], axis=1)
    prio = np.stack(
        [np.interp(phase, src, rep.priorities[:, j]) for j in range(rep.priorities.shape[1])],
        axis=1,
    )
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
    encoding = PriorityEncoding(seeds)
    names = params["pairs"]
    wbc = WBCParameters(
        kp=dict.fromkeys(names, 2.0),
        weight=dict.fromkeys(names, 1.0),
        saturation=dict.fromkeys(names, 0.5),
    )
    keep, goal = params["keep"], params["goal"]
    cost = {"f1": f1(keep), "f2": f2(keep, goal), "f3": f3(keep, goal), "f4": f4(keep, goal)}[
        params["cost"]
    ]
    problem = PriorityProblem(config, encoding, cost, wbc)
    z0 = np.zeros(encoding.dimension)
    seed_cost = float(cost(problem.trace(z0)))
    rec = ctx.rerun()
    generations = params["generations"]

    def on_generation(g) -> None:
        ctx.check_cancel()
        rec.set_time("generation", sequence=g.generation)
        rec.log("cmaes/best", rr.Scalars(g.best))
        rec.log("cmaes/median", rr.Scalars(g.generation_median))
        ctx.progress(
            0.05 + 0.9 * (g.generation + 1) / generations,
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
    profiles = problem.priorities(result.best_x[None])[0]
    seed_profiles = problem.priorities(z0[None])[0]
    for k in range(0, steps, max(1, steps // 50)):
        rec.set_time("phase", duration=float(phase[k]))
        for j, name in enumerate(names):
            rec.log(f"priorities/{name}/seed", rr.Scalars(seed_profiles[j, k]))
            rec.log(f"priorities/{name}/optimized", rr.Scalars(profiles[j, k]))
    return {
        "config": {
            k: params[k]
            for k in ("model_id", "context", "cost", "popsize", "generations", "n_basis", "steps")
        },
        "seed_cost": seed_cost,
        "best_cost": float(result.best_cost),
        "rollouts": int(result.rollouts),
        "stopped": result.stopped,
        "history": [
            {"generation": g.generation, "best": g.best, "median": g.generation_median}
            for g in result.history
        ],
        "tasks": names,
        "phase": phase.tolist(),
        "seed_priorities": seed_profiles.tolist(),
        "priorities": profiles.tolist(),
    }


def finish_optimize(store: SessionStore, job, result: dict) -> dict:
    """Store the run with the session; the job keeps the summary."""
    run = store.add_optimization_run(
        job.session_id, result["config"], result, model_id=result["config"]["model_id"]
    )
    summary = {k: result[k] for k in ("seed_cost", "best_cost", "rollouts", "stopped", "tasks")}
    return {**summary, "optimization_run_id": run.id}


def optimize_params_schema() -> dict:
    """The JSON schema of an optimize job's parameters (what :func:`check_optimize` accepts)."""
    from .schemas import OptimizeIn

    return OptimizeIn.model_json_schema()


OPTIMIZE = JobKind(
    "server.optimize:run_optimize",
    finish=finish_optimize,
    check=check_optimize,
    params_schema=optimize_params_schema,
    needs_session=True,
)
