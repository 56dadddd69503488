"""Controllers: task-space and joint-space feedback laws, robot-agnostic (table 6.2)."""

from .acceleration import (
    CartesianAccelerationController,
    CoMPositionController,
    JointAccelerationController,
)
from .base import Controller, RepulsiveController, TrackingController, check_gain
from .cartesian import CartesianPositionController, pose_error
from .joint import JointPositionController
from .joint_limits import JointLimitAvoidance
from .potential_field import (
    PlanarPotentialField,
    RadialPotentialField,
    distance_activation,
    sigmoid,
)

__all__ = [
    "CartesianAccelerationController",
    "CartesianPositionController",
    "CoMPositionController",
    "JointAccelerationController",
    "Controller",
    "JointLimitAvoidance",
    "JointPositionController",
    "PlanarPotentialField",
    "RadialPotentialField",
    "RepulsiveController",
    "TrackingController",
    "check_gain",
    "distance_activation",
    "pose_error",
    "sigmoid",
]
