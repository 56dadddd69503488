"""Optional dependencies: import them by name, or fail with the extra that installs them.

``pip install wbc-studio`` runs the studio. The peer benchmarks need ``[bench]``
(pink, mink, qpsolvers, gmr) and the Ray backend ``[ray]``; reaching one of them
without its extra raises :class:`MissingExtra`, whose message names the extra.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["EXTRAS", "MissingExtra", "require"]

#: importable module -> (distribution on the package index, extra of wbc-studio)
EXTRAS: dict[str, tuple[str, str]] = {
    "pink": ("pin-pink", "bench"),
    "mink": ("mink", "bench"),
    "qpsolvers": ("qpsolvers", "bench"),
    "gmr": ("gmr", "bench"),
    "ray": ("ray", "ray"),
}


class MissingExtra(ImportError):
    """An optional dependency is not installed; ``extra`` names what installs it."""

    def __init__(self, module: str, distribution: str, extra: str) -> None:
        super().__init__(
            f"{module} is not installed (package {distribution!r}); it comes with the "
            f"{extra!r} extra: pip install 'wbc-studio[{extra}]'",
            name=module,
        )
        self.extra = extra


def require(module: str) -> ModuleType:
    """Return the optional module ``module`` (a dotted name of one of :data:`EXTRAS`).

    Raises:
        MissingExtra: the module's distribution is not installed.
        KeyError: ``module`` is not an optional dependency of the project.
    """
    distribution, extra = EXTRAS[module.split(".")[0]]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtra(module, distribution, extra) from exc
