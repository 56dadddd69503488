"""MuJoCo simulation of a catalog robot with joint servos or torque control.

The simulation speaks pinocchio's conventions (``q``, ``v`` as in
:class:`robots.Robot`) so that controllers never see MuJoCo's layout. Two
actuation modes, as on the thesis robots (section 6.2.2):

* servo mode: a joint position (and velocity) reference tracked by stiff joint PD,
  computed by MuJoCo's position actuators (implicit damping, stable at 1 kHz);
* torque mode: a feed-forward torque plus an optional low-gain joint PD.
"""

from __future__ import annotations

import copy
import math
from typing import NamedTuple

import mujoco
import numpy as np
import pinocchio as pin

from robots import Robot


class SimulationDiverged(RuntimeError):
    """A physics step produced a non-finite state; the state before it was restored."""


class ContactForce(NamedTuple):
    """Force of one contact on the robot, in world coordinates.

    Attributes:
        body: name of the robot body in contact.
        position: contact point (m).
        force: force applied to the robot body (N).
    """

    body: str
    position: np.ndarray
    force: np.ndarray


class Simulation:
    """A MuJoCo simulation of ``robot`` at a fixed physics rate.

    Args:
        robot: the catalog robot.
        physics_hz: physics rate (Hz); the model's timestep is set to ``1/physics_hz``.
        model: an ``MjModel`` compiled from a copy of ``robot.mj_spec`` with extra
            bodies appended (objects, obstacles); default ``robot.mj_model``.
    """

    def __init__(self, robot: Robot, physics_hz: float = 1000.0, model=None):
        if not np.isfinite(physics_hz) or physics_hz <= 0:
            raise ValueError(f"physics_hz must be positive, got {physics_hz}")
        self.robot = robot
        # Each simulation owns its model: gains, gravity compensation and the timestep
        # are changed at run time and must not leak into other simulations.
        self.model = copy.copy(model if model is not None else robot.mj_model)
        self.model.opt.timestep = 1.0 / physics_hz
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
        self._motor = np.array([names.index(f"tau_{j}") for j in robot.actuated_joints])
        self._servo = np.array([names.index(f"servo_{j}") for j in robot.actuated_joints])
        self._qpos_adr = np.array(
            [
                m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                for j in robot.actuated_joints
            ]
        )
        self._dof_adr = np.array(
            [
                m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                for j in robot.actuated_joints
            ]
        )
        self._robot_nq, self._robot_nv = robot.nq, robot.nv
        self._n_act = len(robot.actuated_joints)
        # Fixed-base servos compensate gravity as the arms' joint controllers do; a
        # floating base cannot (gravcomp would make the whole robot weightless).
        self._gravcomp_bodies = (
            np.arange(1, robot.mj_model.nbody) if not robot.floating_base else np.arange(0)
        )
        self.kp = robot.servo_kp.copy()
        self.kv = robot.servo_kv.copy()
        self.mode = "init"
        self.reset(robot.q0)

    # -- state -----------------------------------------------------------------------
    def reset(self, q: np.ndarray | None = None, v: np.ndarray | None = None) -> None:
        """Set the robot state (pinocchio ``q``, ``v``), zero time, hold ``q`` in servo mode."""
        q = self.robot.q0 if q is None else np.asarray(q, dtype=float)
        if q.shape != (self._robot_nq,):
            raise ValueError(f"q must have shape ({self._robot_nq},), got {q.shape}")
        v = np.zeros(self._robot_nv) if v is None else np.asarray(v, dtype=float)
        if v.shape != (self._robot_nv,):
            raise ValueError(f"v must have shape ({self._robot_nv},), got {v.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise ValueError("q and v must be finite")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[: self._robot_nq] = self.robot.q_to_mj(q)
        self.data.qvel[: self._robot_nv] = self.robot.v_to_mj(q, v)
        mujoco.mj_forward(self.model, self.data)
        self.set_position_reference(q[self.robot.actuated_q])

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return float(self.data.time)

    @property
    def dt(self) -> float:
        """Physics step (s)."""
        return float(self.model.opt.timestep)

    @property
    def q(self) -> np.ndarray:
        """Robot configuration (pinocchio convention)."""
        return self.robot.q_from_mj(self.data.qpos[: self._robot_nq])

    @property
    def v(self) -> np.ndarray:
        """Robot velocity (pinocchio convention)."""
        return self.robot.v_from_mj(self.q, self.data.qvel[: self._robot_nv])

    @property
    def joint_positions(self) -> np.ndarray:
        """Positions of the actuated joints (rad or m)."""
        return self.data.qpos[self._qpos_adr].copy()

    @property
    def joint_velocities(self) -> np.ndarray:
        """Velocities of the actuated joints (rad/s or m/s)."""
        return self.data.qvel[self._dof_adr].copy()

    @property
    def applied_torque(self) -> np.ndarray:
        """Total actuator torque on each actuated joint after the last step (N·m or N)."""
        return self.data.qfrc_actuator[self._dof_adr].copy()

    def frame_pose(self, task_frame: str) -> pin.SE3:
        """World pose of a task frame (or any robot site) from MuJoCo."""
        sid = self.robot.mj_site_id(task_frame)
        if sid < 0:
            return pin.SE3.Identity()
        return pin.SE3(
            self.data.site_xmat[sid].reshape(3, 3).copy(), self.data.site_xpos[sid].copy()
        )

    def contact_forces(self) -> list[ContactForce]:
        """Forces of all active contacts on robot bodies (world frame)."""
        m, d = self.model, self.data
        out = []
        wrench = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            mujoco.mj_contactForce(m, d, i, wrench)
            frame = c.frame.reshape(3, 3)
            f_world = frame.T @ wrench[:3]  # force on geom2 from geom1, world coordinates
            for geom, sign in ((c.geom1, -1.0), (c.geom2, 1.0)):
                body = m.geom_bodyid[geom]
                if body > 0:
                    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body)
                    out.append(ContactForce(name, c.pos.copy(), sign * f_world))
        return out

    # -- actuation -------------------------------------------------------------------
    def _set_servo_gains(self, kp: np.ndarray, kv: np.ndarray) -> None:
        m = self.model
        m.actuator_gainprm[self._servo, 0] = kp
        m.actuator_biasprm[self._servo, 1] = -kp
        m.actuator_biasprm[self._servo, 2] = -kv

    def _check(self, name: str, value, size: int) -> np.ndarray:
        arr = value if type(value) is np.ndarray else np.asarray(value, dtype=float)
        if arr.shape != (size,):
            raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
        if not math.isfinite(arr.sum()):  # NaN and inf propagate into the sum
            raise ValueError(f"{name} must be finite")
        return arr

    def set_position_reference(self, q_ref, qd_ref=None) -> None:
        """Servo mode: track joint positions (and velocities) of the actuated joints.

        Args:
            q_ref: reference positions of the actuated joints (rad or m).
            qd_ref: reference velocities (rad/s); its damping term is fed forward.
        """
        n = self._n_act
        q_ref = self._check("q_ref", q_ref, n)
        if self.mode != "servo":
            self._set_servo_gains(self.kp, self.kv)
            self.model.body_gravcomp[self._gravcomp_bodies] = 1.0
            self.mode = "servo"
        ctrl = self.data.ctrl
        ctrl[self._servo] = q_ref
        if qd_ref is None:
            ctrl[self._motor] = 0.0
        else:
            ctrl[self._motor] = self.kv * self._check("qd_ref", qd_ref, n)

    def set_torque(self, tau, kp=None, kd=None, q_ref=None, qd_ref=None) -> None:
        """Torque mode: feed-forward ``tau`` plus an optional low-gain joint PD.

        Args:
            tau: feed-forward torques of the actuated joints (N·m or N).
            kp: PD stiffness per joint (default 0: pure torque control).
            kd: PD damping per joint (default 0).
            q_ref: PD position reference (required when ``kp`` is given).
            qd_ref: PD velocity reference (default 0).
        """
        n = len(self._motor)
        tau = self._check("tau", tau, n)
        kp = np.zeros(n) if kp is None else self._check("kp", np.broadcast_to(kp, (n,)), n)
        kd = np.zeros(n) if kd is None else self._check("kd", np.broadcast_to(kd, (n,)), n)
        if np.any(kp < 0) or np.any(kd < 0):
            raise ValueError("kp and kd must be non-negative")
        if q_ref is None:
            if np.any(kp > 0):
                raise ValueError("q_ref is required when kp > 0")
            q_ref = self.joint_positions
        q_ref = self._check("q_ref", q_ref, n)
        qd_ref = np.zeros(n) if qd_ref is None else self._check("qd_ref", qd_ref, n)
        self._set_servo_gains(kp, kd)
        self.model.body_gravcomp[self._gravcomp_bodies] = 0.0
        self.mode = "torque"
        self.data.ctrl[self._servo] = q_ref
        self.data.ctrl[self._motor] = tau + kd * qd_ref

    def apply_external_force(self, body: str, force, torque=(0.0, 0.0, 0.0)) -> None:
        """Apply a world-frame force (N) and torque (N·m) at a body's origin until cleared.

        Pass zeros to clear it.
        """
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            raise KeyError(f"no body {body!r} in the simulation")
        self.data.xfrc_applied[bid, :3] = self._check("force", force, 3)
        self.data.xfrc_applied[bid, 3:] = self._check("torque", torque, 3)

    # -- stepping --------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps.

        Raises:
            SimulationDiverged: the steps left a non-finite state (or MuJoCo flagged a
                bad acceleration and reset itself); the state from before this call is
                restored.
        """
        m, d = self.model, self.data
        snapshot = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time)
        warning = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        warnings_before = warning.number
        mujoco.mj_step(m, d, nstep=n)
        if warning.number == warnings_before and math.isfinite(d.qpos.sum() + d.qvel.sum()):
            return
        warning.number = warnings_before
        d.qpos[:], d.qvel[:], d.act[:], d.time = snapshot
        mujoco.mj_forward(m, d)
        raise SimulationDiverged(
            f"simulation of {self.robot.name!r} diverged within {n} step(s) after "
            f"t = {d.time:.4f} s; state restored to before the call"
        )
