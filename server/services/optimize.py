"""*Optimize priorities*: a CMA-ES job over RBF priority functions (5.2, costs 5.13–5.16)."""

from __future__ import annotations

import sessions

from .base import Service


class OptimizeService(Service):
    """Queue optimization jobs and read finished runs."""

    def submit(self, session_id: str, params: dict) -> sessions.JobInfo:
        """Queue an optimize job; ``serve --ray-address`` sends its rollouts to Ray.

        Args:
            session_id: the session.
            params: ``model_id``, ``context``, ``cost``, ``popsize``, ``generations``,
                ``n_basis``, ``steps`` (see :class:`server.schemas.OptimizeIn`).

        Raises:
            InvalidInput: a parameter the optimize kind's check rejects.
        """
        return self.studio.services.jobs.submit("optimize", dict(params), session_id)

    def runs(self, session_id: str) -> list[sessions.OptimizationRunInfo]:
        """A session's finished optimization runs."""
        return self.studio.store.list_optimization_runs(session_id)
