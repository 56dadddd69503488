"""Series-parallel hybrid robots built by the project (thesis 6.3).

Each robot comes from one :class:`~robots.hybrid.description.Mechanism`: the
pinocchio spanning tree with loop-closure constraint models, a MuJoCo model with
equality constraints for the same loops, and a serial abstraction with the
conservative independent-joint limits a tree-type WBC must use.

Example:
    >>> from robots import hybrid
    >>> robot = hybrid.load("hybrid_elbow_arm")
    >>> kin = hybrid.ClosedLoopKinematics(robot)
    >>> q = kin.forward(kin.actuators_of(robot.q0)).q
"""

from collections.abc import Callable

from . import ankle_legs, elbow_arm
from .build import build
from .description import Joint, Link, Loop, Mechanism, Shape
from .kinematics import (
    ActuationMaps,
    ClosedLoopKinematics,
    LoopSolution,
    SingularConfigurationError,
    UnreachableError,
)
from .robot import HybridRobot, LoopFrames

_MECHANISMS: dict[str, Callable[[], Mechanism]] = {
    "hybrid_ankle_legs": ankle_legs.mechanism,
    "hybrid_elbow_arm": elbow_arm.mechanism,
}


def names() -> list[str]:
    """Return the names of the hybrid robots."""
    return sorted(_MECHANISMS)


def load(name: str, cache_dir=None) -> HybridRobot:
    """Build the hybrid robot ``name`` (about 0.3 s; primitive shapes, so ``cache_dir`` is unused).

    Raises:
        KeyError: unknown name; the message lists the known ones.
    """
    if name not in _MECHANISMS:
        raise KeyError(f"unknown hybrid robot {name!r}; known: {', '.join(names())}")
    return build(_MECHANISMS[name]())


__all__ = [
    "ActuationMaps",
    "ClosedLoopKinematics",
    "HybridRobot",
    "Joint",
    "Link",
    "Loop",
    "LoopFrames",
    "LoopSolution",
    "Mechanism",
    "Shape",
    "SingularConfigurationError",
    "UnreachableError",
    "build",
    "load",
    "names",
]
