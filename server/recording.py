"""Recording a demonstration from the live loop.

The loop's hook stores ``(t, q, v)`` at ``rate_hz`` (every k-th cycle); at stop the
relative pose and twist of every pair of the session's task frames is computed
for each sample (4.6) and the arrays become a :class:`sessions.DemoArrays`.
With a journal (:class:`sessions.journal.RecordingJournal`) every sample is also
appended to disk as it comes, so a crash loses at most one flush period.
"""

from __future__ import annotations

import threading

import numpy as np

from learning.recorder import RelativeKinematics
from sessions import DemoArrays, InvalidInput, SessionInfo
from sessions.journal import RecordingJournal

from .live import LiveLoop


class Recording:
    """One running recording.

    Args:
        loop: the live loop to sample.
        session: the session the demonstration belongs to.
        context: its (validated) context.
        label: its label.
        rate_hz: sampling rate (Hz), at most the loop rate.
        journal: where the samples are appended as they come, or None.
    """

    def __init__(
        self,
        loop: LiveLoop,
        session: SessionInfo,
        context: dict,
        label: str = "",
        rate_hz: float = 50.0,
        journal: RecordingJournal | None = None,
    ):
        self.loop = loop
        self.journal = journal
        self.session = session
        self.context = context
        self.label = label
        self.every = max(1, round(loop.rate_hz / rate_hz))
        self.kinematics = RelativeKinematics(loop.robot, session.task_frames)
        self._lock = threading.Lock()
        self._t: list[float] = []
        self._q: list[np.ndarray] = []
        self._v: list[np.ndarray] = []
        self._count = 0

    def _hook(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self._count += 1
        if self._count % self.every:
            return
        with self._lock:
            self._t.append(t)
            self._q.append(q)
            self._v.append(v)
        if self.journal is not None:
            self.journal.append(t, q, v)

    @property
    def n_samples(self) -> int:
        """Samples so far."""
        with self._lock:
            return len(self._t)

    @property
    def duration(self) -> float:
        """Recorded time so far (s)."""
        with self._lock:
            return self._t[-1] - self._t[0] if len(self._t) > 1 else 0.0

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return a copy of ``(t, q, v)`` sampled so far (for live identification)."""
        with self._lock:
            return np.array(self._t), np.array(self._q), np.array(self._v)

    def start(self) -> None:
        """Start sampling."""
        self.loop.add_hook(self._hook)

    def cancel(self) -> None:
        """Stop sampling and drop the samples."""
        self.loop.remove_hook(self._hook)

    def stop(self) -> DemoArrays:
        """Stop sampling; return the demonstration's arrays.

        Raises:
            InvalidInput: fewer than two samples were taken.
        """
        self.loop.remove_hook(self._hook)
        with self._lock:
            t, q, v = np.array(self._t), np.array(self._q), np.array(self._v)
        return demo_arrays(self.kinematics, t, q, v)


def demo_arrays(
    kinematics: RelativeKinematics, t: np.ndarray, q: np.ndarray, v: np.ndarray
) -> DemoArrays:
    """The demonstration of samples ``(t, q, v)``: relative poses and twists of every pair.

    Raises:
        InvalidInput: fewer than two samples.
    """
    if t.size < 2:
        raise InvalidInput("recording", f"needs at least 2 samples, got {t.size}")
    n_pairs = len(kinematics.pairs)
    poses = np.empty((t.size, n_pairs, 6))
    twists = np.empty((t.size, n_pairs, 6))
    for k in range(t.size):
        rel = kinematics.compute(q[k], v[k])
        poses[k] = rel.poses.reshape(n_pairs, 6)
        twists[k] = rel.twists.reshape(n_pairs, 6)
    return DemoArrays(
        t=t - t[0], q=q, qd=v, pairs=tuple(kinematics.pairs), poses=poses, twists=twists
    )
