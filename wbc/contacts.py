"""Rigid surface contacts of a floating-base robot: Jacobians, drift and wrench limits.

A surface contact is a robot frame whose rectangle (half sizes ``X``, ``Y`` from
``robot.contact_frames``) lies flat on the floor. Its wrench ``f = (f_x, f_y, f_z,
τ_x, τ_y, τ_z)`` is the wrench the floor exerts on the robot, expressed at the
frame origin in the axes of the contact frame (pinocchio ``LOCAL``), so that the
equations of motion read ``H q̈ + h = Sᵀ τ + Σ_j J_c,jᵀ f_j`` (2.23, B.2) with
``J_c,j`` the 6×nv ``LOCAL`` frame Jacobian.

A rigid, non-moving contact keeps the frame's spatial acceleration at zero,
``J_c q̈ + J̇_c q̇ = 0`` (2.16), where ``J̇_c q̇`` is the frame's spatial
acceleration at ``q̈ = 0`` in ``LOCAL`` axes.

The wrench is limited (linear inequalities ``C f ≤ 0`` plus ``f_z ≥ f_min``):

* friction pyramid inscribed in the Coulomb cone, ``|f_x|, |f_y| ≤ μ/√2 · f_z``;
* centre of pressure inside the rectangle, ``|τ_y| ≤ X f_z``, ``|τ_x| ≤ Y f_z``
  (``CoP = (−τ_y, τ_x)/f_z``);
* torsional friction, conservatively ``|τ_z| ≤ μ/√2 · min(X, Y) · f_z``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .robot_model import RobotModel

__all__ = ["CONSTRAINT_ROWS", "Contact", "ContactSet", "wrench_constraint_matrix"]

_LOCAL = pin.ReferenceFrame.LOCAL

#: inequality rows per surface contact (4 friction, 4 CoP, 2 torsion)
CONSTRAINT_ROWS = 10


def wrench_constraint_matrix(friction: float, half_x: float, half_y: float) -> np.ndarray:
    """Rows ``C`` (10×6) with ``C f ≤ 0`` for a contact wrench ``f`` in contact axes.

    Args:
        friction: Coulomb friction coefficient μ (> 0).
        half_x: half length of the contact rectangle along the frame's x axis (m).
        half_y: half width along the frame's y axis (m).

    Returns:
        The matrix; together with ``f_z ≥ 0`` it bounds friction, CoP and torsion.
    """
    mu = friction / np.sqrt(2.0)
    C = np.zeros((CONSTRAINT_ROWS, 6))
    fx, fy, fz, tx, ty, tz = range(6)
    rows = [
        (fx, 1.0, mu),
        (fx, -1.0, mu),
        (fy, 1.0, mu),
        (fy, -1.0, mu),
        (ty, 1.0, half_x),
        (ty, -1.0, half_x),
        (tx, 1.0, half_y),
        (tx, -1.0, half_y),
        (tz, 1.0, mu * min(half_x, half_y)),
        (tz, -1.0, mu * min(half_x, half_y)),
    ]
    for i, (col, sign, bound) in enumerate(rows):
        C[i, col] = sign
        C[i, fz] = -bound
    return C


@dataclass(frozen=True)
class Contact:
    """One surface contact.

    Attributes:
        name: the name it was requested by (task frame or pinocchio frame name).
        frame: pinocchio frame name.
        frame_id: pinocchio frame id.
        half_size: half sizes ``(X, Y)`` of the CoP rectangle (m), the robot's
            contact rectangle less the support margin.
    """

    name: str
    frame: str
    frame_id: int
    half_size: tuple[float, float]


class ContactSet:
    """Named surface contacts of a robot model and their per-cycle quantities.

    Args:
        model: the robot model (its kinematics must be updated before each use).
        frames: contact names: keys of ``robot.contact_frames`` (``"left_sole"``) or
            task frames mapping to them (``"left_foot"``).
        friction: friction coefficient μ of the floor (> 0).
        min_normal_force: lower bound ``f_min`` on each normal force (N, ≥ 0).
        floor_height: height of the floor plane (m).
        tolerance: largest distance of a contact frame from the floor and largest
            tilt of its normal (m and rad) accepted by :meth:`check_on_floor`.
        support_margin: distance (m) by which the CoP rectangle is shrunk on every
            side: a CoP on the very edge lets a real foot start to roll.

    Raises:
        KeyError: a frame is unknown or not a contact frame of the robot, naming it.
        ValueError: duplicate contacts, bad ``friction``, ``min_normal_force`` or
            ``tolerance``.
    """

    def __init__(
        self,
        model: RobotModel,
        frames: Sequence[str],
        friction: float = 0.7,
        min_normal_force: float = 0.0,
        floor_height: float = 0.0,
        tolerance: float = 0.01,
        support_margin: float = 0.01,
    ):
        if isinstance(frames, str):
            raise ValueError("contacts must be a list of frame names, got a string")
        robot = model.robot
        contacts: list[Contact] = []
        seen: set[int] = set()
        for name in frames:
            try:
                fid = model.frame_index(name)
            except KeyError as err:
                raise KeyError(f"contacts: {err.args[0]}") from None
            frame = model.model.frames[fid].name
            if frame not in robot.contact_frames:
                known = ", ".join(robot.contact_frames) or "none"
                raise KeyError(
                    f"contacts: frame {name!r} of robot {robot.name!r} is not a contact "
                    f"frame; contact frames: {known}"
                )
            if fid in seen:
                raise ValueError(f"contacts: {name!r} is given twice")
            seen.add(fid)
            hx, hy = (float(s) for s in robot.contact_frames[frame])
            if not np.isfinite(support_margin) or not 0 <= support_margin < min(hx, hy):
                raise ValueError(
                    f"support_margin must be in [0, {min(hx, hy)}) for contact {name!r}, "
                    f"got {support_margin!r}"
                )
            hx, hy = hx - support_margin, hy - support_margin
            contacts.append(Contact(name, frame, fid, (hx, hy)))
        for field, value in (("friction", friction), ("tolerance", tolerance)):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{field} must be positive, got {value!r}")
        if not np.isfinite(min_normal_force) or min_normal_force < 0:
            raise ValueError(f"min_normal_force must be non-negative, got {min_normal_force!r}")
        if not np.isfinite(floor_height):
            raise ValueError(f"floor_height must be finite, got {floor_height!r}")
        self.model = model
        self.contacts = tuple(contacts)
        self.friction = float(friction)
        self.min_normal_force = float(min_normal_force)
        self.floor_height = float(floor_height)
        self.tolerance = float(tolerance)
        self.ids = np.array([c.frame_id for c in contacts], dtype=int)
        #: constant wrench inequality rows ``C f ≤ 0`` of all contacts (block diagonal)
        self.wrench_constraints = np.zeros((CONSTRAINT_ROWS * len(contacts), 6 * len(contacts)))
        for j, c in enumerate(contacts):
            self.wrench_constraints[
                CONSTRAINT_ROWS * j : CONSTRAINT_ROWS * (j + 1), 6 * j : 6 * j + 6
            ] = wrench_constraint_matrix(self.friction, *c.half_size)

    def __len__(self) -> int:
        return len(self.contacts)

    @property
    def names(self) -> tuple[str, ...]:
        """Contact names as requested."""
        return tuple(c.name for c in self.contacts)

    @property
    def dim(self) -> int:
        """Size of the stacked contact wrenches (6 per contact)."""
        return 6 * len(self.contacts)

    def normal_force_indices(self) -> np.ndarray:
        """Indices of ``f_z`` in the stacked wrench vector."""
        return np.arange(len(self.contacts)) * 6 + 2

    # -- per cycle -------------------------------------------------------------------
    def check_on_floor(self) -> None:
        """Check that every contact rests flat on the floor in the model's state.

        Raises:
            ValueError: a contact frame is farther than ``tolerance`` from the floor or
                its normal is tilted by more than ``tolerance`` rad; names the contact.
        """
        oMf = self.model.data.oMf
        for c in self.contacts:
            M = oMf[c.frame_id]
            height = float(M.translation[2] - self.floor_height)
            tilt = float(np.arccos(np.clip(M.rotation[2, 2], -1.0, 1.0)))
            if abs(height) > self.tolerance or tilt > self.tolerance:
                raise ValueError(
                    f"contact {c.name!r} is off the floor: height {height:+.4f} m, "
                    f"tilt {tilt:.4f} rad (tolerance {self.tolerance})"
                )

    def jacobian(self, data: pin.Data, out: np.ndarray) -> np.ndarray:
        """Stacked contact Jacobians ``J_c`` in contact axes (6k×nv) into ``out``.

        Args:
            data: pinocchio data with joint Jacobians and frame placements computed
                (``computeJointJacobians`` or ``computeAllTerms`` plus frame placements).
            out: the 6k×nv buffer.
        """
        model = self.model.model
        for j, fid in enumerate(self.ids):
            out[6 * j : 6 * j + 6] = pin.getFrameJacobian(model, data, int(fid), _LOCAL)
        return out

    def drift(self, data: pin.Data, out: np.ndarray) -> np.ndarray:
        """Stacked ``J̇_c q̇`` (6k) into ``out``: spatial frame accelerations at ``q̈ = 0``.

        Args:
            data: pinocchio data after a forward pass with ``(q, q̇, 0)``
                (``forwardKinematics`` with zero acceleration or ``computeAllTerms``).
            out: the 6k buffer.
        """
        model = self.model.model
        for j, fid in enumerate(self.ids):
            out[6 * j : 6 * j + 6] = pin.getFrameAcceleration(model, data, int(fid), _LOCAL).vector
        return out

    def slip(self, reference: Sequence[pin.SE3]) -> np.ndarray:
        """Horizontal displacement (m) of every contact frame from ``reference`` poses."""
        oMf = self.model.data.oMf
        return np.array(
            [
                np.linalg.norm(oMf[c.frame_id].translation[:2] - r.translation[:2])
                for c, r in zip(self.contacts, reference, strict=True)
            ]
        )

    def describe(self) -> dict:
        """Configuration as plain data."""
        return {
            "contacts": [
                {"name": c.name, "frame": c.frame, "half_size": list(c.half_size)}
                for c in self.contacts
            ],
            "friction": self.friction,
            "min_normal_force": self.min_normal_force,
            "floor_height": self.floor_height,
        }
