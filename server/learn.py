"""The bridge between the session store and :mod:`learning`: fit jobs and reproductions.

Stored demonstrations are :class:`sessions.DemoArrays`; the learning code takes
:class:`learning.demonstration.Demonstration` with the poses of all pairs side by
side, and a :class:`learning.context.ContextSchema`. Fitted models are saved with
:mod:`learning.persistence` (arrays and JSON only) and stored as the session's
model files.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from learning.context import ContextSchema
from learning.demonstration import Demonstration
from sessions import Corrupt, DemoArrays, InvalidInput, SessionStore, read_parquet

from .jobs import JobContext, JobKind, model_schema

MODEL_KINDS = ("gmr", "promp")
MAX_GRID = 64


def default_hyperparameters(kind: str, n_pairs: int | None = None) -> dict:
    """Return the hyper-parameters a fit uses where the request names none.

    They are :mod:`learning.models.presets`: the classes' own defaults (one
    50-component mixture over all variables) fit noise on a session's handful of
    demonstrations. A session of one frame pair (an arm's base and hand) has nothing
    to factorize per pair: its GMR is the joint one.
    """
    from learning.models.presets import GMR_DEFAULTS, PROMP_DEFAULTS

    hyper = dict(GMR_DEFAULTS if kind == "gmr" else PROMP_DEFAULTS)
    if n_pairs == 1 and hyper.get("factorize") == "pair":
        hyper["factorize"] = "joint"
    return hyper


def to_demonstration(arrays: DemoArrays, frames: list[str], context: dict, label: str = ""):
    """Return the learning package's demonstration for stored arrays."""
    n = arrays.n_samples
    return Demonstration(
        t=arrays.t,
        q=arrays.q,
        v=arrays.qd,
        frames=list(frames),
        poses=arrays.poses.reshape(n, -1),
        twists=arrays.twists.reshape(n, -1),
        context=dict(context),
        label=label,
    )


def model_to_bytes(model) -> bytes:
    """Serialize a fitted model with :func:`learning.persistence.save`."""
    from learning import persistence

    fd, tmp = tempfile.mkstemp(suffix=".npz")
    os.close(fd)
    try:
        persistence.save(model, tmp)
        return Path(tmp).read_bytes()
    finally:
        Path(tmp).unlink(missing_ok=True)


def model_from_bytes(data: bytes):
    """Load a model file's bytes with :func:`learning.persistence.load`."""
    from learning import persistence

    fd, tmp = tempfile.mkstemp(suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        return persistence.load(tmp)
    finally:
        Path(tmp).unlink(missing_ok=True)


def validate_model_file(data: bytes, ext: str) -> None:
    """Import check of a model file: it must load as a learning model."""
    if ext != "npz":
        raise ValueError(f"model files are .npz, got .{ext}")
    model_from_bytes(data)


def _model_class(kind: str):
    from learning import persistence

    return persistence.KINDS[kind]


# -- the fit job -----------------------------------------------------------------------
#: resource bounds of a studio fit, beyond what the model classes accept: a request
#: must not start a job that allocates a million components or runs EM for hours
FIT_LIMITS = {"n_components": 200, "max_iter": 10_000, "n_init": 20, "n_basis": 200}


def check_hyperparameter_values(
    kind: str,
    hyper: dict,
    prefix: str,
    n_pairs: int,
    only: str | None = None,
    index: int | None = None,
) -> None:
    """Check a fit's hyper-parameters before a job is queued (the model class's constraints).

    Args:
        kind: ``gmr`` or ``promp``.
        hyper: name -> value (the presets merged with the request's).
        prefix: the field the names go under (``params.hyperparameters``, ``params.grid``).
        n_pairs: frame pairs of the session (``factorize="pair"`` needs several).
        only: check this name only (a grid value).
        index: the grid value's place in its list (named in the field).

    Raises:
        InvalidInput: field ``<prefix>.<name>`` (``.<index>`` for a grid value).
    """
    from learning.models.hyperparameters import HyperparameterError, check_hyperparameters

    def field(name: str) -> str:
        return f"{prefix}.{name}" + ("" if index is None else f".{index}")

    checked = hyper if only is None else {only: hyper[only]}
    try:
        check_hyperparameters(_model_class(kind), checked)
    except HyperparameterError as exc:
        raise InvalidInput(field(exc.name), exc.reason) from None
    for name, value in checked.items():
        limit = FIT_LIMITS.get(name)
        if limit is not None and isinstance(value, int) and value > limit:
            raise InvalidInput(field(name), f"at most {limit} in the studio, got {value}")
    # a per-pair mixture runs Algorithm 1 per pair: several pairs, autonomous mode
    if kind == "gmr" and hyper.get("factorize") == "pair" and only in (None, "factorize", "mode"):
        blamed = field("factorize" if only is None else only)
        if n_pairs < 2:
            raise InvalidInput(blamed, "factorize='pair' needs a session of several frame pairs")
        if hyper.get("mode", "autonomous") != "autonomous":
            raise InvalidInput(blamed, "factorize='pair' needs mode='autonomous'")


def model_kinds(n_pairs: int) -> list[dict]:
    """The model kinds a session can fit and their hyper-parameters (for the Fit dialog).

    Args:
        n_pairs: frame pairs of the session (the defaults depend on it).

    Returns:
        ``[{"kind", "hyperparameters": [...]}]`` with the studio's defaults
        (:func:`learning.models.hyperparameters.describe_hyperparameters`).
    """
    from learning.models.hyperparameters import describe_hyperparameters

    out = []
    for kind in MODEL_KINDS:
        defaults = default_hyperparameters(kind, n_pairs)
        rows = describe_hyperparameters(_model_class(kind), defaults)
        for row in rows:
            row["preset"] = row["name"] in defaults
            if row["name"] in FIT_LIMITS and row.get("high") is None:
                row["high"], row["closed"] = FIT_LIMITS[row["name"]], "both"
        out.append({"kind": kind, "hyperparameters": rows})
    return out


def check_fit(store: SessionStore, session_id: str | None, params: dict) -> dict:
    """Validate a fit request and attach what the job process needs (files, schema).

    Params: ``model`` (``"gmr"`` or ``"promp"``), ``hyperparameters`` (fixed values),
    ``grid`` (``{name: [values]}``, searched by leave-one-context-out
    cross-validation), ``n_samples`` (resampling, 20–1000), ``demonstrations``
    (ids; all by default).
    """
    if session_id is None:
        raise InvalidInput("session_id", "a fit job needs a session")
    session = store.get_session(session_id)
    allowed = {"model", "hyperparameters", "grid", "n_samples", "demonstrations"}
    extra = set(params) - allowed
    if extra:
        raise InvalidInput(f"params.{sorted(extra)[0]}", "unknown parameter")
    kind = params.get("model", "gmr")
    if kind not in MODEL_KINDS:
        raise InvalidInput("params.model", f"must be one of {MODEL_KINDS}")
    hyper = params.get("hyperparameters", {})
    grid = params.get("grid", {})
    n = len(session.task_frames)
    n_pairs = n * (n - 1) // 2
    if isinstance(hyper, dict):
        hyper = {**default_hyperparameters(kind, n_pairs), **hyper}
    for field, d in (("hyperparameters", hyper), ("grid", grid)):
        if not isinstance(d, dict):
            raise InvalidInput(f"params.{field}", "must be an object")
    check_hyperparameter_values(kind, hyper, "params.hyperparameters", n_pairs)
    names = set(_model_class(kind)().get_params())
    for key in grid:
        if key not in names:
            raise InvalidInput(f"params.grid.{key}", f"not a hyper-parameter of {kind}")
    size = 1
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise InvalidInput(f"params.grid.{key}", "needs a non-empty list of values")
        for i, value in enumerate(values):
            check_hyperparameter_values(kind, {**hyper, key: value}, "params.grid", n_pairs, key, i)
        size *= len(values)
    if size > MAX_GRID:
        raise InvalidInput("params.grid", f"{size} combinations; at most {MAX_GRID}")
    n_samples = params.get("n_samples", 100)
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or not 20 <= n_samples <= 1000:
        raise InvalidInput("params.n_samples", "must be an integer in [20, 1000]")
    demos = store.list_demonstrations(session_id)
    wanted = params.get("demonstrations")
    if wanted is not None:
        known = {d.id: d for d in demos}
        for did in wanted:
            if did not in known:
                raise InvalidInput("params.demonstrations", f"unknown demonstration {did!r}")
        demos = [known[d] for d in wanted]
    if len(demos) < 2:
        raise InvalidInput("params.demonstrations", "a fit needs at least two demonstrations")
    contexts = {tuple(sorted(d.context.items())) for d in demos}
    if grid and len(contexts) < 2:
        raise InvalidInput("params.grid", "cross-validation needs demonstrations of 2+ contexts")
    damaged = []
    for d in demos:  # damaged files are refused here, each named (409), not in the job
        try:
            store.verify_file(session_id, d)
        except Corrupt as exc:
            damaged.append(str(exc))
    if damaged:
        raise Corrupt("; ".join(damaged))
    base = store.session_dir(session_id)
    return {
        "model": kind,
        "hyperparameters": hyper,
        "grid": grid,
        "n_samples": n_samples,
        "demonstrations": [d.id for d in demos],
        "files": [str(base / d.file) for d in demos],
        "sha256": [d.sha256 for d in demos],
        "contexts": [d.context for d in demos],
        "labels": [d.label for d in demos],
        "frames": session.task_frames,
        "schema": session.context_schema,
    }


def _verified(path: str, digest: str, demo_id: str) -> bytes:
    """A demonstration file's bytes, checked against its SHA-256 as the job reads it."""
    try:
        data = Path(path).read_bytes()
    except OSError:
        raise Corrupt(f"demonstration {demo_id}: its file is missing") from None
    if hashlib.sha256(data).hexdigest() != digest:
        raise Corrupt(f"demonstration {demo_id}: its file fails its SHA-256 check (damaged)")
    return data


def run_fit(params: dict, ctx: JobContext) -> dict:
    """Job body: preprocess, grid-search (optional), fit, log to rerun, return the model."""
    import rerun as rr

    from learning.preprocessing import prepare
    from learning.selection import grid_search

    from .rerun_timeline import log_profiles

    schema = ContextSchema.from_list(params["schema"])
    demos = [
        to_demonstration(read_parquet(_verified(f, digest, did)), params["frames"], c, lab)
        for f, digest, did, c, lab in zip(
            params["files"],
            params["sha256"],
            params["demonstrations"],
            params["contexts"],
            params["labels"],
            strict=True,
        )
    ]
    ctx.progress(0.02, f"preprocessing {len(demos)} demonstrations")
    data = prepare(demos, schema, params["n_samples"])
    cls = _model_class(params["model"])
    model = cls(**params["hyperparameters"])
    rec = ctx.rerun()
    search = None
    if params["grid"]:

        def progress(done: int, total: int, message: str) -> None:
            ctx.check_cancel()
            ctx.progress(0.05 + 0.85 * done / total, message)
            rec.set_time("fold", sequence=done)

        model.schema_ = schema
        start = time.perf_counter()
        search = grid_search(model, params["grid"], data, n_jobs=1, progress=progress)
        fit_time = time.perf_counter() - start
        for i, cand in enumerate(search.candidates):
            rec.set_time("candidate", sequence=i)
            rec.log("cv/mae_mean", rr.Scalars(cand["mean"]))
        model = search.best_model
    else:
        ctx.check_cancel()
        ctx.progress(0.3, "fitting")
        model.schema_, model.names_ = schema, list(data.names)
        start = time.perf_counter()
        model.fit_set(data)
        fit_time = time.perf_counter() - start
    ctx.check_cancel()
    ctx.progress(0.9, "model card: leave-one-context-out score and baselines")
    card = model_card(model, data, params["demonstrations"], fit_time_s=fit_time)
    ctx.progress(0.92, "reproducing the demonstrated contexts")
    errors = []
    for group in data.context_groups():
        held = data.subset(group)
        ref = held.x.mean(axis=0)
        rep = model.reproduce(held.kappa[0], x0=ref[0])
        label = held.labels[0] or f"context {len(errors)}"
        n = min(len(rep.x), len(ref))
        errors.append(float(np.mean(np.abs(rep.x[:n] - ref[:n]))))
        # on the time timeline (s), scaled by the held demonstrations' mean duration
        span = float(np.mean(held.durations)) if len(held.durations) else float(rep.t[n - 1])
        times = rep.t[:n] / max(float(rep.t[n - 1]), 1e-9) * span
        curves = {}
        for j, name in enumerate(data.names[:6]):
            curves[f"reproduction/{label}/{name}/model"] = rep.x[:n, j]
            curves[f"reproduction/{label}/{name}/demos"] = ref[:n, j]
            curves[f"priorities/{label}/{name}"] = rep.priorities[:n, j]
        log_profiles(rec, times, curves)
    ctx.progress(0.98, "saving")
    metrics = {
        "train_mae": float(np.mean(errors)),
        "mean_duration_s": float(np.mean(data.durations)),
        "n_demonstrations": len(demos),
        "n_contexts": len(data.context_groups()),
    }
    if search is not None:
        metrics["cv_mae"] = search.best_score
    if card.score is not None:
        metrics["loco_mae"] = card.score
    metrics["card"] = card.to_dict()
    return {
        "kind": params["model"],
        "hyperparameters": {k: v for k, v in model.get_params().items() if _jsonable(v)},
        "metrics": metrics,
        "candidates": search.candidates if search else [],
        "demonstrations": params["demonstrations"],
        "files": {"model.npz": model_to_bytes(model)},
    }


def model_card(model, data, demonstrations, fit_time_s: float | None = None):
    """Return the model card of a fitted model (:func:`learning.evaluation.evaluate`).

    With a one-context session there is no leave-one-context-out score; the card says so.
    """
    from learning.evaluation import evaluate

    return evaluate(model, data, demonstrations, fit_time_s=fit_time_s)


def _jsonable(v) -> bool:
    return (
        v is None or isinstance(v, str | bool | int) or (isinstance(v, float) and math.isfinite(v))
    )


def finish_fit(store: SessionStore, job, result: dict) -> dict:
    """Store the fitted model in the session; return the job's result without the bytes."""
    files = result.pop("files")
    info = store.add_model(
        job.session_id,
        result["kind"],
        files["model.npz"],
        ext="npz",
        hyperparameters=result["hyperparameters"],
        metrics=result["metrics"],
        demonstrations=result["demonstrations"],
    )
    return {**result, "model_id": info.id}


FIT = JobKind(
    "server.learn:run_fit",
    finish=finish_fit,
    check=check_fit,
    params_schema=model_schema("server.schemas:FitIn"),
    needs_session=True,
)


# -- reproduction ----------------------------------------------------------------------
class ModelCache:
    """Loaded models by (session, model id), so reproductions do not reload the file."""

    def __init__(self, store: SessionStore):
        self.store = store
        self._lock = threading.Lock()
        self._load = functools.lru_cache(maxsize=16)(self._load_uncached)

    def _load_uncached(self, session_id: str, model_id: str):
        return model_from_bytes(self.store.model_bytes(session_id, model_id))

    def get(self, session_id: str, model_id: str):
        """Return the fitted model."""
        self.store.get_model(session_id, model_id)
        with self._lock:
            return self._load(session_id, model_id)


def reproduce(
    store: SessionStore,
    cache: ModelCache,
    session_id: str,
    model_id: str,
    context: dict,
    x0: np.ndarray | None = None,
    horizon: float = 1.25,
) -> dict:
    """Reproduce a model for a context: predicted constraints and priorities.

    Args:
        store: the store.
        cache: loaded models.
        session_id: the session.
        model_id: the model.
        context: context values.
        x0: start pose of the constraints (default: the start predicted for the context).
        horizon: length of the rollout in demonstrated horizons; past 1 the goal
            attractor of the model holds the goal.

    Returns:
        ``{"t": phase (n+1,), "names": M names, "x": (n+1, M), "priorities": (n+1, M),
        "goal": (M,), "reached": index, "duration_s": demonstrated mean duration}``.
    """
    session = store.get_session(session_id)
    context = session.schema.validate(context)
    info = store.get_model(session_id, model_id)
    model = cache.get(session_id, model_id)
    try:
        if hasattr(model, "rollout"):  # an autonomous system: run it past the horizon
            if x0 is None:
                x0 = model.predict_start(context)
            n_steps = int(round(horizon * model.horizon_ / model.dt_))
            rep = model.rollout(np.asarray(x0, dtype=float), context, n_steps=n_steps)
        else:
            horizon = 1.0
            rep = model.reproduce(context, x0=x0)
    except ValueError as exc:
        raise InvalidInput("context", str(exc)) from None
    return {
        "t": rep.t.tolist(),
        "names": list(model.names_),
        "x": rep.x.tolist(),
        "priorities": rep.priorities.tolist(),
        "goal": rep.goal.tolist(),
        "reached": int(rep.reached),
        "duration_s": horizon * float(info.metrics.get("mean_duration_s", 5.0)),
        "context": context,  # validated: the scene draws the demonstrations nearest it
    }
