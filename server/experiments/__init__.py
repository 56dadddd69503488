"""Experiments of ``wbc-studio experiment NAME --out DIR``.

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
    "avoidance": "learning.optim.experiments:avoidance",
    "priority-functions": "learning.optim.experiments:priority_functions",
    "hybrid-squat": "wbc.actuation.experiments:run_squat",
    "hybrid-elbow": "wbc.actuation.experiments:run_elbow",
    "hybrid-cost": "wbc.actuation.experiments:run_cost",
    "size": "learning.experiments.size:run",
    "direction": "learning.experiments.direction:run",
    "start-poses": "learning.experiments.start_poses:run",
    "learning-curves": "learning.experiments.learning_curves:run",
    "priorities": "learning.experiments.priorities:run",
    "prioritization": "learning.experiments.prioritization:run",
    "gmr-vs-promp": "learning.experiments.gmr_vs_promp:run",
    "humanoid": "learning.experiments.humanoid:run",
    "active-teaching": "learning.experiments.active_teaching:run",
    "context-identification": "learning.experiments.active_teaching:run_identification",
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
