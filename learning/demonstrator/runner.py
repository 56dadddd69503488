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
   :class:`~wbc.standing.StandingController` (CoM task, feet as rigid contacts with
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

from wbc.composition import build
from wbc.sim import Simulation
from wbc.spec import ControllerSpec
from wbc.standing import FEET, StandingController

from ..demonstration import Demonstration
from ..recorder import Recorder
from .base import Plan, TaskFamily
from .teacher import Teacher

__all__ = ["DemoResult", "Demonstrator", "build_world", "demonstrator_spec"]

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
#: lets a bar held at one end swing visibly about the hand; five physics steps and
#: 0.95–0.99 hold it rigid to a fraction of a millimetre.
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


def demonstrator_spec(robot, hands: tuple[str, ...], kp: float = 8.0) -> ControllerSpec:
    """The velocity-level controller of the demonstrator (``velocity_qp`` + ``qp``).

    One 6-D world task per hand (P gain ``kp``, saturated at 0.6 m/s and 1.5 rad/s)
    and a faint posture. A fixed base adds joint-limit avoidance (2.20) on every joint
    whose range is wider than twice the influence distance: the hands' 6-D tasks
    leave a 7-dof arm one redundant direction (the elbow's swivel), which the faint
    posture does not steer away from a limit; without the limit task the wrist
    (joints 5, 6) ran into its limits. A floating base (whose motion the standing
    controller performs; this controller only finds the start pose, kinematically)
    holds the pelvis with the feet, so the legs keep their stance, and keeps the CoM
    over the feet with a CoM task on the hands' level with a high weight: on a strict
    level above them it drives the small-range waist joints into their limits, where
    the problem turns infeasible.

    Args:
        robot: the catalog robot.
        hands: the hand task frames.
        kp: Cartesian P gain of the hand tasks (1/s).
    """
    floating = bool(robot.floating_base)
    prio = 1 if floating else 0
    joints = list(robot.actuated_joints)
    # The waist of a humanoid has a small range: keep it near its posture so the arms,
    # not the trunk, follow the hands.
    posture_w = [1.0 if j.startswith("waist") else 0.02 for j in joints]
    sat = [0.6] * 3 + [1.5] * 3
    tasks = []
    for h in hands:
        # a hand the arm cannot turn about every axis (the robot spec's driven_tasks)
        # leaves the axes it cannot control free
        weights, ref = robot.driven_task(h)
        tasks.append(
            {
                "name": h,
                "type": "cartesian",
                "root": "world",
                "tip": h,
                "ref_frame": ref or "world",
                "weights": weights,
                "priority": prio,
                "controller": {"type": "pose", "velocity": {"kp": kp, "max_output": sat}},
            }
        )
    tasks.append(
        {
            "name": "posture",
            "type": "joint",
            "joints": "actuated",
            "weights": posture_w,
            "priority": prio,
            "controller": {"type": "joint", "target": "default", "velocity": {"kp": 1.0}},
        }
    )
    contacts: list[str] = []
    if floating:
        contacts = ["left_foot", "right_foot", "pelvis"]
        com = {
            "name": "com",
            "type": "com",
            "weights": [3.0, 3.0, 0.0],
            "priority": prio,
            "controller": {"type": "com", "velocity": {"kp": 5.0, "max_output": 0.2}},
        }
        tasks.insert(0, com)
    else:
        lo, hi = robot.position_limits
        wide = [joints[i] for i in range(len(lo)) if hi[i] - lo[i] > 2 * LIMIT_DISTANCE]
        tasks.append(
            {
                "name": "joint_limits",
                "type": "joint",
                "joints": wide,
                "weights": LIMIT_WEIGHT,
                "priority": prio,
                "controller": {
                    "type": "joint_limits",
                    "velocity": {"kp": LIMIT_GAIN, "influence_distance": LIMIT_DISTANCE},
                },
            }
        )
    return ControllerSpec.from_dict(
        {
            "robot": robot.name,
            "rate_hz": CONTROL_HZ,
            "tasks": tasks,
            "contacts": contacts,
            "scene": {"type": "velocity_qp"},
            "solver": {"type": "qp"},
        }
    )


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
        robot = self.robot
        self.floating = bool(robot.floating_base)
        #: the velocity-level controller that finds the start poses (and, on a fixed
        #: base, performs the demonstrations)
        self.wbc = build(demonstrator_spec(robot, family.hands, kp), robot)
        self.model = self.wbc.model
        self.scene = self.wbc.scene
        self.model.update(robot.q0, np.zeros(robot.nv))
        b = self.wbc.bindings
        self.hand_tasks = {h: self.wbc.tasks[h] for h in family.hands}
        self.bindings = {h: b[h] for h in family.hands}
        self.posture = b["posture"]
        self.limits = b.get("joint_limits")
        self.com_task = self.wbc.tasks.get("com")
        self.com_binding = b.get("com")
        self.standing = None
        #: hand bindings that execute the demonstrations
        self.track = self.bindings
        if self.floating:
            self.standing = StandingController(robot, self.sim, family.hands, CONTROL_HZ)
            self.track = self.standing.hand_bindings
        self.loop = self.make_loop()
        self.q_ready = robot.q0.copy()
        for joint, angle in family.posture.items():
            if not robot.model.existJointName(joint):
                raise KeyError(f"posture: {family.name} names unknown joint {joint!r}")
            self.q_ready[robot.model.joints[robot.model.getJointId(joint)].idx_q] = angle
        self.home = self.hand_poses(robot.q0)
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
    def hand_poses(self, q: np.ndarray) -> dict[str, pin.SE3]:
        """World poses of the family's hands in configuration ``q``."""
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, q)
        return {h: pin.SE3(data.oMf[self.robot.frame_id(h)]) for h in self.family.hands}

    def _com(self, q: np.ndarray) -> np.ndarray:
        return pin.centerOfMass(self.robot.model, self.robot.model.createData(), q).copy()

    @property
    def solver(self):
        """The solver of the velocity-level controller."""
        return self.wbc.solver

    @solver.setter
    def solver(self, solver) -> None:
        self.wbc.solver = solver

    def make_loop(self):
        """Return a control loop with a fresh solver (velocity servos, or torque mode).

        A fresh solver (no warm start from the previous demonstration) makes a
        demonstration depend on its seed only, to the last bit.
        """
        self.wbc.new_solver()
        if self.standing is not None:
            return self.standing.make_loop()
        return self.wbc.make_loop(self.sim, CONTROL_HZ)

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
        robot = self.robot
        q = self.q_ready.copy()
        self._set_targets(targets, {h: np.zeros(6) for h in targets})
        self.posture.set_target(q=q[robot.actuated_q])
        posture_w = self.posture.task.weights.copy()
        # A faint posture only resolves the redundancy: the hands must reach the start.
        self.posture.task.weights = 1e-3 * posture_w
        if self.com_task is not None:
            self.com_binding.set_target(position=self.home_com)
        dt = 1.0 / CONTROL_HZ
        for _ in range(iterations):
            x = self.wbc.compute(q, np.zeros(robot.nv))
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
    def attach_objects(self, plan: Plan) -> None:
        """Place the objects of ``plan`` at their start poses and weld them to their hands.

        Objects the plan does not carry are parked out of reach; static objects are
        welded to the hands that hold them.
        """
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
        self.loop = self.make_loop()
        plan = fam.plan(values, self.home, rng)
        for body, pose in plan.static_poses.items():
            self.place_fixed(body, pose)
        q_start = self.reach(plan.hand_targets(0.0))
        self.sim.reset(q_start)
        self.attach_objects(plan)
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
