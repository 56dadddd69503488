"""What a session's data must fit on its robot: task frames and demonstration sizes.

One path for every way data enters a session: creating a session, uploading a
demonstration (JSON or Parquet) and importing an archive all call these checks,
so an imported session cannot name a frame the robot lacks, nor hold a
demonstration whose ``q`` or ``qd`` has another size than the robot's.
"""

from __future__ import annotations

from collections.abc import Iterable

from robots import Robot
from sessions import DemoArrays, InvalidInput

__all__ = ["check_demonstration", "check_task_frames", "robot_sizes"]


def robot_sizes(robot: Robot) -> tuple[int, int]:
    """``(nq, nv)``: the configuration and velocity sizes every demonstration must have."""
    return int(robot.model.nq), int(robot.model.nv)


def check_task_frames(robot: Robot, frames: Iterable[str], field: str = "task_frames") -> None:
    """Raise :class:`InvalidInput` (``field``) for a frame that is not a task frame of ``robot``."""
    for f in frames:
        if f not in robot.frames:
            raise InvalidInput(field, f"{f!r} is not a frame of {robot.name}: {list(robot.frames)}")


def check_demonstration(robot: Robot, arrays: DemoArrays) -> None:
    """Raise :class:`InvalidInput` naming the field a demonstration does not fit ``robot`` in.

    Checks the frames of its pairs (``pairs``) and the column counts of ``q`` (``nq``) and
    ``qd`` (``nv``).
    """
    check_task_frames(robot, {f for pair in arrays.pairs for f in pair}, field="pairs")
    nq, nv = robot_sizes(robot)
    for field, arr, size, name in (("q", arrays.q, nq, "nq"), ("qd", arrays.qd, nv, "nv")):
        if arr.shape[1] != size:
            raise InvalidInput(field, f"has {arr.shape[1]} columns, the robot has {name} = {size}")
