"""The arm families on a fixed-base series-parallel hybrid arm, demonstrated in actuation space.

The families are those of :mod:`.arm` (the workspace from the default posture); what
differs is the controller that performs them. A serial controller on the spanning
tree of a closed loop commands joints the mechanism does not let move on their own,
and the hand misses its targets. :class:`HybridArmDemonstrator` runs the demonstrator's
tasks (:func:`~.runner.demonstrator_spec`) on the ``actuation_velocity`` scene (6.1)
that :func:`wbc.composition.build` makes, the loop that the live studio runs
(:class:`~wbc.actuation.loop.ActuationLoop`), on MuJoCo with the loops projected
closed after every step (:class:`~wbc.actuation.ClosedLoopSimulation`).
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from robots.hybrid import ClosedLoopKinematics, HybridRobot
from wbc.actuation import ActuationModel, ClosedLoopSimulation
from wbc.actuation.loop import ActuationLoop
from wbc.composition import build

from .arm import ArmPlaceObject, ArmWipe
from .runner import CONTROL_HZ, Demonstrator, demonstrator_spec

__all__ = [
    "HYBRID_ARM_FAMILIES",
    "HybridArmDemonstrator",
    "HybridArmPlaceObject",
    "HybridArmWipe",
    "hybrid_arm_family",
    "is_hybrid_arm",
]


#: fraction of the serial arms' table drops (:data:`~.arm.PLACE_DROPS`) on a hybrid arm
DROP_SCALE = 0.4


@functools.lru_cache(maxsize=64)
def is_hybrid_arm(robot_name: str) -> bool:
    """Whether ``robot_name`` is a fixed-base robot of the catalog with kinematic loops.

    Raises:
        KeyError: unknown robot.
    """
    import robots

    robot = robots.load(robot_name)
    return isinstance(robot, HybridRobot) and bool(robot.loops) and not robot.floating_base


class HybridArmPlaceObject(ArmPlaceObject):
    """Place Object (:class:`~.arm.ArmPlaceObject`) on a hybrid arm, tables within its stroke.

    The elbow of the default posture sits near the end of its actuator's stroke, so
    the tables sit :data:`DROP_SCALE` times as far below the hand as on a serial arm:
    the lowest tables of :data:`~.arm.PLACE_DROPS` are out of the mechanism's reach.
    """

    drop_scale = DROP_SCALE


class HybridArmWipe(ArmWipe):
    """Wipe (:class:`~.arm.ArmWipe`) on a hybrid arm."""


#: arm family name -> its class on a hybrid arm
HYBRID_ARM_FAMILIES = {"place_object": HybridArmPlaceObject, "wipe": HybridArmWipe}


def hybrid_arm_family(name: str) -> HybridArmPlaceObject | HybridArmWipe:
    """Return the arm family ``<family>@<hybrid arm>`` (e.g. ``place_object@hybrid_elbow_arm``).

    Raises:
        KeyError: unknown family; ValueError: the robot is no fixed-base hybrid arm.
    """
    fam, _, robot = name.partition("@")
    if fam not in HYBRID_ARM_FAMILIES or not robot:
        known = sorted(HYBRID_ARM_FAMILIES)
        raise KeyError(f"family: unknown arm family {name!r}; known: {known}@<arm>")
    if not is_hybrid_arm(robot):
        raise ValueError(f"robot: {robot!r} is not a fixed-base hybrid arm")
    return HYBRID_ARM_FAMILIES[fam](robot)


class HybridArmDemonstrator(Demonstrator):
    """A :class:`~.runner.Demonstrator` whose controller works in actuation space.

    Args:
        family: a family of :data:`HYBRID_ARM_FAMILIES`.
        teacher, kp: as :class:`~.runner.Demonstrator`.

    Raises:
        ValueError: the family's robot is not a fixed-base hybrid arm.
    """

    def __init__(self, family, teacher=None, kp: float = 8.0):
        if not is_hybrid_arm(family.robot_name):
            raise ValueError(f"robot: {family.robot_name!r} is not a fixed-base hybrid arm")
        super().__init__(family, teacher, kp)
        robot = self.robot
        self.kin = ClosedLoopKinematics(robot)
        self.sim = ClosedLoopSimulation(robot, model=self.world)
        spec = demonstrator_spec(robot, family.hands, kp).replace(
            scene={"type": "actuation_velocity"}
        )
        self.wbc = build(spec, robot)
        self.model = self.wbc.model
        self.scene = self.wbc.scene
        b = self.wbc.bindings
        self.hand_tasks = {h: self.wbc.tasks[h] for h in family.hands}
        self.bindings = {h: b[h] for h in family.hands}
        self.track = self.bindings
        self.posture = b["posture"]
        self.limits = b.get("joint_limits")
        self.loop = self.make_loop()

    def make_loop(self):
        """Return the actuation loop with a fresh solver (see :meth:`Demonstrator.make_loop`)."""
        if not isinstance(self.wbc.model, ActuationModel):
            # the base class builds its tree controller first; it is replaced right after
            return super().make_loop()
        self.wbc.new_solver()
        return ActuationLoop(
            self.sim, self.wbc.scene, self.wbc.solver, list(self.wbc.bindings.values()), CONTROL_HZ
        )

    def reach(
        self, targets: dict[str, pin.SE3], iterations: int = 600, tol: float = 1e-4
    ) -> np.ndarray:
        """Move the mechanism kinematically from the ready posture to ``targets``; return q.

        As :meth:`Demonstrator.reach`, integrating the actuator velocities and closing
        the loops on the actuators every step (``u ↦ q``, 6.3.2).
        """
        robot = self.robot
        q = self.kin.forward(self.q_ready[robot.actuated_q], self.q_ready).q
        u = q[robot.actuated_q].copy()
        lo, hi = robot.position_limits
        self._set_targets(targets, {h: np.zeros(6) for h in targets})
        self.posture.set_target(q=u)
        posture_w = self.posture.task.weights.copy()
        # A faint posture only resolves the redundancy: the hands must reach the start.
        self.posture.task.weights = 1e-3 * posture_w
        dt = 1.0 / CONTROL_HZ
        for _ in range(iterations):
            x = self.wbc.compute(q)
            if not np.all(np.isfinite(x)):
                break
            u = np.clip(u + x * dt, lo, hi)
            q = self.kin.forward(u, q).q
            err = max(float(np.linalg.norm(b.error[:3])) for b in self.bindings.values())
            if err < tol and float(np.abs(x).max()) < 1e-3:
                break
        self.posture.task.weights = posture_w
        return q
