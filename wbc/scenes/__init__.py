"""Scenes: build the (hierarchical) QP of one control cycle from tasks and the robot model.

* ``velocity`` (:class:`VelocityScene`): min ‖q̇‖ s.t. weighted task equalities (4.1).
* ``velocity_qp`` (:class:`VelocityQPScene`): weighted tasks in the cost, limits and
  contacts as constraints (2.15).
* ``acceleration`` (:class:`AccelerationScene`): weighted tasks on J q̈ + J̇ q̇ (table 6.3).
* ``acceleration_tsid`` (:class:`AccelerationTSIDScene`): q̈, τ, f with equations of
  motion, contacts, friction and torque limits (2.16, table 6.3).
* ``actuation_velocity`` (:class:`ActuationVelocityScene`) / ``actuation_tsid``
  (:class:`ActuationTSIDScene`): the velocity and TSID scenes in the actuation space of
  a series-parallel hybrid robot (6.1–6.6), on the model of :mod:`wbc.actuation`.
"""

from .acceleration import AccelerationScene
from .acceleration_tsid import AccelerationTSIDScene
from .actuation_tsid import ActuationTSIDScene
from .actuation_velocity import ActuationVelocityScene
from .base import Scene
from .velocity import VelocityScene
from .velocity_qp import VelocityQPScene

#: scene name -> class, for configuration by name
SCENES: dict[str, type[Scene]] = {
    "velocity": VelocityScene,
    "velocity_qp": VelocityQPScene,
    "acceleration": AccelerationScene,
    "acceleration_tsid": AccelerationTSIDScene,
    "actuation_velocity": ActuationVelocityScene,
    "actuation_tsid": ActuationTSIDScene,
}

__all__ = [
    "SCENES",
    "AccelerationScene",
    "AccelerationTSIDScene",
    "ActuationTSIDScene",
    "ActuationVelocityScene",
    "Scene",
    "VelocityQPScene",
    "VelocityScene",
]
