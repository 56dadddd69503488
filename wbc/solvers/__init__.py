"""Solvers: ``hls`` (hierarchical damped least squares) and ``qp`` (proxsuite)."""

from .base import SolveInfo, Solver
from .hls import HLSSolver, adaptive_damping
from .qp import BACKENDS, QPSolver

#: solver name -> class, for configuration by name
SOLVERS: dict[str, type[Solver]] = {"hls": HLSSolver, "qp": QPSolver}

__all__ = [
    "BACKENDS",
    "SOLVERS",
    "HLSSolver",
    "QPSolver",
    "SolveInfo",
    "Solver",
    "adaptive_damping",
]
