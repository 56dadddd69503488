"""Record demonstrations from a running robot model at a fixed rate (section 4.4).

The recorder only needs pinocchio: it takes a ``robots.Robot`` (or a bare
``pin.Model``), the task frames, and a state source returning ``(t, q, v)``. It
computes the relative pose and twist of every frame pair itself, so it does not
depend on the controller package.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple, Protocol

import numpy as np
import pinocchio as pin

from wbc.so3 import log3

from .context import ContextSchema
from .demonstration import Demonstration, frame_pairs

StateSource = Callable[[], tuple[float, np.ndarray, np.ndarray]]


class RobotLike(Protocol):
    """What the recorder needs of a ``robots.Robot``."""

    model: pin.Model

    def frame_id(self, task_frame: str) -> int:
        """Return the pinocchio frame id of a task frame."""


class RelativeMotion(NamedTuple):
    """Relative poses and twists of all frame pairs at one instant.

    Attributes:
        poses: shape (6P,), per pair ``[p (m), log3 rotation (rad)]`` of the tip in the root.
        twists: shape (6P,), per pair ``[ṗ (m/s), ω (rad/s)]`` expressed in the root.
    """

    poses: np.ndarray
    twists: np.ndarray


class RelativeKinematics:
    """Relative pose/twist of frame pairs computed with pinocchio (4.3, fig. 4.2).

    For root ``a`` and tip ``b`` with world poses ``(R_a, p_a)``, ``(R_b, p_b)`` and
    world-aligned velocities ``(v_a, ω_a)``, ``(v_b, ω_b)`` of the frame origins:
    ``p = R_aᵀ (p_b − p_a)``, ``R = R_aᵀ R_b``,
    ``ṗ = R_aᵀ (v_b − v_a − ω_a × (p_b − p_a))`` and ``ω = R_aᵀ (ω_b − ω_a)``,
    i.e. the time derivative of the relative pose seen from the root frame.

    Args:
        robot: a ``robots.Robot`` or a ``pin.Model``.
        frames: task-frame names (for a bare model: pinocchio frame names;
            ``"world"`` maps to ``"universe"``).
    """

    def __init__(self, robot: RobotLike | pin.Model, frames: Sequence[str]):
        if isinstance(robot, pin.Model):
            self.model = robot
            ids = []
            for f in frames:
                name = "universe" if f == "world" else f
                if not robot.existFrame(name):
                    raise KeyError(f"frames: model has no frame {f!r}")
                ids.append(robot.getFrameId(name))
        else:
            self.model = robot.model
            ids = [robot.frame_id(f) for f in frames]
        self.frames = list(frames)
        self.pairs = frame_pairs(self.frames)
        index = {f: i for i, f in enumerate(self.frames)}
        self._ids = ids
        self._pair_index = [(index[a], index[b]) for a, b in self.pairs]
        self.data = self.model.createData()

    def compute(self, q: np.ndarray, v: np.ndarray) -> RelativeMotion:
        """Return the relative poses and twists of all pairs for state ``(q, v)``."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.model.nq,):
            raise ValueError(f"q: expected shape ({self.model.nq},), got {q.shape}")
        if v.shape != (self.model.nv,):
            raise ValueError(f"v: expected shape ({self.model.nv},), got {v.shape}")
        pin.forwardKinematics(self.model, self.data, q, v)
        pin.updateFramePlacements(self.model, self.data)
        rot, pos, lin, ang = [], [], [], []
        for fid in self._ids:
            m = self.data.oMf[fid]
            vel = pin.getFrameVelocity(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
            rot.append(m.rotation)
            pos.append(m.translation)
            lin.append(vel.linear)
            ang.append(vel.angular)
        n = len(self.pairs)
        rel_rot = np.empty((n, 3, 3))
        poses = np.empty((n, 6))
        twists = np.empty((n, 6))
        for k, (i, j) in enumerate(self._pair_index):
            ra = rot[i]
            d = pos[j] - pos[i]
            rel_rot[k] = ra.T @ rot[j]
            poses[k, :3] = ra.T @ d
            twists[k, :3] = ra.T @ (lin[j] - lin[i] - np.cross(ang[i], d))
            twists[k, 3:] = ra.T @ (ang[j] - ang[i])
        poses[:, 3:] = log3(rel_rot)
        return RelativeMotion(poses.reshape(-1), twists.reshape(-1))


class Recorder:
    """Sample a running robot between :meth:`start` and :meth:`stop` at a fixed rate.

    Sampling runs on a background thread that calls ``source()`` every
    ``1/rate_hz`` seconds of wall time (deadline-based, so the rate does not drift).
    :meth:`sample` takes one sample on the caller's thread instead, for callers that
    drive the loop themselves.

    Args:
        robot: a ``robots.Robot`` or a ``pin.Model``.
        frames: task frames whose pairs are recorded.
        source: callable returning ``(t (s), q, v)`` of the running robot.
        rate_hz: sampling rate (Hz).
        schema: context schema used to validate the context given to :meth:`stop`.
    """

    def __init__(
        self,
        robot: RobotLike | pin.Model,
        frames: Sequence[str],
        source: StateSource,
        rate_hz: float = 100.0,
        schema: ContextSchema | None = None,
    ):
        if not np.isfinite(rate_hz) or rate_hz <= 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.kinematics = RelativeKinematics(robot, frames)
        self.source = source
        self.rate_hz = float(rate_hz)
        self.schema = schema
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._clear()

    def _clear(self) -> None:
        self._t: list[float] = []
        self._q: list[np.ndarray] = []
        self._v: list[np.ndarray] = []
        self._poses: list[np.ndarray] = []
        self._twists: list[np.ndarray] = []

    @property
    def recording(self) -> bool:
        """Whether the background sampler runs."""
        return self._thread is not None

    @property
    def n_samples(self) -> int:
        """Samples taken since the last start."""
        with self._lock:
            return len(self._t)

    def sample(self) -> None:
        """Take one sample from the source now."""
        t, q, v = self.source()
        rel = self.kinematics.compute(q, v)
        with self._lock:
            if self._t and t <= self._t[-1]:
                return  # the source has not advanced; a duplicate stamp would break validation
            self._t.append(float(t))
            self._q.append(np.array(q, dtype=float))
            self._v.append(np.array(v, dtype=float))
            self._poses.append(rel.poses)
            self._twists.append(rel.twists)

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        deadline = time.monotonic()
        while not self._stop.is_set():
            self.sample()
            deadline += period
            delay = deadline - time.monotonic()
            if delay < 0:
                deadline = time.monotonic()  # overrun: skip missed ticks instead of bursting
                continue
            self._stop.wait(delay)

    def start(self, background: bool = True) -> None:
        """Discard previous samples and start recording (on a thread if ``background``)."""
        if self.recording:
            raise RuntimeError("recorder is already recording")
        with self._lock:
            self._clear()
        if background:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
            self._thread.start()

    def stop(self, context: Mapping[str, Any] | None = None, label: str = "") -> Demonstration:
        """Stop recording and return the validated demonstration.

        Raises:
            ValueError: fewer than two samples, or the context does not fit the schema.
        """
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
        with self._lock:
            if len(self._t) < 2:
                raise ValueError(f"t: a demonstration needs at least 2 samples, got {len(self._t)}")
            demo = Demonstration(
                t=np.array(self._t),
                q=np.array(self._q),
                v=np.array(self._v),
                frames=self.kinematics.frames,
                poses=np.array(self._poses),
                twists=np.array(self._twists),
                context=dict(context or {}),
                label=label,
            )
        return demo.validate(self.schema)
