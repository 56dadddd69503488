"""The studio's services: what the REST routes and the viser scene both do.

Each service is one kind of operation (fit, optimize, reproduce, record, place the
obstacle, drive the live robot, curate demonstrations, run jobs). The routes call
them, and so does the scene, which never reaches the store, the loop or the job
runner on its own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .assistant import AssistantService
from .demonstrations import DemonstrationService
from .fit import FitService
from .jobs import JobEvents, JobService, JobSubscription
from .live import ControllerChoice, LiveService
from .models import ActiveModel, ModelService
from .obstacles import ObstacleService
from .optimize import OptimizeService
from .recording import RecordingService, RecordingStatus
from .reproduce import ReproductionService

if TYPE_CHECKING:
    from ..studio import Studio

__all__ = [
    "ActiveModel",
    "ControllerChoice",
    "JobEvents",
    "JobSubscription",
    "RecordingStatus",
    "Services",
]


class Services:
    """Every service of one studio.

    Args:
        studio: the running studio.
    """

    def __init__(self, studio: Studio):
        self.studio = studio
        self.live = LiveService(studio)
        self.obstacles = ObstacleService(studio)
        self.recording = RecordingService(studio)
        self.demonstrations = DemonstrationService(studio)
        self.fit = FitService(studio)
        self.models = ModelService(studio)
        self.optimize = OptimizeService(studio)
        self.reproduction = ReproductionService(studio)
        self.jobs = JobService(studio)
        self.assistant = AssistantService(studio)

    def active_session(self):
        """The session the scene shows, or None."""
        return self.studio.active_session()

    @property
    def controller_client(self) -> str | None:
        """Who controls the gizmos (``"client <id>"``), None when nobody does."""
        return self.studio.controller_client

    @controller_client.setter
    def controller_client(self, who: str | None) -> None:
        self.studio.controller_client = who

    @property
    def last_reproduction(self) -> dict | None:
        """The latest reproduction (prediction and ``session_id``), or None."""
        return self.studio.last_reproduction
