"""Series-parallel hybrid robots in actuation space (thesis 6.3): model, tasks, simulation.

* :class:`ActuationModel`: a robot model over ``ũ = (u_b, u)`` with ``J_u = J G G_u⁻¹``
  (6.2), ``H_u``, ``h_u`` (6.4); tree robots give the serial problem.
* :class:`CoMTask`: centre-of-mass task for tree and actuation-space models.
* :class:`ClosedLoopSimulation`: MuJoCo with the loops projected closed after every step.

The scenes on this model, ``actuation_velocity`` (6.1) and ``actuation_tsid`` (6.3, 6.5,
6.6), sit with the other scenes in :mod:`wbc.scenes`.
"""

from .model import ActuationModel
from .sim import ClosedLoopSimulation
from .tasks import CoMTask

__all__ = ["ActuationModel", "ClosedLoopSimulation", "CoMTask"]
