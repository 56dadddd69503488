"""Perform a plan through the running WBC in MuJoCo and record it (section 4.4).

Per demonstration:

1. the start pose: the WBC (same scene, kinematic integration, no physics) moves
   the robot from the family's ready posture (its default posture where the
   family names none) to the hand poses of the plan at ``s = 0``, so the start
   configuration is reached the way the robot would reach it;
2. the simulation is reset there, every carried object is placed at its carrier
   pose and welded to its grasping hands at their actual relative pose;
3. the teacher's profile (timing, hesitations, noise; :mod:`.teacher`) drives
   the Cartesian hand tasks of a ``velocity_qp`` scene solved by the ``qp``
   solver in the :class:`wbc.loop.ControlLoop`, whose joint servos track the
   integrated velocities; a floating-base robot stands freely on its feet and
   is driven instead in torque mode by the
   :class:`~.humanoid.StandingController` (CoM task, feet as rigid contacts with
   friction and centre-of-pressure limits, 2.16 and 4.13);
4. the :class:`~learning.recorder.Recorder` samples the simulated robot every
   control cycle from a short rest before the motion to a short rest after it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from wbc.bindings import CartesianBinding, JointBinding, JointLimitBinding
from wbc.controllers import CartesianPositionController, JointPositionController
from wbc.controllers.joint_limits import JointLimitAvoidance
from wbc.loop import ControlLoop
from wbc.robot_model import RobotModel
from wbc.scenes.velocity_qp import VelocityQPScene
from wbc.sim import Simulation
from wbc.solvers.qp import QPSolver
from wbc.tasks import CartesianTask, JointTask

from ..demonstration import Demonstration
from ..recorder import Recorder
from .base import Plan, TaskFamily
from .teacher import Teacher

__all__ = ["DemoResult", "Demonstrator", "build_world"]

#: control rate of the demonstrations (Hz)
CONTROL_HZ = 250.0
#: rest recorded before and after the motion (s)
REST = 0.2
#: joint-limit avoidance (2.20) of a fixed-base robot: influence distance (rad), gain
#: (rad/s) and base weight (the hands' tasks weigh 1)
LIMIT_DISTANCE = 0.3
LIMIT_GAIN = 1.0
LIMIT_WEIGHT = 1.0
#: weld softness of a rigid grasp (:attr:`ObjectSpec.rigid`; MuJoCo solref: time
#: constant (s), damping ratio; solimp). MuJoCo's default (0.02 s, impedance 0.9–0.95)
#: let a 0.4 kg bar held at one end swing 29 mm / 0.22 rad about the hand; 5 ms (five
#: physics steps) and 0.95–0.99 hold it to 0.3 mm / 0.002 rad.
WELD_SOLREF = (0.005, 1.0)
WELD_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)


def build_world(robot, family: TaskFamily) -> mujoco.MjModel:
    """Return the MuJoCo model of ``robot`` with the family's objects and their welds.

    Free objects get a free joint, a box geom that does not collide (it sits
    between the fingers) and one inactive weld per hand that may grasp it, plus
    a weld to the world that parks it while it is not used. Static objects (bars,
    boards) are fixed bodies with one inactive weld per hand.
    """
    spec = robot.mj_spec.copy()
    for obj in family.objects:
        soft = dict(solref=list(WELD_SOLREF), solimp=list(WELD_SOLIMP)) if obj.rigid else {}
        body = spec.worldbody.add_body(name=obj.name, pos=[0.0, 0.0, -1.0])
        if not obj.fixed:
            body.add_freejoint(name=f"{obj.name}_free")
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(obj.half_size),
            mass=obj.mass,
            contype=0,
            conaffinity=0,
            rgba=list(obj.rgba),
        )
        if not obj.fixed:
            spec.add_equality(
                type=mujoco.mjtEq.mjEQ_WELD,
                name=f"{obj.name}@park",
                name1=obj.name,
                name2="world",
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                **soft,
            )
        for hand in obj.hands:
            spec.add_equality(
                type=mujoco.mjtEq.mjEQ_WELD,
                name=f"{obj.name}@{hand}",
                name1=obj.name,
                name2=_hand_body(robot, hand),
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                active=False,
                **soft,
            )
    return spec.compile()


def _hand_body(robot, hand: str) -> str:
    m = robot.mj_model
    sid = robot.mj_site_id(hand)
    return m.body(int(m.site_bodyid[sid])).name


@dataclass
class DemoResult:
    """A recorded demonstration and how it went.

    Attributes:
        demo: the recording.
        tracking_error: largest hand position error to the teacher's target (m).
        com_margin: smallest distance of the CoM ground projection inside the
            support polygon (m, floating base only; negative = outside).
        fallbacks: solver fallbacks during the demonstration.
        hesitation: the teacher's hesitation ``(t, length)`` or ``None``.
        foot_slip: largest horizontal displacement of a sole from where it stood
            at the start (m, floating base only).
        grasp_error: largest distance (m) and rotation angle (rad) of a hand from
            its grasp pose on the object it holds (a rigid grasp keeps both near 0).
        goal_error: distance (m) and rotation angle (rad) of the held objects from
            their goal poses at the end (the largest over the objects).
    """

    demo: Demonstration
    tracking_error: float
    com_margin: float | None
    fallbacks: int
    hesitation: tuple[float, float] | None
    foot_slip: float | None = None
    grasp_error: tuple[float, float] = (0.0, 0.0)
    goal_error: tuple[float, float] = (0.0, 0.0)


class Demonstrator:
    """Executes plans of one task family through the WBC in simulation.

    Args:
        family: the task family.
        teacher: the teacher's timing/noise model.
        kp: Cartesian P gain of the hand tasks (1/s).
    """

    def __init__(self, family: TaskFamily, teacher: Teacher | None = None, kp: float = 8.0):
        import robots

        self.family = family
        self.teacher = teacher or Teacher()
        self.robot = robots.load(family.robot_name)
        self.world = build_world(self.robot, family)
        self.sim = Simulation(self.robot, model=self.world)
        self.model = RobotModel(self.robot)
        robot = self.robot
        self.floating = bool(robot.floating_base)
        tasks = []
        self.hand_tasks = {}
        prio = 1 if self.floating else 0
        for hand in family.hands:
            t = CartesianTask(hand, "world", hand, "world", weights=1.0, priority=prio)
            tasks.append(t)
            self.hand_tasks[hand] = t
        posture_w = np.full(len(robot.actuated_joints), 0.02)
        # The waist of a humanoid has a small range: keep it near its posture so the
        # arms, not the trunk, follow the hands.
        posture_w[[i for i, j in enumerate(robot.actuated_joints) if j.startswith("waist")]] = 1.0
        posture = JointTask(
            "posture", list(robot.actuated_joints), weights=posture_w, priority=prio
        )
        tasks.append(posture)
        self.limits = None
        if not self.floating:
            # The hands' six-dimensional tasks leave a 7-dof arm one redundant direction
            # (the elbow's swivel), which the faint posture does not steer away from a
            # limit: without this task the wrist (joints 5, 6) ran into its limits. The
            # standing controller of a floating base has its own limit task.
            lo, hi = robot.position_limits
            wide = [i for i in range(len(lo)) if hi[i] - lo[i] > 2 * LIMIT_DISTANCE]
            limit_task = JointTask(
                "joint_limits",
                [robot.actuated_joints[i] for i in wide],
                weights=LIMIT_WEIGHT,
                priority=prio,
            )
            tasks.append(limit_task)
        else:
            limit_task = None
        contacts: tuple[str, ...] = ()
        self.com_task = None
        if self.floating:
            from wbc.com import CoMTask

            # This velocity scene only finds the start pose, kinematically (reach):
            # the pelvis is held with the feet, so the legs keep their stance (free,
            # the faint posture of reach lets the robot bow to the hands) and the
            # waist and arms keep the CoM over the feet. The CoM task shares the
            # hands' level with a high weight: on a strict level above them it drives
            # the small-range waist joints into their limits, where the problem turns
            # infeasible. The motion itself runs in torque mode on the free base.
            contacts = ("left_foot", "right_foot", "pelvis")
            self.com_task = CoMTask("com", weights=[3.0, 3.0, 0.0], priority=prio)
            tasks.insert(0, self.com_task)
        self.scene = VelocityQPScene(self.model, tasks, dt=1.0 / CONTROL_HZ, contacts=contacts)
        self.solver = QPSolver()
        self.model.update(robot.q0, np.zeros(robot.nv))
        ctrl = dict(kp=kp, max_output=np.r_[np.full(3, 0.6), np.full(3, 1.5)])
        self.bindings = {
            h: CartesianBinding(t, CartesianPositionController(**ctrl), self.model)
            for h, t in self.hand_tasks.items()
        }
        self.posture = JointBinding(
            posture,
            JointPositionController(posture.dim, kp=1.0),
            self.model,
            target=robot.q0[robot.actuated_q],
        )
        bindings = [*self.bindings.values(), self.posture]
        if limit_task is not None:
            self.limits = JointLimitBinding(
                limit_task,
                JointLimitAvoidance(
                    lo[wide], hi[wide], kp=LIMIT_GAIN, influence_distance=LIMIT_DISTANCE
                ),
                self.model,
            )
            bindings.append(self.limits)
        if self.com_task is not None:
            from wbc.com import CoMBinding
            from wbc.controllers.acceleration import CoMPositionController

            self.com_binding = CoMBinding(
                self.com_task, CoMPositionController(kp=5.0, max_output=0.2), self.model
            )
            bindings.insert(0, self.com_binding)
        self._bindings = bindings
        self.standing = None
        #: hand bindings that execute the demonstrations
        self.track = self.bindings
        if self.floating:
            from .humanoid import StandingController

            self.standing = StandingController(robot, self.sim, family.hands, CONTROL_HZ)
            self.track = self.standing.hand_bindings
        self.loop = self._make_loop()
        self.q_ready = robot.q0.copy()
        for joint, angle in family.posture.items():
            if not robot.model.existJointName(joint):
                raise KeyError(f"posture: {family.name} names unknown joint {joint!r}")
            self.q_ready[robot.model.joints[robot.model.getJointId(joint)].idx_q] = angle
        self.home = self._hand_poses(robot.q0)
        self.home_com = self._com(robot.q0)
        m = self.world
        self._eq = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_EQUALITY, i): i for i in range(m.neq)}
        self._free = {}
        for obj in family.objects:
            if not obj.fixed:
                j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{obj.name}_free")
                self._free[obj.name] = (int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]))
        self._fixed_bodies = {o.name for o in family.objects if o.fixed}
        self._body_ids = {
            o.name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, o.name) for o in family.objects
        }

    # -- kinematics ------------------------------------------------------------------
    def _hand_poses(self, q: np.ndarray) -> dict[str, pin.SE3]:
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, q)
        return {h: pin.SE3(data.oMf[self.robot.frame_id(h)]) for h in self.family.hands}

    def _com(self, q: np.ndarray) -> np.ndarray:
        return pin.centerOfMass(self.robot.model, self.robot.model.createData(), q).copy()

    def _make_loop(self):
        """Return a control loop with a fresh solver (velocity servos, or torque mode)."""
        if self.standing is not None:
            return self.standing.make_loop()
        return ControlLoop(self.sim, self.scene, self.solver, self._bindings, rate=CONTROL_HZ)

    def _set_targets(
        self,
        targets: dict[str, pin.SE3],
        twists: dict[str, np.ndarray] | None = None,
        bindings: dict | None = None,
    ):
        bindings = self.bindings if bindings is None else bindings
        for hand, pose in targets.items():
            tw = None if twists is None else twists.get(hand)
            bindings[hand].set_target(pose=pose, twist=tw)

    def reach(
        self, targets: dict[str, pin.SE3], iterations: int = 600, tol: float = 1e-4
    ) -> np.ndarray:
        """Move the model kinematically from the ready posture to ``targets``; return q."""
        robot, model = self.robot, self.model
        q = self.q_ready.copy()
        self._set_targets(targets, {h: np.zeros(6) for h in targets})
        self.posture.set_target(q=q[robot.actuated_q])
        posture_w = self.posture.task.weights.copy()
        # A faint posture only resolves the redundancy: the hands must reach the start.
        self.posture.task.weights = 1e-3 * posture_w
        if self.com_task is not None:
            self.com_binding.set_target(position=self.home_com)
        dt = 1.0 / CONTROL_HZ
        bindings = [*self.bindings.values(), self.posture]
        if self.limits is not None:
            bindings.append(self.limits)
        if self.com_task is not None:
            bindings.append(self.com_binding)
        for _ in range(iterations):
            model.update(q, np.zeros(robot.nv))
            for b in bindings:
                b.update(model, "velocity")
            x = self.solver.solve(self.scene.build_problem())
            qd = x[: robot.nv]
            if not np.all(np.isfinite(qd)):
                break
            q = pin.integrate(robot.model, q, qd * dt)
            err = max(float(np.linalg.norm(b.error[:3])) for b in self.bindings.values())
            if err < tol and float(np.abs(qd).max()) < 1e-3:
                break
        self.posture.task.weights = posture_w
        return q

    # -- objects ---------------------------------------------------------------------
    def _attach(self, plan: Plan) -> None:
        m, d = self.sim.model, self.sim.data
        m.eq_active0[:] = 0
        d.eq_active[:] = 0
        carried = {c.body for c in plan.carriers if c.body is not None}
        parked = [o.name for o in self.family.objects if not o.fixed and o.name not in carried]
        for k, name in enumerate(parked):
            self._place(name, pin.SE3(np.eye(3), np.array([0.0, 2.0 + 0.3 * k, 0.05])))
        for c in plan.carriers:
            if c.body is None:
                continue
            self._place(c.body, c.path(0.0))
        # The welds take their relative poses from the body poses, which only exist
        # once the placed configuration has gone through the kinematics.
        mujoco.mj_forward(m, d)
        for name in parked:
            self._weld(f"{name}@park", name, None)
        for c in plan.carriers:
            if c.body is None:
                continue
            for hand in c.grasps:
                self._weld(f"{c.body}@{hand}", c.body, hand)
        for hand, body in plan.fixed_bodies.items():
            self._weld(f"{body}@{hand}", body, hand)
        mujoco.mj_forward(m, d)

    def _place(self, body: str, pose: pin.SE3) -> None:
        qadr, vadr = self._free[body]
        d = self.sim.data
        quat = pin.Quaternion(pose.rotation)
        d.qpos[qadr : qadr + 3] = pose.translation
        d.qpos[qadr + 3 : qadr + 7] = [quat.w, quat.x, quat.y, quat.z]
        d.qvel[vadr : vadr + 6] = 0.0

    def _object_pose(self, body: str) -> pin.SE3:
        return self._body_pose(self._body_ids[body])

    def _body_pose(self, bid: int) -> pin.SE3:
        d = self.sim.data
        return pin.SE3(d.xmat[bid].reshape(3, 3).copy(), d.xpos[bid].copy())

    def _weld(self, eq_name: str, body: str, hand: str | None) -> None:
        m, d = self.sim.model, self.sim.data
        i = self._eq[eq_name]
        b1 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        b2 = (
            0
            if hand is None
            else mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, _hand_body(self.robot, hand))
        )
        # relpose = pose of body2 in body1 at this instant, so the weld starts unstrained.
        rel = self._body_pose(b1).actInv(self._body_pose(b2))
        quat = pin.Quaternion(rel.rotation)
        m.eq_data[i, :3] = 0.0
        m.eq_data[i, 3:6] = rel.translation
        m.eq_data[i, 6:10] = [quat.w, quat.x, quat.y, quat.z]
        m.eq_data[i, 10] = 1.0
        d.eq_active[i] = 1

    def place_fixed(self, body: str, pose: pin.SE3) -> None:
        """Move a static object (board, bar, table top) to ``pose`` (world)."""
        m = self.sim.model
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        quat = pin.Quaternion(pose.rotation)
        m.body_pos[bid] = pose.translation
        m.body_quat[bid] = [quat.w, quat.x, quat.y, quat.z]

    # -- demonstrating ---------------------------------------------------------------
    def perform(self, context_id: str, rng: np.random.Generator) -> DemoResult:
        """Perform and record one demonstration of ``context_id``."""
        fam = self.family
        values = fam.schema.validate(fam.context(context_id))
        # A fresh solver (no warm start from the previous demonstration): a
        # demonstration then depends on its seed only, to the last bit.
        self.solver = QPSolver()
        self.loop = self._make_loop()
        plan = fam.plan(values, self.home, rng)
        for body, pose in plan.static_poses.items():
            self.place_fixed(body, pose)
        q_start = self.reach(plan.hand_targets(0.0))
        self.sim.reset(q_start)
        self._attach(plan)
        self.loop.reset_reference()
        self.posture.set_target(q=q_start[self.robot.actuated_q])
        com_target = self._com(q_start)
        if self.floating:
            com_target[:2] = self.home_com[:2] if plan.com is None else plan.com[:2]
            self.com_binding.set_target(position=com_target)
            self.standing.hold(q_start, com_target[:2])
            feet0 = self.feet()
        profile = self.teacher.draw(plan.duration, 1.0 / CONTROL_HZ, rng)
        sim = self.sim
        recorder = Recorder(
            self.robot,
            fam.frames,
            lambda: (sim.time, sim.q, sim.v),
            rate_hz=CONTROL_HZ,
            schema=fam.schema,
        )
        recorder.start(background=False)
        fallbacks0 = self.loop.fallback_count
        rest = int(REST * CONTROL_HZ)
        err = 0.0
        margin, slip = np.inf, 0.0
        start_targets = plan.hand_targets(0.0)
        end_targets = plan.hand_targets(1.0)

        def noise(i: int, pose: pin.SE3, scale: float, k: int) -> pin.SE3:
            n = profile.noise[k] * scale
            return pin.SE3(pin.exp3(n[3:]) @ pose.rotation, pose.translation + n[:3])

        schedule = (
            [start_targets] * rest
            + [
                plan.hand_targets(float(profile.phase[k]), lambda i, p, s, k=k: noise(i, p, s, k))
                for k in range(len(profile.t))
            ]
            + [end_targets] * (2 * rest)
        )
        dt = 1.0 / CONTROL_HZ
        prev = schedule[0]
        held = [c for c in plan.carriers if c.body is not None]
        grasp = np.zeros(2)
        for k, targets in enumerate(schedule):
            nxt = schedule[min(k + 1, len(schedule) - 1)]
            twists = {h: _twist(targets[h], nxt[h], dt) for h in targets}
            self._set_targets(targets, twists, self.track)
            recorder.sample()
            self.loop.step()
            for c in held:
                obj = self._object_pose(c.body)
                for hand, offset in c.grasps.items():
                    grasp = np.maximum(grasp, _pose_error(obj * offset, sim.frame_pose(hand)))
            for h in self.bindings:
                if h in targets:
                    err = max(
                        err,
                        float(np.linalg.norm(sim.frame_pose(h).translation - prev[h].translation)),
                    )
            prev = targets
            if self.floating:
                margin = min(margin, self.support_margin())
                slip = max(slip, float(np.abs(self.feet() - feet0).max()))
        recorder.sample()
        demo = recorder.stop(values, label=context_id)
        goal = np.zeros(2)
        for c in held:
            goal = np.maximum(goal, _pose_error(c.path(1.0), self._object_pose(c.body)))
        return DemoResult(
            demo,
            err,
            float(margin) if self.floating else None,
            self.loop.fallback_count - fallbacks0,
            profile.hesitation,
            slip if self.floating else None,
            (float(grasp[0]), float(grasp[1])),
            (float(goal[0]), float(goal[1])),
        )

    def feet(self) -> np.ndarray:
        """Horizontal positions of the soles in the simulation (m, world), shape (2, 2)."""
        from .humanoid import FEET

        return np.array([self.sim.frame_pose(f).translation[:2] for f in FEET])

    def support_margin(self) -> float:
        """Signed distance (m) of the CoM ground projection inside the feet's support box."""
        q = self.sim.q
        com = self._com(q)
        pts = []
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, q)
        for foot, (hx, hy) in zip(
            ("left_foot", "right_foot"), self.robot.contact_frames.values(), strict=True
        ):
            m = data.oMf[self.robot.frame_id(foot)]
            for sx in (-hx, hx):
                for sy in (-hy, hy):
                    pts.append((m.rotation @ np.array([sx, sy, 0.0]) + m.translation)[:2])
        return convex_margin(np.array(pts), com[:2])


def _pose_error(a: pin.SE3, b: pin.SE3) -> np.ndarray:
    """Distance (m) and rotation angle (rad) between two poses."""
    return np.array(
        [
            np.linalg.norm(b.translation - a.translation),
            np.linalg.norm(pin.log3(a.rotation.T @ b.rotation)),
        ]
    )


def _twist(a: pin.SE3, b: pin.SE3, dt: float) -> np.ndarray:
    """World-frame feed-forward twist moving pose ``a`` to ``b`` in ``dt``."""
    out = np.empty(6)
    out[:3] = (b.translation - a.translation) / dt
    out[3:] = pin.log3(b.rotation @ a.rotation.T) / dt
    return out


def convex_margin(points: np.ndarray, p: np.ndarray) -> float:
    """Signed distance of ``p`` to the boundary of the convex hull of 2-D ``points``.

    Positive inside, negative outside (m).
    """
    from scipy.spatial import ConvexHull

    hull = ConvexHull(points)
    # Facet equations n·x + c <= 0 inside, with unit normals n.
    return float(-np.max(hull.equations[:, :2] @ p + hull.equations[:, 2]))


def context_seed(seed: int, family: str, context: str, index: int) -> np.random.Generator:
    """Return the generator of demonstration ``index`` of ``family/context`` for ``seed``."""
    import zlib

    ss = np.random.SeedSequence(
        [int(seed), zlib.crc32(family.encode()), zlib.crc32(context.encode()), int(index)]
    )
    return np.random.default_rng(ss)


def summary(results: list[DemoResult]) -> dict[str, Any]:
    """Return aggregate figures of a batch of demonstrations."""
    return {
        "n": len(results),
        "max_tracking_error_m": max(r.tracking_error for r in results),
        "fallbacks": int(sum(r.fallbacks for r in results)),
        "hesitations": int(sum(r.hesitation is not None for r in results)),
    }
