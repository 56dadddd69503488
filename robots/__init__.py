"""Robot catalog: load a robot by name into pinocchio, MuJoCo and viser models.

Example:
    >>> import robots
    >>> robot = robots.load("dual_panda")
    >>> robot.frames["left_hand"]
    'left_panda_hand_tcp'
"""

from .catalog import load, names
from .robot import Robot

__all__ = ["Robot", "load", "names"]
