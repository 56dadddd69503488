"""Scenes: build the (hierarchical) QP of one control cycle from tasks and the robot model.

* ``velocity`` (:class:`VelocityScene`): min ‖q̇‖ s.t. weighted task equalities (4.1).
* ``velocity_qp`` (:class:`VelocityQPScene`): weighted tasks in the cost, limits and
  contacts as constraints (2.15).
"""

from .base import Scene
from .velocity import VelocityScene
from .velocity_qp import VelocityQPScene

#: scene name -> class, for configuration by name
SCENES: dict[str, type[Scene]] = {
    "velocity": VelocityScene,
    "velocity_qp": VelocityQPScene,
}

__all__ = ["SCENES", "Scene", "VelocityQPScene", "VelocityScene"]
