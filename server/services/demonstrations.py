"""A session's demonstrations as the scene and the page curate them.

Curation never loses data: a delete moves a demonstration to the trash (row and
file kept, undone by a restore) and a trim stores a new version, the original going
to the trash. Only a purge of a trashed demonstration removes its file.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

import sessions
from learning.preprocessing import active_span
from sessions import DemoArrays, InvalidInput
from sessions.errors import context_input

from .base import Service

#: joint speed below which a sample counts as idle (rad/s or m/s), as the fit's trim
IDLE_SPEED = 1e-2
#: slack on a trim bound (s): a bound typed from a rounded sample time still keeps it
TIME_TOLERANCE = 1e-6


@dataclass(frozen=True)
class TrimRange:
    """A range of a demonstration's samples, in seconds from its first sample.

    Attributes:
        start: time of the first kept sample (s).
        end: time of the last kept sample (s).
        first: index of the first kept sample.
        last: index of the last kept sample.
        duration: the whole demonstration's duration (s).
        n_samples: the whole demonstration's number of samples.
    """

    start: float
    end: float
    first: int
    last: int
    duration: float
    n_samples: int

    @property
    def n_kept(self) -> int:
        """Samples the range keeps."""
        return self.last - self.first + 1


def trim_range(arrays: DemoArrays, start: float, end: float) -> TrimRange:
    """The samples of ``arrays`` with times in ``[start, end]`` (s from the first sample).

    Raises:
        InvalidInput: ``start`` or ``end`` is not finite, outside the demonstration, or
            the range keeps fewer than two samples or every sample (nothing to trim).
    """
    rel = arrays.t - arrays.t[0]
    duration = float(rel[-1])
    for field, value in (("start", start), ("end", end)):
        if not isinstance(value, int | float) or isinstance(value, bool) or not np.isfinite(value):
            raise InvalidInput(field, f"must be a finite number of seconds, got {value!r}")
        if not -TIME_TOLERANCE <= value <= duration + TIME_TOLERANCE:
            raise InvalidInput(
                field, f"{value} s is outside the demonstration (0 to {duration:.6g} s)"
            )
    if end <= start:
        raise InvalidInput("end", f"must be after start ({start} s), got {end} s")
    first = int(np.searchsorted(rel, start - TIME_TOLERANCE, side="left"))
    last = int(np.searchsorted(rel, end + TIME_TOLERANCE, side="right")) - 1
    if last - first + 1 < 2:
        raise InvalidInput("end", f"the range {start}–{end} s keeps fewer than two samples")
    if first == 0 and last == rel.size - 1:
        raise InvalidInput("start", "the range keeps every sample: nothing to trim")
    return TrimRange(float(rel[first]), float(rel[last]), first, last, duration, int(rel.size))


def idle_trim(arrays: DemoArrays, speed_threshold: float = IDLE_SPEED) -> TrimRange:
    """The range without the idle periods at both ends (joint speed ≤ ``speed_threshold``).

    The same rule as the fit's own preprocessing (:func:`learning.preprocessing.active_span`):
    one still sample is kept on each side, so the motion starts and ends at rest.
    """
    if not np.isfinite(speed_threshold) or speed_threshold < 0:
        raise InvalidInput("speed_threshold", f"must be finite and >= 0, got {speed_threshold}")
    first, last = active_span(arrays.qd, speed_threshold)
    rel = arrays.t - arrays.t[0]
    return TrimRange(
        float(rel[first]), float(rel[last]), first, last, float(rel[-1]), int(rel.size)
    )


def sliced(arrays: DemoArrays, first: int, last: int) -> DemoArrays:
    """Samples ``first``…``last`` of ``arrays`` (times kept as recorded)."""
    sl = slice(first, last + 1)
    per_sample = ("t", "q", "qd", "poses", "twists")
    return replace(arrays, **{k: getattr(arrays, k)[sl] for k in per_sample})


@dataclass(frozen=True)
class NearDemo:
    """A demonstration and its distance to a context.

    Attributes:
        demo: the demonstration.
        distance: Euclidean distance of the encoded contexts (κ, table 4.1), each
            dimension divided by its standard deviation over the demonstrations (the
            metric of :class:`learning.evaluation.NearestDemonstration`).
    """

    demo: sessions.DemoInfo
    distance: float


def context_distances(schema, context: dict, demonstrated: list[dict]) -> np.ndarray:
    """Z-scored κ distances of ``context`` to each of ``demonstrated`` (shape (D,))."""
    if not demonstrated:
        return np.zeros(0)
    kappa = schema.encode_many(demonstrated)
    scale = kappa.std(axis=0) if len(demonstrated) > 1 else np.ones(kappa.shape[1])
    scale = np.where(scale > 1e-12, scale, 1.0)
    return np.sqrt(np.sum(((kappa - schema.encode(context)) / scale) ** 2, axis=1))


class DemonstrationService(Service):
    """List, trash, restore, purge and trim demonstrations; every change reaches the scene."""

    def list(self, session_id: str) -> list[sessions.DemoInfo]:
        """The session's demonstrations, oldest first (the trash left out)."""
        return self.studio.store.list_demonstrations(session_id)

    def load(self, session_id: str, demo_id: str) -> DemoArrays:
        """A demonstration's arrays (its file checked against its SHA-256)."""
        return self.studio.store.load_demonstration(session_id, demo_id)

    def trash(self, session_id: str) -> list[sessions.TrashedDemo]:
        """The session's trash, most recently trashed first."""
        return self.studio.store.list_trash(session_id)

    def delete(self, session_id: str, demo_id: str) -> sessions.DemoInfo:
        """Move a demonstration to the trash (undone by :meth:`restore`)."""
        info = self.studio.store.trash_demonstration(session_id, demo_id)
        self.studio.notify()
        return info

    def restore(self, session_id: str, demo_id: str) -> sessions.DemoInfo:
        """Take a demonstration out of the trash (a trimmed one replaces its trimmed version)."""
        info = self.studio.store.restore_demonstration(session_id, demo_id)
        self.studio.notify()
        return info

    def purge(self, session_id: str, demo_id: str) -> None:
        """Delete a trashed demonstration and its file for good."""
        self.studio.store.purge_demonstration(session_id, demo_id)
        self.studio.notify()

    def nearest(self, session_id: str, context: dict, k: int = 2) -> list[NearDemo]:
        """The ``k`` demonstrations whose contexts are nearest ``context``, nearest first.

        Raises:
            InvalidInput: ``context.<name>`` for a context the schema rejects, ``k`` < 1.
        """
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise InvalidInput("k", f"must be an integer >= 1, got {k!r}")
        session = self.studio.store.get_session(session_id)
        with context_input():
            context = session.schema.validate(context)
        demos = self.list(session_id)
        d = context_distances(session.schema, context, [x.context for x in demos])
        order = sorted(range(len(demos)), key=lambda i: (d[i], demos[i].created))
        return [NearDemo(demos[i], float(d[i])) for i in order[:k]]

    def suggest_trim(
        self, session_id: str, demo_id: str, speed_threshold: float = IDLE_SPEED
    ) -> TrimRange:
        """The automatic idle trim of a demonstration (see :func:`idle_trim`)."""
        return idle_trim(self.studio.store.load_demonstration(session_id, demo_id), speed_threshold)

    def trim(
        self, session_id: str, demo_id: str, start: float, end: float
    ) -> tuple[sessions.DemoInfo, TrimRange]:
        """Keep the samples in ``[start, end]`` (s) as a new version; the old one is trashed.

        Returns:
            The new version and the range it kept.

        Raises:
            InvalidInput: a bad range, naming ``start`` or ``end``; nothing is stored then.
        """
        store = self.studio.store
        arrays = store.load_demonstration(session_id, demo_id)
        span = trim_range(arrays, start, end)
        info = store.replace_demonstration(
            session_id, demo_id, sliced(arrays, span.first, span.last)
        )
        self.studio.notify()
        return info, span
