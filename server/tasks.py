"""The studio's job kinds: what runs in the job processes, and how results are stored."""

from __future__ import annotations

from sessions import InvalidInput, SessionStore

from .jobs import JobContext, JobKind
from .learn import FIT
from .optimize import COMPARE, OPTIMIZE


def run_experiment(params: dict, ctx: JobContext) -> dict:
    """Job body: run a registered thesis experiment into the job's work folder."""
    import inspect

    import experiments

    ctx.progress(0.0, f"experiment {params['name']}")
    func = experiments.get(params["name"])
    kwargs = {"quick": params.get("quick", True)}
    if params.get("ray_address") and "ray_address" in inspect.signature(func).parameters:
        kwargs["ray_address"] = params["ray_address"]
    report = func(ctx.work_dir, **kwargs)
    ctx.progress(1.0, "done")
    return {
        "experiment": params["name"],
        "metrics": report["metrics"],
        "checks": report["checks"],
        "out_dir": str(ctx.work_dir),
    }


def check_experiment(store: SessionStore, session_id: str | None, params: dict) -> dict:
    """Validate the parameters of an experiment job."""
    import experiments

    name = params.get("name")
    if name not in experiments.EXPERIMENTS:
        known = sorted(experiments.EXPERIMENTS)
        raise InvalidInput("params.name", f"unknown experiment {name!r}; known: {known}")
    quick = params.get("quick", True)
    if not isinstance(quick, bool):
        raise InvalidInput("params.quick", "must be true or false")
    extra = set(params) - {"name", "quick"}
    if extra:
        raise InvalidInput(f"params.{sorted(extra)[0]}", "unknown parameter")
    return {"name": name, "quick": quick}


def experiment_params_schema() -> dict:
    """The JSON schema of an experiment job's parameters (what :func:`check_experiment` accepts)."""
    import experiments

    return {
        "type": "object",
        "properties": {
            "name": {"enum": sorted(experiments.EXPERIMENTS), "description": "the experiment"},
            "quick": {"type": "boolean", "default": True, "description": "the short variant"},
        },
        "required": ["name"],
        "additionalProperties": False,
    }


JOB_KINDS: dict[str, JobKind] = {
    "fit": FIT,
    "optimize": OPTIMIZE,
    "compare": COMPARE,
    "experiment": JobKind(
        "server.tasks:run_experiment",
        check=check_experiment,
        params_schema=experiment_params_schema,
    ),
}
