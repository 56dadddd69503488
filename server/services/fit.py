"""Fitting models: a ``fit`` job over a session's demonstrations."""

from __future__ import annotations

import sessions

from .base import Service

#: what the scene's *Fit* button submits (the API's defaults too)
DEFAULT_FIT = {"model": "gmr", "n_samples": 100}


class FitService(Service):
    """Queue fit jobs (checked before anything is queued)."""

    def submit(self, session_id: str, params: dict | None = None) -> sessions.JobInfo:
        """Queue a fit job for ``session_id``.

        Args:
            session_id: the session.
            params: ``model``, ``hyperparameters``, ``grid``, ``n_samples``,
                ``demonstrations`` (see :class:`server.schemas.FitIn`); the defaults when
                None.

        Raises:
            InvalidInput: a parameter the fit kind's check rejects (field ``params.…``).
        """
        return self.studio.services.jobs.submit(
            "fit", dict(DEFAULT_FIT if params is None else params), session_id
        )
