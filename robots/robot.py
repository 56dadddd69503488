"""The loaded robot: one description seen by pinocchio, MuJoCo and viser."""

from __future__ import annotations

import functools
import io
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from .spec import RobotSpec


@dataclass(eq=False)
class Robot:
    """A robot of the catalog.

    Pinocchio conventions are the reference everywhere: ``q`` has the free-flyer
    block ``[p (world), quat (x, y, z, w)]`` first for floating bases and ``v`` its
    twist in the base frame ``[v_local, ω_local]``. MuJoCo stores the quaternion as
    (w, x, y, z) and the linear velocity in world coordinates; use the conversion
    methods. All other dofs have the same index in both.

    Attributes:
        name: catalog name.
        model: pinocchio model.
        collision_model: pinocchio collision geometry.
        visual_model: pinocchio visual geometry (STL meshes).
        mj_spec: the ``MjSpec`` the MuJoCo model was compiled from; copy it to add
            objects (appended bodies keep the robot's dof indices).
        mj_model: compiled MuJoCo model (1 kHz, implicitfast integrator).
        frames: task-frame name -> pinocchio frame name; each pinocchio frame is
            also a MuJoCo site of the same name (``universe`` is MuJoCo's world).
        q0: default posture (pinocchio ``q``).
        floating_base: whether the root is a free flyer.
        actuated_joints: names of the actuated joints, in dof order.
        contact_frames: frames usable as surface contacts (feet soles), with their
            half sizes (m) in x and y of the contact rectangle.
        servo_kp: default joint servo stiffness per actuated joint (N·m/rad).
        servo_kv: default joint servo damping per actuated joint (N·m·s/rad).
        viewer_urdf_xml: URDF text for viewers, meshes as absolute paths (DAE kept).
        description: one line for users.
        driven_frames: task frames the studio's gizmos drive.
        avoid_links: link frames whose collision geometry avoidance checks (empty: all).
        default_controller: ``(scene, solver)`` a session on this robot starts with.
        spec: the spec the robot was built from (None for robots built in code).
    """

    name: str
    model: pin.Model
    collision_model: pin.GeometryModel
    visual_model: pin.GeometryModel
    mj_spec: mujoco.MjSpec
    mj_model: mujoco.MjModel
    frames: dict[str, str]
    q0: np.ndarray
    floating_base: bool
    actuated_joints: list[str]
    servo_kp: np.ndarray
    servo_kv: np.ndarray
    viewer_urdf_xml: str
    contact_frames: dict[str, tuple[float, float]] = field(default_factory=dict)
    description: str = ""
    driven_frames: list[str] = field(default_factory=list)
    avoid_links: list[str] = field(default_factory=list)
    default_controller: tuple[str, str] = ("velocity_qp", "qp")
    spec: RobotSpec | None = None

    def driven_task(self, frame: str) -> tuple[float | list[float], str | None]:
        """Weights and reference frame of the Cartesian task driving ``frame``.

        See :meth:`robots.spec.RobotSpec.driven_task`; all six axes (weight 1, in the
        root's axes) for a robot without a spec.
        """
        return (1.0, None) if self.spec is None else self.spec.driven_task(frame)

    # -- sizes and limits -------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Size of the pinocchio configuration."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Number of dofs (6 more than the joints for a floating base)."""
        return self.model.nv

    @functools.cached_property
    def actuated_v(self) -> np.ndarray:
        """Dof (``v``) indices of the actuated joints."""
        return np.array(
            [self.model.joints[self.model.getJointId(j)].idx_v for j in self.actuated_joints]
        )

    @functools.cached_property
    def actuated_q(self) -> np.ndarray:
        """Configuration (``q``) indices of the actuated joints."""
        return np.array(
            [self.model.joints[self.model.getJointId(j)].idx_q for j in self.actuated_joints]
        )

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper position limits of the actuated joints (rad or m)."""
        return (
            self.model.lowerPositionLimit[self.actuated_q].copy(),
            self.model.upperPositionLimit[self.actuated_q].copy(),
        )

    @property
    def velocity_limit(self) -> np.ndarray:
        """Velocity limits of the actuated joints (rad/s or m/s)."""
        return self.model.velocityLimit[self.actuated_v].copy()

    @property
    def effort_limit(self) -> np.ndarray:
        """Effort limits of the actuated joints (N·m or N)."""
        return self.model.effortLimit[self.actuated_v].copy()

    def frame_id(self, task_frame: str) -> int:
        """Return the pinocchio frame id of a task frame (or of any pinocchio frame name).

        Raises:
            KeyError: unknown frame; the message lists the task frames.
        """
        name = self.frames.get(task_frame, task_frame)
        if not self.model.existFrame(name):
            raise KeyError(
                f"robot {self.name!r} has no frame {task_frame!r}; "
                f"task frames: {', '.join(self.frames)}"
            )
        return self.model.getFrameId(name)

    def mj_site_id(self, task_frame: str) -> int:
        """Return the MuJoCo site id of a task frame (-1 for the world frame)."""
        name = self.frames.get(task_frame, task_frame)
        if name == "universe":
            return -1
        sid = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid < 0:
            raise KeyError(f"robot {self.name!r} has no MuJoCo site for frame {task_frame!r}")
        return sid

    # -- state conversions -------------------------------------------------------------
    def q_to_mj(self, q: np.ndarray) -> np.ndarray:
        """Return MuJoCo ``qpos`` for pinocchio ``q``."""
        q = np.asarray(q, dtype=float)
        if not self.floating_base:
            return q.copy()
        qpos = q.copy()
        qpos[3:7] = q[[6, 3, 4, 5]]
        return qpos

    def q_from_mj(self, qpos: np.ndarray) -> np.ndarray:
        """Return pinocchio ``q`` for MuJoCo ``qpos`` (quaternion normalized)."""
        q = np.array(qpos, dtype=float)
        if self.floating_base:
            quat = qpos[[4, 5, 6, 3]]
            q[3:7] = quat / np.linalg.norm(quat)
        return q

    def v_to_mj(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return MuJoCo ``qvel`` for pinocchio ``v`` at configuration ``q``."""
        qvel = np.array(v, dtype=float)
        if self.floating_base:
            qvel[:3] = self._base_rotation(q) @ v[:3]
        return qvel

    def v_from_mj(self, q: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Return pinocchio ``v`` for MuJoCo ``qvel`` at pinocchio configuration ``q``."""
        v = np.array(qvel, dtype=float)
        if self.floating_base:
            v[:3] = self._base_rotation(q).T @ qvel[:3]
        return v

    def v_mj_map(self, q: np.ndarray) -> np.ndarray:
        """Return T with ``v_pin = T @ qvel`` (identity for fixed bases)."""
        T = np.eye(self.nv)
        if self.floating_base:
            T[:3, :3] = self._base_rotation(q).T
        return T

    @staticmethod
    def _base_rotation(q: np.ndarray) -> np.ndarray:
        x, y, z, w = q[3:7]
        return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()

    # -- viewers -------------------------------------------------------------------
    @functools.cached_property
    def urdf(self):
        """The yourdfpy URDF (with DAE visuals) for viser's ``ViserUrdf``."""
        import yourdfpy

        return yourdfpy.URDF.load(
            io.StringIO(self.viewer_urdf_xml), load_meshes=True, build_collision_scene_graph=False
        )

    def summary(self) -> str:
        """One line: name, dofs, task frames."""
        base = "floating base" if self.floating_base else "fixed base"
        return (
            f"{self.name}: {len(self.actuated_joints)} actuated dof, {base}, nq={self.nq}, "
            f"nv={self.nv}; frames: {', '.join(self.frames)}"
        )
