"""Whole-body control in the actuation space of series-parallel hybrid robots (thesis 6.3).

* :class:`ActuationModel`: a robot model over ``ũ = (u_b, u)`` with ``J_u = J G G_u⁻¹``
  (6.2), ``H_u``, ``h_u`` (6.4); tree robots give the serial problem.
* :class:`ActuationVelocityScene` (``actuation_velocity``, 6.1) and
  :class:`ActuationTSIDScene` (``actuation_tsid``, 6.3, 6.5, 6.6).
* :class:`CoMTask`: centre-of-mass task for tree and actuation-space models.
"""

from .model import ActuationModel
from .tasks import CoMTask
from .tsid import ActuationTSIDScene
from .velocity import ActuationVelocityScene

#: scene name -> class, as in :data:`wbc.scenes.SCENES`
SCENES = {"actuation_velocity": ActuationVelocityScene, "actuation_tsid": ActuationTSIDScene}

__all__ = ["SCENES", "ActuationModel", "ActuationTSIDScene", "ActuationVelocityScene", "CoMTask"]
