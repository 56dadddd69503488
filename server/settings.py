"""The studio's settings that survive a restart: active session, live controller, task weights.

Stored as ``<data_dir>/settings.json`` (written atomically after every change). At start
the studio restores what still fits: a session that was deleted, a scene or solver that
does not fit the robot, or a task the live scene no longer has is skipped (and logged),
never an error. Task weights are kept per robot, as the live scene's tasks are the
robot's.
"""

from __future__ import annotations

import json
import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path

from learning.files import write_atomic

__all__ = ["SETTINGS_FILE", "StudioSettings"]

log = logging.getLogger("wbc_studio")
SETTINGS_FILE = "settings.json"


@dataclass
class StudioSettings:
    """What the user chose last.

    Attributes:
        active_session_id: the session the scene showed.
        scene: the live scene (``wbc.scenes.SCENES`` name), None for the default.
        solver: the live solver, None for the default.
        tasks: robot name -> task name -> ``{"weights": [...], "activation": a}``.
        active_models: session id -> the model Reproduce and Optimize use.
        path: the settings file (None: not persisted).
    """

    active_session_id: str | None = None
    scene: str | None = None
    solver: str | None = None
    tasks: dict[str, dict[str, dict]] = field(default_factory=dict)
    active_models: dict[str, str] = field(default_factory=dict)
    path: Path | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    @classmethod
    def load(cls, data_dir: Path) -> StudioSettings:
        """The settings of ``data_dir`` (defaults when the file is missing or unreadable)."""
        path = Path(data_dir) / SETTINGS_FILE
        try:
            raw = json.loads(path.read_text())
        except FileNotFoundError:
            return cls(path=path)
        except (OSError, ValueError) as exc:
            log.warning("settings file %s unreadable (%s); using defaults", path, exc)
            return cls(path=path)
        if not isinstance(raw, dict):
            return cls(path=path)

        def text(key):
            value = raw.get(key)
            return value if isinstance(value, str) and len(value) <= 200 else None

        tasks = raw.get("tasks")
        tasks = tasks if isinstance(tasks, dict) else {}
        tasks = {
            str(robot): {str(n): dict(t) for n, t in named.items() if isinstance(t, dict)}
            for robot, named in tasks.items()
            if isinstance(named, dict)
        }
        models = raw.get("active_models")
        models = models if isinstance(models, dict) else {}
        models = {
            k: v
            for k, v in models.items()
            if isinstance(k, str) and isinstance(v, str) and len(k) <= 200 and len(v) <= 200
        }
        return cls(
            text("active_session_id"),
            text("scene"),
            text("solver"),
            tasks,
            active_models=models,
            path=path,
        )

    def save(self) -> None:
        """Write the file (atomically)."""
        if self.path is None:
            return
        with self._lock:
            data = {
                "active_session_id": self.active_session_id,
                "scene": self.scene,
                "solver": self.solver,
                "tasks": self.tasks,
                "active_models": self.active_models,
            }
            write_atomic(self.path, json.dumps(data, indent=1).encode())

    def remember_task(self, robot: str, task: dict) -> None:
        """Keep a task's weights and activation (``Task.describe()``) for ``robot``."""
        self.tasks.setdefault(robot, {})[task["name"]] = {
            "weights": list(task["weights"]),
            "activation": float(task["activation"]),
        }
        self.save()
