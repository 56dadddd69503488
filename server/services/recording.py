"""Recording demonstrations of the live robot: start, relabel the context, stop, cancel."""

from __future__ import annotations

from dataclasses import dataclass

import sessions
from sessions import InvalidInput

from ..recording import Recording
from .base import Service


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
                robot than the live one, or a recording already running.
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
                raise InvalidInput("recording", "a recording is already running")
            rec = Recording(st.loop, session, context, label)
            rec.start()
            st.recording = rec
        st.notify()
        return rec

    def set_context(self, context: dict) -> Recording:
        """Change the context of the running recording."""
        st = self.studio
        with st.lock:
            if st.recording is None:
                raise InvalidInput("recording", "no recording is running")
            st.recording.context = st.recording.session.schema.validate(context)
            return st.recording

    def stop(self, label: str | None = None) -> sessions.DemoInfo:
        """Stop the recording and store the demonstration (``label`` replaces its label)."""
        st = self.studio
        with st.lock:
            if st.recording is None:
                raise InvalidInput("recording", "no recording is running")
            rec, st.recording = st.recording, None
        arrays = rec.stop()
        info = st.store.add_demonstration(
            rec.session.id,
            arrays,
            rec.context,
            rec.label if label is None else label,
            source="recorded",
        )
        st.notify()
        return info

    def cancel(self) -> None:
        """Stop the recording without storing anything."""
        st = self.studio
        with st.lock:
            rec, st.recording = st.recording, None
        if rec is not None:
            rec.cancel()
        st.notify()
