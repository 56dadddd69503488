"""Benchmarks of ``wbc-studio bench NAME``.

Each benchmark module exposes ``run(quick: bool = False) -> dict`` returning the
machine-readable object of docs/DESIGN.md ("Machine-readable output"):
``{"benchmark": NAME, "cases": [{"case", "impl", "median_us", "p99_us", "n"}, ...]}``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

#: benchmark name -> module path; modules are imported only when asked for.
BENCHMARKS: dict[str, str] = {
    "sim": "experiments.bench.sim",
    "gmr": "experiments.bench.gmr",
    "rollouts": "experiments.bench.rollouts",
    "wbc": "experiments.bench.wbc",
    "tsid": "experiments.bench.tsid",
    "hybrid": "experiments.bench.hybrid",
    "live": "experiments.bench.live",
}


def get(name: str) -> Callable[..., dict]:
    """Return the ``run`` function of the benchmark ``name``.

    Raises:
        KeyError: ``name`` is not a known benchmark; the message lists the known ones.
    """
    if name not in BENCHMARKS:
        raise KeyError(f"unknown benchmark {name!r}; known: {', '.join(sorted(BENCHMARKS))}")
    return importlib.import_module(BENCHMARKS[name]).run
