"""Shared pieces of the chapter-4 experiments: data, models, metrics, plots.

Every experiment draws its demonstrations from the scripted demonstrator
(:func:`learning.demonstrator.generate`, cached on disk), preprocesses them to
S = 200 samples (4.4.2), fits models and scores the mean absolute error (MAE)
of the position variables (m) between a reproduction and the mean of the
held-out demonstrations, as in section 4.5.3.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from learning.demonstration import Demonstration
from learning.demonstrator import family, generate
from learning.lifetime import one_thread_environment
from learning.models.gmr_policy import GMRPolicy
from learning.models.presets import REPRODUCTION
from learning.models.promp import ProMPPolicy
from learning.preprocessing import TrajectorySet, prepare

__all__ = [
    "REPRODUCTION",
    "SEED",
    "fit_contexts",
    "gmr_model",
    "load_set",
    "metric",
    "position_columns",
    "promp_model",
    "reproduce_contexts",
]

#: master seed of all generated demonstrations
SEED = 0
#: samples per demonstration after resampling (thesis S = 200)
S = 200
#: samples per demonstration the models are fitted on (every 4th of S)
FIT_S = 50
# The evidence behind learning.models.presets.REPRODUCTION, on these experiments:
# With one mixture over all 36 + C dimensions and reg_covar = 1e-3 the velocity
# predicted at the states of an unseen demonstration was off by more than the speed
# itself (start poses: 7 cm MAE against 1.3 cm for the mean of the training demos).
# reg_covar was compared at 0.05, 0.1, 0.2, 0.3 and 1 on these experiments: below 0.1
# start poses and learning curves suffer (regression noise), above 0.2 the per-pair
# mixtures blend the single-arm anticlockwise turns away (direction at 0.45 m).
# Contexts are compared in the metric learned from the demonstrations
# (``context_metric="relevance"``, learning.models.context_metric): z-scored, the
# unseen "anticlockwise, both arms" contexts followed the clockwise demonstrations of
# the same width (direction MAE 4.8-5.8 cm at 0.30-0.40 m, 0.6-0.9 cm to clockwise);
# in the learned metric the left hand ignores what the right arm does and reproduces
# its anticlockwise turn (1.3-2.5 cm, 4.8-6.8 cm to clockwise). Interpolating over
# the width alone it is a little less sharp: leave-one-context-out over R11-R25
# 0.65 cm against 0.51 cm, size 0.47 against 0.32 cm (full data, 2026-12-15).


def single_threaded(run: Callable[..., dict]) -> Callable[..., dict]:
    """Run an experiment with one BLAS/OpenMP thread per process.

    The mixture fits are many small dense problems: with a thread pool per
    process on a shared 2-core machine they run up to 100x slower than on one
    thread.
    """

    @functools.wraps(run)
    def wrapper(*args: Any, **kwargs: Any) -> dict:
        from threadpoolctl import threadpool_limits

        # Worker processes (grid search) read the environment when they import numpy.
        with one_thread_environment(), threadpool_limits(limits=1):
            return run(*args, **kwargs)

    return wrapper


def thin(data: TrajectorySet, n_samples: int = FIT_S) -> TrajectorySet:
    """Return ``data`` on ``n_samples`` of its time grid (models fit faster, same span)."""
    idx = np.unique(np.round(np.linspace(0, len(data.t) - 1, n_samples)).astype(int))
    return TrajectorySet(
        t=data.t[idx],
        x=data.x[:, idx],
        v=data.v[:, idx],
        twists=data.twists[:, idx],
        kappa=data.kappa,
        contexts=data.contexts,
        labels=data.labels,
        durations=data.durations,
        names=data.names,
    )


def metric(value: float, unit: str, thesis: float | str | None = None) -> dict[str, Any]:
    """Return one metric entry of ``report.json``."""
    return {"value": float(value), "unit": unit, "thesis": thesis}


def load_set(
    family_name: str,
    contexts: Sequence[str],
    n: int,
    n_samples: int = S,
) -> tuple[TrajectorySet, dict[str, np.ndarray]]:
    """Return the preprocessed demonstrations of ``contexts`` and each context's indices."""
    fam = family(family_name)
    by_ctx = generate(family_name, contexts, n=n, seed=SEED)
    demos: list[Demonstration] = []
    index: dict[str, np.ndarray] = {}
    for c in contexts:
        index[c] = np.arange(len(demos), len(demos) + len(by_ctx[c]))
        demos.extend(by_ctx[c])
    data = prepare(demos, fam.schema, n_samples)
    return data, index


def position_columns(names: Sequence[str], pairs: Sequence[str] | None = None) -> np.ndarray:
    """Indices of the x, y, z variables (optionally only of the given ``root-tip`` pairs)."""
    out = []
    for i, n in enumerate(names):
        pair, var = n.split("/")
        if var in ("x", "y", "z") and (pairs is None or pair in pairs):
            out.append(i)
    return np.array(out, dtype=int)


def gmr_model(**params: Any) -> GMRPolicy:
    """GMR policy with the hyper-parameters used by the experiments (section 4.5)."""
    base = dict(n_components=10, context_reg=0.3, max_iter=200, random_state=0)
    base.update(params)
    return GMRPolicy(**base)


def promp_model(**params: Any) -> ProMPPolicy:
    """ProMP policy with the hyper-parameters used by the experiments (section 4.6)."""
    base = dict(n_basis=15, n_components=3, context_reg=0.3, random_state=0)
    base.update(params)
    return ProMPPolicy(**base)


def mae(x: np.ndarray, ref: np.ndarray, columns: np.ndarray) -> float:
    """Mean absolute error over samples and ``columns`` (resampling ``x`` to ``ref``'s length)."""
    if len(x) != len(ref):
        grid = np.linspace(0.0, 1.0, len(x))
        t = np.linspace(0.0, 1.0, len(ref))
        x = np.stack([np.interp(t, grid, x[:, j]) for j in range(x.shape[1])], axis=1)
    return float(np.mean(np.abs(x[:, columns] - ref[:, columns])))


def reproduce_context(model, data: TrajectorySet, idx: np.ndarray):
    """Reproduce the context of demonstrations ``idx`` from their mean start pose."""
    ref = data.x[idx].mean(axis=0)
    return model.reproduce(data.kappa[idx[0]], x0=ref[0]), ref


def fit_contexts(
    model, data: TrajectorySet, index: Mapping[str, np.ndarray], contexts: Sequence[str]
):
    """Fit ``model`` on the demonstrations of ``contexts`` (thinned to FIT_S); return it."""
    train = np.concatenate([index[c] for c in contexts])
    return model.fit_set(thin(data.subset(train)))


def reproduce_contexts(
    model,
    data: TrajectorySet,
    index: Mapping[str, np.ndarray],
    contexts: Sequence[str],
    columns: np.ndarray,
):
    """Reproduce each context from its mean start; return ``(MAE per context, x per context)``."""
    errors, reps = {}, {}
    for c in contexts:
        rep, ref = reproduce_context(model, data, index[c])
        errors[c] = mae(rep.x, ref, columns)
        reps[c] = rep.x
    return errors, reps


def plot_contexts(
    out_dir: Path,
    name: str,
    title: str,
    data: TrajectorySet,
    index: Mapping[str, np.ndarray],
    reproductions: Mapping[str, np.ndarray],
    pairs: Sequence[str],
) -> str:
    """Write fig. 4.6-style x/y/z plots of ``reproductions`` over their contexts' means."""
    fig, axes = figure(1, 3, (12, 3.2))
    plot_positions(axes[0], data, {c: index[c] for c in reproductions}, reproductions, pairs)
    axes[0][0].set_title(title)
    return save(fig, out_dir, name)


def figure(rows: int = 1, cols: int = 1, size: tuple[float, float] | None = None):
    """Return a matplotlib figure and axes on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, figsize=size or (4.2 * cols, 3.0 * rows), squeeze=False)
    return fig, axes


def save(fig, out_dir: Path, name: str) -> str:
    """Write ``fig`` as ``out_dir/name`` (PNG) and close it; return the file name."""
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def plot_positions(
    axes,
    data: TrajectorySet,
    groups: Mapping[str, np.ndarray],
    reproductions: Mapping[str, np.ndarray],
    pairs: Sequence[str],
    colors: Sequence[str] = ("tab:blue", "tab:green"),
) -> None:
    """Plot x/y/z (one axis each) of ``pairs``: demonstration means grey, reproductions dashed."""
    t = data.t
    for k, var in enumerate("xyz"):
        ax = axes[k]
        for pi, pair in enumerate(pairs):
            j = data.names.index(f"{pair}/{var}")
            for idx in groups.values():
                ax.plot(t, data.x[idx, :, j].mean(axis=0), color="0.6", lw=2.5)
            for x in reproductions.values():
                ax.plot(
                    np.linspace(0, 1, len(x)), x[:, j], "--", color=colors[pi % len(colors)], lw=1.2
                )
        ax.set_xlabel("t (normalized)")
        ax.set_ylabel(f"{var} (m)")
