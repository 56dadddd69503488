"""``velocity`` scene: min ‖q̇‖ subject to weighted task equalities (4.1, 2.6, 2.7).

The problem has only task levels (no hard constraints); it is meant for the
``hls`` solver, which never fails: strict levels by null-space recursion (2.6),
soft weights inside a level (2.7), damping near singularities (A.13–A.14).
"""

from __future__ import annotations

from ..problem import Problem
from .base import Scene

__all__ = ["VelocityScene"]


class VelocityScene(Scene):
    """Weighted task equalities on q̇, strict levels by priority (4.1).

    Args:
        model: robot model (update it each cycle before :meth:`build_problem`).
        tasks: tasks; their references are desired task velocities.
        joint_weights: least-squares joint weights (nv), 0 locks a dof.
    """

    level = "velocity"

    def _build_constraints(self, problem: Problem) -> None:
        return None
