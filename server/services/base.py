"""The base of every service: an operation of the studio shared by the API and the scene."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..studio import Studio


class Service:
    """One kind of operation on a running studio.

    Args:
        studio: the studio whose store, live loop and jobs the service uses.
    """

    def __init__(self, studio: Studio):
        self.studio = studio

    def _scene(self):
        """The viser scene to tell about a change, or None when it does not run."""
        return self.studio.scene
