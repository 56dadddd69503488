"""A recorded demonstration: time series of the robot state and of the candidate constraints.

For task frames ``F_1 … F_F`` the candidate constraints (4.4, 4.6) are the
relative pose and twist of every unordered pair ``(F_i, F_j)``, ``i < j``, in the
order of :func:`frame_pairs`: the pose of ``F_j`` (tip) in ``F_i`` (root),
expressed in ``F_i``, as ``[position (m), so(3) rotation vector (rad)]``, and the
twist ``[linear (m/s), angular (rad/s)]`` of the same motion, expressed in
``F_i``. ``F`` frames give ``F(F-1)/2`` pairs and ``M = 3F(F-1)`` pose variables
(eq. 4.6).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .context import ContextSchema

POSE_LABELS = ("x", "y", "z", "rx", "ry", "rz")


def frame_pairs(frames: Sequence[str]) -> list[tuple[str, str]]:
    """Return the unordered task-frame pairs ``(root, tip)`` in canonical order."""
    frames = list(frames)
    if len(set(frames)) != len(frames):
        raise ValueError(f"task frames must be distinct, got {frames}")
    return list(itertools.combinations(frames, 2))


def constraint_names(frames: Sequence[str]) -> list[str]:
    """Return the names ``root-tip/x`` … ``root-tip/rz`` of the M pose variables."""
    return [f"{a}-{b}/{c}" for a, b in frame_pairs(frames) for c in POSE_LABELS]


@dataclass
class Demonstration:
    """One demonstration of a task in one context.

    Attributes:
        t: time stamps (s), shape (S,), strictly increasing.
        q: configurations (pinocchio convention), shape (S, nq).
        v: joint velocities, shape (S, nv).
        frames: task-frame names; the pairs follow :func:`frame_pairs`.
        poses: relative poses, shape (S, 6P): per pair position (m) and rotation
            vector (rad) of the tip in the root, expressed in the root.
        twists: relative twists, shape (S, 6P): per pair linear (m/s) and angular
            (rad/s) velocity of the tip relative to the root, expressed in the root.
        context: context values keyed by variable name.
        label: free text (e.g. the context id ``R11``).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    frames: list[str]
    poses: np.ndarray
    twists: np.ndarray
    context: dict[str, Any] = field(default_factory=dict)
    label: str = ""

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.q = np.asarray(self.q, dtype=float)
        self.v = np.asarray(self.v, dtype=float)
        self.poses = np.asarray(self.poses, dtype=float)
        self.twists = np.asarray(self.twists, dtype=float)
        self.frames = list(self.frames)
        self.context = dict(self.context)

    @property
    def n_samples(self) -> int:
        """Number of samples S."""
        return len(self.t)

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """Frame pairs in the order of the pose blocks."""
        return frame_pairs(self.frames)

    @property
    def duration(self) -> float:
        """Recorded duration (s)."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def validate(self, schema: ContextSchema | None = None) -> Demonstration:
        """Check shapes, finiteness, time order and the context; return self.

        Raises:
            ValueError: the message names the offending field.
        """
        if self.t.ndim != 1 or len(self.t) < 2:
            raise ValueError(f"t: need a 1-D array of at least 2 samples, got shape {self.t.shape}")
        s = len(self.t)
        n_pairs = len(frame_pairs(self.frames))
        if n_pairs == 0:
            raise ValueError(f"frames: need at least two task frames, got {self.frames}")
        expect = {"q": None, "v": None, "poses": 6 * n_pairs, "twists": 6 * n_pairs}
        for name, width in expect.items():
            arr = getattr(self, name)
            if arr.ndim != 2 or arr.shape[0] != s or (width is not None and arr.shape[1] != width):
                want = f"({s}, {width if width is not None else 'n'})"
                raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
        for name in ("t", "q", "v", "poses", "twists"):
            arr = getattr(self, name)
            if not np.all(np.isfinite(arr)):
                bad = np.argwhere(~np.isfinite(arr))[0]
                raise ValueError(f"{name}: non-finite value at index {tuple(int(i) for i in bad)}")
        dt = np.diff(self.t)
        if np.any(dt <= 0):
            i = int(np.argmax(dt <= 0))
            raise ValueError(f"t: time stamps must increase strictly (t[{i + 1}] <= t[{i}])")
        if schema is not None:
            try:
                self.context = schema.validate(self.context)
            except ValueError as err:
                raise ValueError(f"context: {err}") from err
        return self

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Return the numeric fields (for persistence)."""
        return {"t": self.t, "q": self.q, "v": self.v, "poses": self.poses, "twists": self.twists}

    def meta(self) -> dict:
        """Return the JSON-compatible fields."""
        return {"frames": self.frames, "context": self.context, "label": self.label}

    @classmethod
    def from_parts(cls, arrays: Mapping[str, np.ndarray], meta: Mapping) -> Demonstration:
        """Inverse of :meth:`to_arrays` and :meth:`meta`."""
        return cls(
            t=arrays["t"],
            q=arrays["q"],
            v=arrays["v"],
            poses=arrays["poses"],
            twists=arrays["twists"],
            frames=list(meta["frames"]),
            context=dict(meta.get("context", {})),
            label=str(meta.get("label", "")),
        )
