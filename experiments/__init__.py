"""Research beside the product: the thesis reproductions and the peer benchmarks.

``chapter4``, ``chapter5`` and ``chapter6`` reproduce the thesis experiments;
``bench`` times the project against its peers (``wbc-studio bench NAME``). Only the
CLI's ``experiment`` and ``bench`` commands and the ``experiment`` job kind import this
package; no product module does.

The registry below lists the experiments of ``wbc-studio experiment NAME --out DIR``.

Each entry names a function ``run(out_dir: pathlib.Path, quick: bool = False) -> dict``
that writes its plots into ``out_dir`` and returns ``{"metrics": {METRIC: {"value",
"unit", "thesis"}}, "checks": {CHECK: bool}}``. The CLI adds the experiment name,
writes ``out_dir/report.json`` and exits non-zero when a check fails.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

#: experiment name -> "module:function"; imported only when asked for.
EXPERIMENTS: dict[str, str] = {
    "avoidance": "experiments.chapter5.optimization:avoidance",
    "priority-functions": "experiments.chapter5.optimization:priority_functions",
    "hybrid-squat": "experiments.chapter6.hybrid:run_squat",
    "hybrid-elbow": "experiments.chapter6.hybrid:run_elbow",
    "hybrid-cost": "experiments.chapter6.hybrid:run_cost",
    "size": "experiments.chapter4.size:run",
    "direction": "experiments.chapter4.direction:run",
    "start-poses": "experiments.chapter4.start_poses:run",
    "learning-curves": "experiments.chapter4.learning_curves:run",
    "priorities": "experiments.chapter4.priorities:run",
    "prioritization": "experiments.chapter4.prioritization:run",
    "gmr-vs-promp": "experiments.chapter4.gmr_vs_promp:run",
    "humanoid": "experiments.chapter4.humanoid:run",
    "active-teaching": "experiments.active_teaching:run",
    "context-identification": "experiments.active_teaching:run_identification",
}


#: groups of experiments runnable at once (``wbc-studio experiment GROUP --out DIR``)
GROUPS: dict[str, tuple[str, ...]] = {
    "chapter4": (
        "size",
        "direction",
        "start-poses",
        "learning-curves",
        "priorities",
        "prioritization",
        "gmr-vs-promp",
        "humanoid",
    ),
    "chapter5": ("avoidance", "priority-functions"),
    "chapter6": ("hybrid-squat", "hybrid-elbow", "hybrid-cost"),
}


def expand(name: str) -> list[str]:
    """Experiment names of ``name``: a group, ``all`` (every experiment) or one experiment.

    Raises:
        KeyError: neither an experiment nor a group; the message lists both.
    """
    if name == "all":
        return list(EXPERIMENTS)
    if name in GROUPS:
        return list(GROUPS[name])
    if name in EXPERIMENTS:
        return [name]
    raise KeyError(
        f"unknown experiment {name!r}; experiments: {', '.join(sorted(EXPERIMENTS))}; "
        f"groups: all, {', '.join(GROUPS)}"
    )


def get(name: str) -> Callable[..., dict]:
    """Return the experiment function registered as ``name``.

    Raises:
        KeyError: unknown experiment; the message lists the known ones.
    """
    if name not in EXPERIMENTS:
        known = ", ".join(sorted(EXPERIMENTS)) or "none yet"
        raise KeyError(f"unknown experiment {name!r}; known: {known}")
    module, func = EXPERIMENTS[name].split(":")
    return getattr(importlib.import_module(module), func)
