"""The robot catalog: ``names()`` and ``load(name)``, read from spec files.

The specs shipped with the package live in ``robots/specs/<name>.yaml``. Robots a
user added (:mod:`server.routers.robot_packages`) live in a user folder, one folder
per robot holding ``robot.yaml`` beside its URDF and meshes; :func:`use_user_dir`
points the catalog at it.
"""

from __future__ import annotations

import os
import threading
from importlib import resources
from pathlib import Path

from .build import build_robot
from .robot import Robot
from .spec import RobotSpec, read_spec

#: file name of a user robot's spec inside its folder
SPEC_FILE = "robot.yaml"
#: environment variable naming the user robot folder, so processes started later see it
USER_DIR_ENV = "WBC_STUDIO_ROBOTS"

_user_dir: Path | None = None
_lock = threading.Lock()


def shipped_dir() -> Path:
    """The folder of the spec files shipped with the package."""
    return Path(str(resources.files("robots") / "specs"))


def use_user_dir(path: str | Path | None) -> None:
    """Add the robots of ``path/<name>/robot.yaml`` to the catalog (None: none).

    The folder is also put in ``$WBC_STUDIO_ROBOTS``, so that processes started from
    this one (the control loop's, the jobs') find the same robots.
    """
    global _user_dir
    with _lock:
        _user_dir = Path(path) if path is not None else None
        if _user_dir is None:
            os.environ.pop(USER_DIR_ENV, None)
        else:
            os.environ[USER_DIR_ENV] = str(_user_dir)


def user_dir() -> Path | None:
    """The folder of user robots, if any (``$WBC_STUDIO_ROBOTS`` in a child process)."""
    if _user_dir is not None:
        return _user_dir
    env = os.environ.get(USER_DIR_ENV)
    return Path(env) if env else None


def _spec_files() -> dict[str, Path]:
    files = {p.stem: p for p in sorted(shipped_dir().glob("*.yaml"))}
    folder = user_dir()
    if folder is not None and folder.is_dir():
        for p in sorted(folder.glob(f"*/{SPEC_FILE}")):
            if not p.parent.name.startswith("."):  # packages being checked
                files.setdefault(p.parent.name, p)
    return files


def names() -> list[str]:
    """Return the names of the robots in the catalog."""
    return sorted(_spec_files())


def spec_path(name: str) -> Path:
    """Return the spec file of robot ``name``.

    Raises:
        KeyError: unknown robot name; the message lists the known ones.
    """
    files = _spec_files()
    if name not in files:
        raise KeyError(f"unknown robot {name!r}; known robots: {', '.join(sorted(files))}")
    return files[name]


def robot_spec(name: str) -> RobotSpec:
    """Return the validated spec of robot ``name``."""
    path = spec_path(name)
    result = read_spec(path)
    if result.name != path.stem and path.name != SPEC_FILE:
        raise ValueError(f"{path}: name {result.name!r} differs from the file name")
    return result


def load(name: str, cache_dir: str | Path | None = None) -> Robot:
    """Load a robot of the catalog.

    Args:
        name: one of :func:`names`.
        cache_dir: folder for converted meshes; default ``$WBC_STUDIO_CACHE`` or the
            user cache dir.

    Raises:
        KeyError: unknown robot name; the message lists the known ones.
        robots.spec.RobotSpecError: the spec names a field that does not hold.
    """
    path = spec_path(name)
    return build_robot(
        robot_spec(name), path.parent, Path(cache_dir) if cache_dir is not None else None
    )
