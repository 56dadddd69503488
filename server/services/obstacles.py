"""The spherical obstacle the hands keep away from (potential fields, 5.1–5.3)."""

from __future__ import annotations

import numpy as np

from .base import Service

#: where *Add obstacle* puts it: in front of the first driven hand, inside its field's reach
NEAR_HAND_OFFSET = np.array([0.12, 0.0, 0.0])  # m, world


class ObstacleService(Service):
    """Place, move and remove the obstacle of the live loop."""

    @property
    def position(self) -> np.ndarray | None:
        """World position of the obstacle (m), None when there is none."""
        return self.studio.loop.obstacle

    def place(self, position, *, from_scene: bool = False) -> np.ndarray:
        """Put the obstacle at ``position`` (world, m).

        Args:
            position: three finite numbers.
            from_scene: the scene's own gizmo moved it (the gizmo is already there).

        Raises:
            InvalidInput: ``position`` is not three finite numbers.
        """
        self.studio.loop.set_obstacle(np.asarray(position, dtype=float))
        scene = self._scene()
        if scene is not None and not from_scene:
            scene.obstacle_moved()
        return self.studio.loop.obstacle

    def place_near_hand(self) -> np.ndarray:
        """Put the obstacle in front of the first driven hand (the scene's *Add obstacle*)."""
        loop = self.studio.loop
        frame = loop.frames[0]
        return self.place(loop.targets()[frame].translation + NEAR_HAND_OFFSET)

    def remove(self) -> None:
        """Remove the obstacle."""
        self.studio.loop.set_obstacle(None)
        scene = self._scene()
        if scene is not None:
            scene.obstacle_moved()
