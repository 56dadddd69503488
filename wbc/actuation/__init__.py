"""Whole-body control in the actuation space of series-parallel hybrid robots (thesis 6.3).

* :class:`ActuationModel`: a robot model over ``ũ = (u_b, u)`` with ``J_u = J G G_u⁻¹``
  (6.2), ``H_u``, ``h_u`` (6.4); tree robots give the serial problem.
* :class:`ActuationVelocityScene` (``actuation_velocity``, 6.1) and
  :class:`ActuationTSIDScene` (``actuation_tsid``, 6.3, 6.5, 6.6).
* :class:`CoMTask`: centre-of-mass task for tree and actuation-space models.
* :class:`ClosedLoopSimulation`: MuJoCo with the loops projected closed after every step.
"""


def __getattr__(name: str):
    # wbc.scenes registers the scenes of this package while it is being imported, and
    # the scenes need wbc.scenes.base: when this package is imported first, the
    # registration finds the scene classes here before the imports below have run.
    if name == "ActuationTSIDScene":
        from .tsid import ActuationTSIDScene

        return ActuationTSIDScene
    if name == "ActuationVelocityScene":
        from .velocity import ActuationVelocityScene

        return ActuationVelocityScene
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


from .. import scenes as _scenes  # noqa: E402, F401  (scenes first: see __getattr__)
from .model import ActuationModel  # noqa: E402
from .sim import ClosedLoopSimulation  # noqa: E402
from .tasks import CoMTask  # noqa: E402
from .tsid import ActuationTSIDScene  # noqa: E402
from .velocity import ActuationVelocityScene  # noqa: E402

#: scene name -> class, as in :data:`wbc.scenes.SCENES`
SCENES = {"actuation_velocity": ActuationVelocityScene, "actuation_tsid": ActuationTSIDScene}

__all__ = [
    "SCENES",
    "ActuationModel",
    "ActuationTSIDScene",
    "ActuationVelocityScene",
    "ClosedLoopSimulation",
    "CoMTask",
]
