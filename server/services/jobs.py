"""Jobs: queue, cancel, and push their changes to subscribers (server-sent events).

One publisher sees every change the job runner writes (:class:`JobEvents`); each
event stream subscribes with its own asyncio queue and is woken by the change
itself, so no client polls the store.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Callable

import sessions
from sessions.store import JOB_FINAL

from .base import Service

log = logging.getLogger(__name__)

#: how many finished jobs the publisher keeps the last state of
_KEEP_FINISHED = 256


class JobSubscription:
    """One event stream's view of a job: its state at subscription, then every change.

    Attributes:
        first: the job when the subscription began.
        queue: later states, in the order they were written.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, first: sessions.JobInfo):
        self.first = first
        self.queue: asyncio.Queue[sessions.JobInfo] = asyncio.Queue()
        self.closed = False
        self._loop = loop

    def push(self, job: sessions.JobInfo) -> None:
        """Hand ``job`` to the stream's event loop (from any thread)."""
        try:
            self._loop.call_soon_threadsafe(self.queue.put_nowait, job)
        except RuntimeError:  # the stream's loop is closed: nobody listens any more
            pass


class JobEvents:
    """The publisher of job changes: the runner writes through it, streams subscribe."""

    def __init__(self):
        self._lock = threading.Lock()
        self._subscribers: dict[str, list[JobSubscription]] = {}
        self._latest: dict[str, sessions.JobInfo] = {}
        self._on_final: list[Callable[[sessions.JobInfo], None]] = []

    def on_final(self, callback: Callable[[sessions.JobInfo], None]) -> None:
        """Call ``callback(job)`` when a job ends (after its result is stored)."""
        self._on_final.append(callback)

    def write(self, change: Callable[[], sessions.JobInfo]) -> sessions.JobInfo:
        """Run ``change`` (a store write returning the job) and publish its result.

        The write and the publication are one step, so a subscriber never sees an
        older state after a newer one.
        """
        with self._lock:
            job = change()
            self._latest[job.id] = job
            subs = [s for s in self._subscribers.get(job.id, ()) if not s.closed]
            if subs:
                self._subscribers[job.id] = subs
            else:
                self._subscribers.pop(job.id, None)
            for sub in subs:
                sub.push(job)
            if job.state in JOB_FINAL and len(self._latest) > _KEEP_FINISHED:
                for jid in [j for j, v in self._latest.items() if v.state in JOB_FINAL]:
                    if jid != job.id and jid not in self._subscribers:
                        del self._latest[jid]
        if job.state in JOB_FINAL:
            for callback in self._on_final:
                try:
                    callback(job)
                except Exception:  # a listener's failure is not the job's
                    log.exception("a listener of job %s's end failed", job.id)
        return job

    def subscribe(
        self,
        job_id: str,
        loop: asyncio.AbstractEventLoop,
        read: Callable[[str], sessions.JobInfo],
    ) -> JobSubscription:
        """Subscribe to ``job_id``'s changes (blocking: call it off the event loop).

        Args:
            job_id: the job.
            loop: the event loop the stream runs on.
            read: reads the job from the store when the publisher has not seen it.
        """
        with self._lock:
            first = self._latest.get(job_id) or read(job_id)
            sub = JobSubscription(loop, first)
            self._subscribers.setdefault(job_id, []).append(sub)
        return sub

    @staticmethod
    def unsubscribe(sub: JobSubscription) -> None:
        """Stop pushing to ``sub`` (never blocks: the next write drops it)."""
        sub.closed = True


class JobService(Service):
    """Queue and cancel jobs of any registered kind; read their state."""

    def submit(self, kind: str, params: dict, session_id: str | None = None) -> sessions.JobInfo:
        """Queue a job (``fit``, ``optimize``, ``experiment``, …) and tell the scene.

        Where jobs run is server configuration (``serve --ray-address``), never a
        request field: the runner adds it when it starts the process.

        Raises:
            InvalidInput: unknown kind or parameters its check rejects.
        """
        job = self.studio.jobs.submit(kind, dict(params), session_id)
        self.studio.notify()
        return job

    def get(self, job_id: str) -> sessions.JobInfo:
        """One job."""
        return self.studio.store.get_job(job_id)

    def cancel(self, job_id: str) -> sessions.JobInfo:
        """Cancel a job (cooperative, then terminate after a grace period)."""
        return self.studio.jobs.cancel(job_id)
