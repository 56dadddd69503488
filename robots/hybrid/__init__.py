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


def build_from_spec(spec) -> HybridRobot:
    """Build the hybrid robot a spec names as its ``builder`` (a :class:`robots.spec.RobotSpec`).

    The mechanism gives the model; the spec adds what the studio uses on top of it
    (driven frames, default controller).

    Raises:
        robots.spec.RobotSpecError: unknown builder, or a spec field the mechanism
            defines itself.
    """
    from ..spec import RobotSpecError

    if spec.builder not in _MECHANISMS:
        raise RobotSpecError("builder", f"unknown builder {spec.builder!r}; known: {names()}")
    given = [k for k in ("frames", "offset_frames", "contacts") if getattr(spec, k)]
    if given or spec.posture.joints or spec.posture.rest_on:
        raise RobotSpecError(
            given[0] if given else "posture", "a builder's mechanism defines it; leave it out"
        )
    mechanism = _MECHANISMS[spec.builder]()
    if spec.floating_base != mechanism.floating_base:
        raise RobotSpecError("floating_base", f"the mechanism says {mechanism.floating_base}")
    robot = build(mechanism)
    robot.name = spec.name
    for f in spec.driven_frames or ():
        if f not in robot.frames:
            raise RobotSpecError(
                "driven_frames", f"{f!r} is not a task frame: {list(robot.frames)}"
            )
    robot.driven_frames = list(spec.driven_frames or ())
    robot.default_controller = (spec.controller.scene, spec.controller.solver)
    robot.avoid_links = list(spec.collision.avoid_links)
    robot.spec = spec
    if spec.description:
        robot.description = spec.description
    return robot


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
    "build_from_spec",
    "load",
    "names",
]
