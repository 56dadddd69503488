"""Robot catalog: load a robot by name into pinocchio, MuJoCo and viser models.

Every robot is a spec file (:mod:`robots.spec`): the shipped ones in ``robots/specs``,
a user's in the folder :func:`use_user_dir` names.

Example:
    >>> import robots
    >>> robot = robots.load("dual_panda")
    >>> robot.frames["left_hand"]
    'left_panda_hand_tcp'
"""

from .catalog import load, names, robot_spec, use_user_dir
from .robot import Robot
from .spec import RobotSpec, RobotSpecError

__all__ = ["Robot", "RobotSpec", "RobotSpecError", "load", "names", "robot_spec", "use_user_dir"]
