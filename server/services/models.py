"""A session's active model: the one Reproduce and Optimize use, from the page and the scene.

One choice per session, kept in the studio's settings (so it survives a restart). A
session whose choice was never made, or whose chosen model is gone, uses its newest
model.
"""

from __future__ import annotations

from dataclasses import dataclass

import sessions

from .base import Service


@dataclass(frozen=True)
class ActiveModel:
    """The model a session uses.

    Attributes:
        model: the active model, None when the session has none.
        chosen: whether a user picked it (False: the newest model, by default).
    """

    model: sessions.ModelInfo | None
    chosen: bool


class ModelService(Service):
    """List a session's models and pick the one Reproduce and Optimize use."""

    def list(self, session_id: str) -> list[sessions.ModelInfo]:
        """The session's models, oldest first."""
        return self.studio.store.list_models(session_id)

    def active(self, session_id: str) -> ActiveModel:
        """The session's active model: the one picked, else the newest.

        Raises:
            NotFound: no such session.
        """
        models = self.list(session_id)
        picked = self.studio.settings.active_models.get(session_id)
        for m in models:
            if m.id == picked:
                return ActiveModel(m, True)
        return ActiveModel(models[-1] if models else None, False)

    def set_active(self, session_id: str, model_id: str) -> ActiveModel:
        """Pick the model Reproduce and Optimize use for ``session_id``.

        Raises:
            NotFound: no such session or model of that session (nothing changes then).
        """
        model = self.studio.store.get_model(session_id, model_id)
        settings = self.studio.settings
        if settings.active_models.get(session_id) != model.id:
            settings.active_models[session_id] = model.id
            settings.save()
            self.studio.notify()  # the scene's picker and the page follow
        return ActiveModel(model, True)
