"""Scenes: build the (hierarchical) QP of one control cycle from tasks and the robot model.

* ``velocity`` (:class:`VelocityScene`): min ‖q̇‖ s.t. weighted task equalities (4.1).
* ``velocity_qp`` (:class:`VelocityQPScene`): weighted tasks in the cost, limits and
  contacts as constraints (2.15).
* ``acceleration`` (:class:`AccelerationScene`): weighted tasks on J q̈ + J̇ q̇ (table 6.3).
* ``acceleration_tsid`` (:class:`AccelerationTSIDScene`): q̈, τ, f with equations of
  motion, contacts, friction and torque limits (2.16, table 6.3).
* ``actuation_velocity`` / ``actuation_tsid``: the velocity and TSID scenes in the
  actuation space of a series-parallel hybrid robot (6.1–6.6, :mod:`wbc.actuation`).
"""

from .acceleration import AccelerationScene
from .acceleration_tsid import AccelerationTSIDScene
from .base import Scene
from .velocity import VelocityScene
from .velocity_qp import VelocityQPScene


class _SceneRegistry(dict):
    """``SCENES``: name -> scene class; actuation scenes are imported on first access.

    :mod:`wbc.actuation` builds on this package (``scenes.base``), so importing it
    here eagerly would be circular whichever of the two is imported first.
    """

    _LAZY = {
        "actuation_velocity": ("wbc.actuation", "ActuationVelocityScene"),
        "actuation_tsid": ("wbc.actuation", "ActuationTSIDScene"),
    }

    def __missing__(self, name: str) -> type[Scene]:
        if name not in self._LAZY:
            raise KeyError(f"unknown scene {name!r}; known: {', '.join(self.names())}")
        import importlib

        module, attr = self._LAZY[name]
        cls = getattr(importlib.import_module(module), attr)
        self[name] = cls
        return cls

    def __contains__(self, name: object) -> bool:
        return dict.__contains__(self, name) or name in self._LAZY

    def names(self) -> list[str]:
        """All scene names, imported or not."""
        return list(dict.fromkeys([*self.keys(), *self._LAZY]))


#: scene name -> class, for configuration by name
SCENES: dict[str, type[Scene]] = _SceneRegistry(
    velocity=VelocityScene,
    velocity_qp=VelocityQPScene,
    acceleration=AccelerationScene,
    acceleration_tsid=AccelerationTSIDScene,
)

__all__ = [
    "SCENES",
    "AccelerationScene",
    "AccelerationTSIDScene",
    "Scene",
    "VelocityQPScene",
    "VelocityScene",
]
