"""Recording demonstrations of the live robot: start, relabel the context, stop, cancel.

Every recording writes a journal (:mod:`sessions.journal`) as it samples; a recording
that a crash or a shutdown interrupted is found at the next start and can be kept
(stored with source ``"interrupted"``) or discarded.
"""

from __future__ import annotations

from dataclasses import dataclass

import robots
import sessions
from learning.recorder import RelativeKinematics
from sessions import Conflict, InvalidInput
from sessions import journal as rec_journal

from ..recording import Recording, demo_arrays
from .base import Service
from .demonstrations import TrimRange, idle_trim, sliced


@dataclass(frozen=True)
class RecordingStatus:
    """What the recorder is doing.

    Attributes:
        recording: whether a recording runs.
        session_id: its session.
        context: its (validated) context.
        label: its label.
        n_samples: samples so far.
        duration: recorded time so far (s).
    """

    recording: bool
    session_id: str | None = None
    context: dict | None = None
    label: str | None = None
    n_samples: int = 0
    duration: float = 0.0


@dataclass(frozen=True)
class StoppedRecording:
    """A stored recording and its automatic idle trim.

    Attributes:
        demo: the stored demonstration (the trimmed version when it was trimmed).
        trim: the range kept of the recording, None when nothing was idle at its ends.
        untrimmed_id: the untrimmed original, in the trash (restoring it undoes the trim);
            None when it was not trimmed.
    """

    demo: sessions.DemoInfo
    trim: TrimRange | None = None
    untrimmed_id: str | None = None


class RecordingService(Service):
    """Start and stop recordings of the live robot; at most one runs at a time."""

    def status(self) -> RecordingStatus:
        """The running recording, if any."""
        rec = self.studio.recording
        if rec is None:
            return RecordingStatus(recording=False)
        return RecordingStatus(
            recording=True,
            session_id=rec.session.id,
            context=rec.context,
            label=rec.label,
            n_samples=rec.n_samples,
            duration=rec.duration,
        )

    def start(self, session_id: str, context: dict, label: str = "") -> Recording:
        """Start recording a demonstration of the live robot for ``session_id``.

        Raises:
            InvalidInput: a bad context (field ``context.<name>``), a session of another
                robot than the live one. Conflict: a recording already runs (or none
                runs, for stop and context).
        """
        st = self.studio
        session = st.store.get_session(session_id)
        context = session.schema.validate(context)
        if session.robot != st.robot_name:
            raise InvalidInput(
                "session_id",
                f"session robot {session.robot!r} is not the live robot {st.robot_name!r}; "
                "activate the session first",
            )
        with st.lock:
            if st.recording is not None:
                raise Conflict("recording: a recording is already running", "recording")
            model = st.loop.robot.model
            journal = rec_journal.RecordingJournal(
                st.store.data_dir, session.id, context, label, model.nq, model.nv
            )
            try:
                rec = Recording(st.loop, session, context, label, journal=journal)
            except KeyError as exc:  # an imported session may name frames the robot lacks
                journal.close(remove=True)
                raise InvalidInput("task_frames", str(exc.args[0])) from None
            rec.start()
            st.recording = rec
        st.notify()
        return rec

    def set_context(self, context: dict) -> Recording:
        """Change the context of the running recording."""
        st = self.studio
        with st.lock:
            if st.recording is None:
                raise Conflict("recording: no recording is running", "recording")
            st.recording.context = st.recording.session.schema.validate(context)
            return st.recording

    def stop(self, label: str | None = None, trim_idle: bool = True) -> StoppedRecording:
        """Stop the recording and store the demonstration (``label`` replaces its label).

        With ``trim_idle`` the still periods at both ends (:func:`idle_trim`) are cut off:
        the recording is stored as taken, then its trimmed version replaces it, the
        original going to the trash, so a restore undoes the trim.
        """
        st = self.studio
        with st.lock:
            if st.recording is None:
                raise Conflict("recording: no recording is running", "recording")
            rec, st.recording = st.recording, None
        try:
            arrays = rec.stop()
        except InvalidInput:
            rec.journal.close(remove=True)  # too short to be a demonstration
            raise
        try:
            info = st.store.add_demonstration(
                rec.session.id,
                arrays,
                rec.context,
                rec.label if label is None else label,
                source="recorded",
            )
        except BaseException:
            rec.journal.close(remove=False)  # kept: recoverable as an interrupted recording
            raise
        rec.journal.close(remove=True)
        stopped = StoppedRecording(info)
        span = idle_trim(arrays) if trim_idle else None
        # a span of every sample has nothing idle; fewer than two samples is no motion
        if span is not None and span.n_kept >= 2 and span.n_kept < span.n_samples:
            trimmed = st.store.replace_demonstration(
                rec.session.id, info.id, sliced(arrays, span.first, span.last)
            )
            stopped = StoppedRecording(trimmed, span, info.id)
        st.notify()
        return stopped

    def cancel(self) -> None:
        """Stop the recording without storing anything."""
        self._drop(remove_journal=True)
        self.studio.notify()

    def interrupt(self) -> None:
        """Stop sampling at shutdown; the journal stays, recoverable at the next start."""
        self._drop(remove_journal=False)

    def _drop(self, remove_journal: bool) -> None:
        st = self.studio
        with st.lock:
            rec, st.recording = st.recording, None
        if rec is not None:
            rec.cancel()
            rec.journal.close(remove=remove_journal)

    # -- interrupted recordings (crash recovery) ---------------------------------------
    def interrupted(self) -> list[rec_journal.InterruptedRecording]:
        """Recordings a crash or a shutdown interrupted, oldest first."""
        st = self.studio
        with st.lock:
            running = {st.recording.journal.id} if st.recording is not None else set()
        return rec_journal.list_interrupted(st.store.data_dir, running)

    def keep_interrupted(self, journal_id: str, label: str | None = None) -> sessions.DemoInfo:
        """Store an interrupted recording as a demonstration (source ``"interrupted"``).

        Raises:
            NotFound: no such interrupted recording, or its session is gone.
            InvalidInput: too few samples, sizes or frames that do not fit the robot.
        """
        st = self.studio
        rec = rec_journal.get_interrupted(st.store.data_dir, journal_id)
        session = st.store.get_session(rec.session_id)
        robot = st.loop.robot if session.robot == st.robot_name else robots.load(session.robot)
        if rec.q.shape[1] != robot.model.nq or rec.qd.shape[1] != robot.model.nv:
            raise InvalidInput("journal_id", f"the journal's sizes do not fit {session.robot!r}")
        try:
            kinematics = RelativeKinematics(robot, session.task_frames)
        except KeyError as exc:
            raise InvalidInput("task_frames", str(exc.args[0])) from None
        arrays = demo_arrays(kinematics, rec.t, rec.q, rec.qd)
        info = st.store.add_demonstration(
            session.id,
            arrays,
            rec.context,
            rec.label if label is None else label,
            source="interrupted",
        )
        rec.path.unlink(missing_ok=True)
        st.notify()
        return info

    def discard_interrupted(self, journal_id: str) -> None:
        """Delete an interrupted recording.

        Raises:
            NotFound: no such interrupted recording.
        """
        rec = rec_journal.get_interrupted(self.studio.store.data_dir, journal_id)
        rec.path.unlink(missing_ok=True)
        self.studio.notify()
