"""A session's demonstrations as the scene lists and curates them."""

from __future__ import annotations

import sessions

from .base import Service


class DemonstrationService(Service):
    """List and delete demonstrations; every change is shown in the scene."""

    def list(self, session_id: str) -> list[sessions.DemoInfo]:
        """The session's demonstrations, oldest first."""
        return self.studio.store.list_demonstrations(session_id)

    def delete(self, session_id: str, demo_id: str) -> None:
        """Delete a demonstration."""
        self.studio.store.delete_demonstration(session_id, demo_id)
        self.studio.notify()
