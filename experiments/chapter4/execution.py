"""Closed-loop execution of reproduced task constraints in the WBC on MuJoCo (4.1, 4.2, fig. 4.3).

One Cartesian task per frame pair ``root → tip`` (expressed in ``root``) tracks
the reproduced relative pose with a P controller and a finite-difference
feed-forward twist (4.2). The ``velocity_qp`` scene (weighted tasks in the cost,
joint position and velocity limits as constraints, 2.15), solved by the ``qp``
solver, turns the tasks into joint velocities, integrated into the servo
references of the simulation, as in the demonstrator. With the limits in the
problem, an arm that reaches a joint limit is part of the trade-off the weights
decide; with the limits only clipped afterwards (the ``velocity`` scene), the
other arm went on alone and pulled against the welded object (R25: 2.5 cm
closed-loop error against 1.0 cm open loop). Three prioritization schemes
(section 4.5.4):

* ``soft``: one level, the task weights are the reproduced soft priorities w(t);
* ``fixed``: one level, every weight 1;
* ``fusion``: every strict hierarchy of the constraints is solved on its own
  (one level per constraint, a sequence of QPs) and the joint velocities are
  fused with the hierarchy weights α_h(t) of
  :class:`~learning.models.baselines.StrictHierarchyFusion`.

Held objects stay welded to the hands they were demonstrated with.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from learning.demonstration import frame_pairs
from learning.demonstrator.base import Carrier, Plan, TaskFamily
from learning.demonstrator.runner import CONTROL_HZ, Demonstrator
from learning.recorder import RelativeKinematics
from wbc.composition import build
from wbc.controllers.cartesian import pose_error
from wbc.robot_model import RobotModel
from wbc.solvers.qp import QPSolver
from wbc.spec import ControllerSpec

__all__ = ["ConstraintExecutor", "poses_from_vector"]

SCHEMES = ("soft", "fixed", "fusion")


def poses_from_vector(x: np.ndarray) -> list[pin.SE3]:
    """Return the relative poses of one row ``[p, r]*P`` (so(3) rotation vectors)."""
    return [
        pin.SE3(pin.exp3(x[6 * k + 3 : 6 * k + 6]), x[6 * k : 6 * k + 3].copy())
        for k in range(len(x) // 6)
    ]


class ConstraintExecutor:
    """Executes reproduced constraints of a dual-arm family on ``dual_panda``.

    Args:
        family: the task family (its frames define the constraints).
        kp: P gain of the constraint controllers (1/s).
        hierarchies: candidate strict hierarchies for ``fusion`` (orderings of the
            constraint indices); default all permutations.
    """

    def __init__(
        self,
        family: TaskFamily,
        kp: float = 10.0,
        hierarchies: Sequence[Sequence[int]] | None = None,
    ):
        import itertools

        self.dem = Demonstrator(family)
        self.family = family
        self.robot = self.dem.robot
        self.model = RobotModel(self.robot)
        self.pairs = frame_pairs(family.frames)
        self.kp = float(kp)
        p = len(self.pairs)
        self.hierarchies = np.array(
            list(itertools.permutations(range(p))) if hierarchies is None else hierarchies,
            dtype=int,
        )
        # One weighted level with the learned priorities, and one strict hierarchy per
        # order of the pairs (fusion of Silvério et al., 4.5.4): the same tasks on the
        # velocity_qp scene, built from specs on the execution's own model.
        main = build(self._spec([0] * p), self.robot, self.model)
        self.tasks = list(main.tasks.values())
        self.scene = main.scene
        self.h_tasks, self.h_scenes = [], []
        for h in self.hierarchies:
            levels = [0] * p
            for level, c in enumerate(h):
                levels[c] = level
            hier = build(self._spec(levels), self.robot, self.model)
            self.h_tasks.append(list(hier.tasks.values()))
            self.h_scenes.append(hier.scene)
        self.kin = RelativeKinematics(self.robot, family.frames)
        self._act_q = np.asarray(self.robot.actuated_q, dtype=int)
        self._act_v = np.asarray(self.robot.actuated_v, dtype=int)
        self._qmin, self._qmax = self.robot.position_limits

    def _spec(self, priorities: Sequence[int]) -> ControllerSpec:
        """One Cartesian task per frame pair (no feedback law: the run sets references)."""
        tasks = [
            {"name": f"{a}-{b}", "type": "cartesian", "root": a, "tip": b, "priority": int(k)}
            for (a, b), k in zip(self.pairs, priorities, strict=True)
        ]
        return ControllerSpec.from_dict(
            {
                "robot": self.robot.name,
                "rate_hz": CONTROL_HZ,
                "tasks": tasks,
                "scene": {"type": "velocity_qp"},
                "solver": {"type": "qp"},
            }
        )

    def carriers(self, context: Mapping[str, Any]) -> list[tuple[str, dict[str, pin.SE3]]]:
        """Return the held objects of ``context`` as ``(body, {hand: grasp})`` from its plan.

        The grasps (hand poses in the object frame) are those the family's teacher
        uses; they do not depend on the random start, so any generator gives them.
        """
        home = self.dem.hand_poses(self.robot.q0)
        plan = self.family.plan(context, home, np.random.default_rng(0))
        return [(c.body, dict(c.grasps)) for c in plan.carriers if c.body is not None]

    def _start(self, x0: np.ndarray, carriers: Sequence[tuple[str, Mapping[str, pin.SE3]]]) -> None:
        """Reach the start relative poses, reset the simulation, weld the held objects."""
        base = self.dem.hand_poses(self.robot.q0)  # world poses of the hands at q0
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, self.robot.q0)
        root = self.family.frames[0]
        world_root = pin.SE3(data.oMf[self.robot.frame_id(root)])
        rel = poses_from_vector(x0)
        targets = {}
        for k, (a, b) in enumerate(self.pairs):
            if a == root and b in base:
                targets[b] = world_root * rel[k]
        # Fresh solvers: no warm start carried over from the previous run, so each
        # run depends on its inputs only.
        self.dem.solver = QPSolver()
        self.solver = QPSolver()
        self.h_solvers = [QPSolver() for _ in self.h_scenes]
        q = self.dem.reach(targets)
        self.dem.sim.reset(q)
        plan = []
        for body, grasps in carriers:
            hand = next(iter(grasps))
            obj = targets[hand] * grasps[hand].inverse()
            plan.append(Carrier(lambda s, obj=obj: obj, dict(grasps), body))
        # The welds keep the hands' relative poses at the start: the object is placed
        # from the first hand's grasp, the others are welded where they are.
        self.dem.attach_objects(Plan(plan))

    def run(
        self,
        x: np.ndarray,
        duration: float,
        scheme: str,
        priorities: np.ndarray | None = None,
        alpha: np.ndarray | None = None,
        carriers: Sequence[tuple[str, Mapping[str, pin.SE3]]] = (),
    ) -> np.ndarray:
        """Execute the reproduction ``x`` (n, 6P) over ``duration`` seconds; return executed poses.

        Args:
            x: reproduced relative poses, shape (n, 6P), on normalized time [0, 1].
            duration: execution time (s).
            scheme: ``soft``, ``fixed`` or ``fusion``.
            priorities: soft priorities (n, 6P) for ``soft``.
            alpha: hierarchy weights (n, H) for ``fusion``.
            carriers: held objects ``(body, {hand: grasp})`` welded to their hands
                during execution (:meth:`carriers` gives a context's); none: bare hands.

        Returns:
            Executed relative poses (n, 6P) resampled to the reproduction's grid.
        """
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        n = len(x)
        if scheme == "soft" and (priorities is None or priorities.shape != x.shape):
            raise ValueError("priorities: the soft scheme needs one priority per variable")
        if scheme == "fusion" and (alpha is None or alpha.shape != (n, len(self.hierarchies))):
            raise ValueError("alpha: the fusion scheme needs (n, H) hierarchy weights")
        self._start(x[0], carriers)
        sim, model, robot = self.dem.sim, self.model, self.robot
        dt = 1.0 / CONTROL_HZ
        substeps = int(round(dt / sim.dt))
        steps = int(round(duration / dt))
        grid = np.linspace(0.0, 1.0, n)
        phase = np.linspace(0.0, 1.0, steps + 1)

        def at(arr, s):
            return np.array([np.interp(s, grid, arr[:, j]) for j in range(arr.shape[1])])

        q_ref = sim.q.copy()
        out = np.empty((steps + 1, x.shape[1]))
        targets = poses_from_vector(at(x, 0.0))
        err = np.empty(6)
        for k in range(steps + 1):
            q, v = sim.q, sim.v
            out[k] = self.kin.compute(q, v).poses
            if k == steps:
                break
            nxt = poses_from_vector(at(x, phase[k + 1]))
            model.update(q, v)
            refs = []
            for c, (a, b) in enumerate(self.pairs):
                cur = model.relative_pose(a, b)
                ff = np.empty(6)
                ff[:3] = (nxt[c].translation - targets[c].translation) / dt
                ff[3:] = pin.log3(nxt[c].rotation @ targets[c].rotation.T) / dt
                refs.append(ff + self.kp * pose_error(targets[c], cur, err))
            s = phase[k]
            if scheme == "fusion":
                w = at(alpha, s)
                qd = np.zeros(robot.nv)
                for tasks, scene, solver, wh in zip(
                    self.h_tasks, self.h_scenes, self.h_solvers, w, strict=True
                ):
                    if wh < 1e-6:
                        continue
                    for task, r in zip(tasks, refs, strict=True):
                        task.set_reference(r)
                    qd += wh * solver.solve(scene.build_problem())[: robot.nv]
            else:
                wts = at(priorities, s) if scheme == "soft" else np.ones(x.shape[1])
                for c, task in enumerate(self.tasks):
                    task.set_reference(refs[c])
                    task.weights = wts[6 * c : 6 * c + 6]
                qd = self.solver.solve(self.scene.build_problem())[: robot.nv]
            if not np.all(np.isfinite(qd)):
                qd = np.zeros(robot.nv)
            q_ref = pin.integrate(robot.model, q_ref, qd * dt)
            q_ref[self._act_q] = np.clip(q_ref[self._act_q], self._qmin, self._qmax)
            sim.set_position_reference(q_ref[self._act_q], qd[self._act_v])
            sim.step(substeps)
            targets = nxt
        from learning.preprocessing import continuous_poses

        out = continuous_poses(out)
        return np.stack([np.interp(grid, phase, out[:, j]) for j in range(out.shape[1])], axis=1)
