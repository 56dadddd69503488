"""Background jobs: one spawn-context process per job, progress over a queue.

A job kind names a function ``"module:function"`` with the signature
``run(params: dict, ctx: JobContext) -> dict``; it runs in a fresh process
(``spawn``, so the server's threads and locks never leak into it), reports with
``ctx.progress(p, message)``, polls ``ctx.check_cancel()`` between units of work and
returns a JSON-able result. Bytes it wants stored (a model file) go in
``result["files"]`` as ``{name: bytes}``; the kind's ``finish`` hook runs in the
server process and writes them into the session, so the store has one writer.

Cancel is cooperative first (an event the job polls), then, after a grace period,
``terminate()``. A process that dies without reporting marks its job failed.
Progress is throttled into the store (at most ``10`` writes per second per job).
"""

from __future__ import annotations

import importlib
import json
import logging
import multiprocessing as mp
import os
import queue
import signal
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from learning.lifetime import die_with_parent
from sessions import InvalidInput, JobInfo, NotFound, SessionStore

if TYPE_CHECKING:
    from .services.jobs import JobEvents

_CTX = mp.get_context("spawn")
log = logging.getLogger("wbc_studio")
#: longest error line kept in a job row
MAX_ERROR_CHARS = 500


def error_line(exc: BaseException) -> str:
    """One readable line for a failed job: the exception's type and first line."""
    text = str(exc).strip()
    first = text.splitlines()[0] if text else ""
    line = f"{type(exc).__name__}: {first}" if first else type(exc).__name__
    return line[:MAX_ERROR_CHARS]


#: seconds between samples of a job's progress in its recording (``job/progress``,
#: fraction in [0, 1] on the log-time timeline); rerun's web viewer drops an HTTP
#: recording that sends no bytes for 30 s
PROGRESS_SAMPLE_S = 10.0


class JobCancelled(Exception):
    """Raised inside a job by :meth:`JobContext.check_cancel` once cancel was asked."""


class JobContext:
    """What a running job sees: progress reporting, cancel polling, its rerun recording.

    Args:
        job_id: the job's id.
        messages: queue to the server.
        cancel: event set when cancel is requested.
        recording_path: where the job's ``.rrd`` goes (the studio serves it to the
            viewer while it grows: ``/api/jobs/{id}/recording.rrd``).
        work_dir: a folder the job may write into (kept after the job).
    """

    def __init__(self, job_id, messages, cancel, recording_path, work_dir, recording_name=""):
        self.job_id = job_id
        self.recording_name = recording_name or f"job {job_id}"
        self._messages = messages
        self._cancel = cancel
        self.recording_path = Path(recording_path)
        self.work_dir = Path(work_dir)
        self._rec = None
        self._fraction = 0.0
        self._closed = threading.Event()

    def progress(self, fraction: float, message: str = "") -> None:
        """Report progress in [0, 1] with a short message."""
        self._fraction = float(fraction)
        self._messages.put(("progress", float(fraction), str(message)))

    @property
    def cancelled(self) -> bool:
        """Whether cancel was requested."""
        return self._cancel.is_set()

    def check_cancel(self) -> None:
        """Raise :class:`JobCancelled` if cancel was requested."""
        if self._cancel.is_set():
            raise JobCancelled()

    def rerun(self):
        """Return the job's rerun ``RecordingStream``, writing its ``.rrd`` file."""
        if self._rec is None:
            import rerun as rr

            self.recording_path.parent.mkdir(parents=True, exist_ok=True)
            rec = rr.RecordingStream("wbc-studio", recording_id=self.job_id)
            rec.set_sinks(rr.FileSink(str(self.recording_path)))
            # the viewer lists recordings by this name: job kind and session
            rec.send_recording_name(self.recording_name)
            self._rec = rec
            threading.Thread(target=self._sample_progress, name="progress", daemon=True).start()
        return self._rec

    def _sample_progress(self) -> None:
        # The viewer follows the growing file over HTTP and gives up on a stream that
        # sends nothing for a while: a running job writes its progress regularly.
        import rerun as rr

        while not self._closed.wait(PROGRESS_SAMPLE_S):
            self._rec.log("job/progress", rr.Scalars(self._fraction))

    def close(self) -> None:
        """Stop the progress samples and write the whole recording to its file.

        Disconnecting writes the file's end (its footer) now, before the server marks
        the job done: a viewer following the file reads it to the last byte.
        """
        self._closed.set()
        if self._rec is not None:
            self._rec.flush()
            self._rec.disconnect()


def _child_main(
    target,
    job_id,
    params,
    messages,
    cancel,
    recording_path,
    work_dir,
    server_pid,
    recording_name="",
):
    # The job leads its own process group (its worker pools join it) and dies with the
    # server, even by kill -9: death signal plus heartbeat (learning.lifetime).
    os.setpgid(0, 0)
    die_with_parent(server_pid, own_group=True)
    # Jobs yield the CPU to the server process, whose live loop has deadlines.
    if hasattr(os, "nice"):
        os.nice(10)
    ctx = JobContext(job_id, messages, cancel, recording_path, work_dir, recording_name)
    try:
        # The recording starts with the job, before any slow preparation: a viewer
        # following it gets bytes (name, then progress samples) from the first moment.
        ctx.rerun()
        module, func = target.split(":")
        result = getattr(importlib.import_module(module), func)(params, ctx)
        ctx.close()
        messages.put(("succeeded", result))
    except JobCancelled:
        ctx.close()
        messages.put(("cancelled", None))
    except BaseException as exc:  # report everything; the parent owns the job's state
        messages.put(("failed", error_line(exc), traceback.format_exc()))


#: the file in a job's work folder naming its process (pid and kernel start time)
PROCESS_FILE = "process.json"


def _start_ticks(pid: int) -> int | None:
    """The kernel start time of ``pid`` (clock ticks since boot), None if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat[stat.rindex(")") + 2 :].split()[19])


def write_process_file(work_dir: Path, pid: int) -> None:
    """Note a job process (its pid leads the job's process group) in its work folder."""
    record = {"pid": int(pid), "start": _start_ticks(pid)}
    tmp = Path(work_dir) / f".{PROCESS_FILE}.tmp"
    tmp.write_text(json.dumps(record))
    os.replace(tmp, Path(work_dir) / PROCESS_FILE)


def reap_orphaned_jobs(data_dir: Path, timeout: float = 10.0) -> list[int]:
    """Kill the process groups of job processes that outlived a crashed server.

    Run at start, before the store marks interrupted jobs as failed: a job whose
    process still runs is ended first, so nothing writes into the data folder after
    its job was marked. A pid is trusted only if its kernel start time matches the
    one noted when the job started (pids are reused).

    Returns:
        The pids that were killed.
    """
    killed = []
    for path in sorted((Path(data_dir) / "work").glob(f"*/{PROCESS_FILE}")):
        try:
            record = json.loads(path.read_text())
            pid, start = int(record["pid"]), record["start"]
        except (OSError, ValueError, KeyError, TypeError):
            path.unlink(missing_ok=True)
            continue
        if start is not None and _start_ticks(pid) == start:
            try:
                os.killpg(pid, signal.SIGKILL)
            except OSError:
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass
            deadline = time.monotonic() + timeout
            while _start_ticks(pid) == start and time.monotonic() < deadline:
                time.sleep(0.05)
            killed.append(pid)
        path.unlink(missing_ok=True)
    return killed


def model_schema(target: str) -> Callable[[], dict]:
    """A :attr:`JobKind.params_schema` that states the pydantic model ``"module:Name"``.

    The model is imported when the schema is asked for, not when the job kind is
    defined (job modules are imported in job processes too, where it is not needed).
    """

    def schema() -> dict:
        module, _, name = target.partition(":")
        return getattr(importlib.import_module(module), name).model_json_schema()

    return schema


@dataclass(frozen=True)
class JobKind:
    """A job kind: the function the process runs and the hook that stores its result.

    Attributes:
        target: ``"module:function"`` run in the job process.
        finish: ``finish(store, job, result) -> dict`` run in the server on success;
            returns the result to keep in the job row (files removed).
        check: ``check(store, session_id, params) -> params`` run before queueing;
            raises :class:`sessions.InvalidInput` on bad parameters.
        params_schema: returns the JSON schema of ``params`` (what ``check`` accepts),
            stated in the API's OpenAPI schema for ``POST /api/jobs``; an open object
            when None.
        needs_session: the kind runs on a session (``session_id`` is required).
    """

    target: str
    finish: Callable | None = None
    check: Callable | None = None
    params_schema: Callable[[], dict] | None = None
    needs_session: bool = False


@dataclass
class _Running:
    job_id: str
    process: object
    messages: object
    cancel: object
    cancel_deadline: float | None = None
    last_write: float = 0.0
    pending: tuple | None = None
    done: bool = False
    history: list = field(default_factory=list)


class JobRunner:
    """Queue and run jobs, at most ``max_parallel`` at a time.

    Args:
        store: the session store (the runner writes job rows).
        kinds: job kind name -> :class:`JobKind`.
        max_parallel: processes at a time (1 or 2 on a 2-core machine).
        ray_address: the Ray cluster of the jobs' rollouts (``serve --ray-address``),
            added to every job's parameters when its process starts; never taken from
            a request (:meth:`submit` refuses it).
        cancel_grace_s: seconds between the cooperative cancel and ``terminate()``.
        events: the publisher every job change is written through (event streams
            subscribe to it), or None.
    """

    def __init__(
        self,
        store: SessionStore,
        kinds: dict[str, JobKind],
        max_parallel: int = 1,
        cancel_grace_s: float = 3.0,
        events: JobEvents | None = None,
        ray_address: str | None = None,
    ):
        self.store = store
        self.ray_address = ray_address
        self.events = events
        self.kinds = dict(kinds)
        self.max_parallel = max_parallel
        self.cancel_grace_s = cancel_grace_s
        self._lock = threading.Lock()
        self._queue: list[str] = []
        self._running: dict[str, _Running] = {}
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="jobs", daemon=True)
        self._thread.start()

    def submit(self, kind: str, params: dict, session_id: str | None = None) -> JobInfo:
        """Queue a job; return its row.

        Raises:
            InvalidInput: unknown kind or parameters its check rejects.
        """
        if kind not in self.kinds:
            raise InvalidInput("kind", f"unknown job kind {kind!r}; known: {sorted(self.kinds)}")
        if isinstance(params, dict) and "ray_address" in params:
            # Ray's client protocol unpickles what the cluster sends: where jobs connect
            # is decided by whoever started the server, never by a request.
            raise InvalidInput(
                "params.ray_address",
                "where jobs run is server configuration (wbc-studio serve --ray-address)",
            )
        spec = self.kinds[kind]
        if session_id is not None:
            self.store.get_session(session_id)
        if spec.check is not None:
            params = spec.check(self.store, session_id, params)
        job = self.store.create_job(kind, params, session_id)
        if self.events is not None:
            self.events.write(lambda: job)
        with self._lock:
            self._queue.append(job.id)
        self._wake.set()
        return job

    def cancel(self, job_id: str) -> JobInfo:
        """Ask a job to stop: a queued job is cancelled at once, a running one is signalled."""
        job = self.store.get_job(job_id)
        with self._lock:
            if job_id in self._queue:
                self._queue.remove(job_id)
                return self._update(job_id, state="cancelled", message="cancelled")
            run = self._running.get(job_id)
            if run is not None and run.cancel_deadline is None:
                run.cancel.set()
                run.cancel_deadline = time.monotonic() + self.cancel_grace_s
                return self._update(job_id, message="cancelling")
        if job.state in ("succeeded", "failed", "cancelled"):
            raise InvalidInput("job_id", f"job {job_id} already {job.state}")
        return job

    def running(self) -> list[str]:
        """Ids of the jobs whose processes run."""
        with self._lock:
            return list(self._running)

    def shutdown(self, timeout: float = 5.0) -> None:
        """Cancel every job, stop the scheduler and reap the processes."""
        with self._lock:
            queued, self._queue = self._queue, []
        for jid in queued:
            self._update(jid, state="cancelled", message="server stopped")
        for jid in self.running():
            try:
                self.cancel(jid)
            except (InvalidInput, NotFound):
                pass
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout)
        with self._lock:
            leftover = list(self._running.values())
        for run in leftover:
            if run.process.is_alive():
                run.process.terminate()
            run.process.join(1.0)
            self._finish(run, ("cancelled", None))

    def _update(self, job_id: str, **changes) -> JobInfo:
        # Every change goes through the publisher, so event streams are pushed, not polled.
        if self.events is None:
            return self.store.update_job(job_id, **changes)
        return self.events.write(lambda: self.store.update_job(job_id, **changes))

    # -- scheduler ---------------------------------------------------------------------
    def _loop(self) -> None:
        while not self._stop.is_set():
            self._start_queued()
            for run in list(self._running.values()):
                self._poll(run)
            self._wake.wait(0.05)
            self._wake.clear()

    def _recording_name(self, job) -> str:
        """``"<kind> · <session name> · <job id>"``: what the rerun viewer lists."""
        parts = [job.kind]
        if job.session_id:
            try:
                parts.append(self.store.get_session(job.session_id).name)
            except Exception:  # a session deleted meanwhile: the kind and id still name it
                pass
        return " · ".join([*parts, job.id])

    def _start_queued(self) -> None:
        with self._lock:
            while self._queue and len(self._running) < self.max_parallel:
                jid = self._queue.pop(0)
                job = self.store.get_job(jid)
                spec = self.kinds[job.kind]
                messages = _CTX.Queue()
                cancel = _CTX.Event()
                work_dir = self.store.data_dir / "work" / jid
                work_dir.mkdir(parents=True, exist_ok=True)
                process = _CTX.Process(
                    target=_child_main,
                    args=(
                        spec.target,
                        jid,
                        self._process_params(job.params),
                        messages,
                        cancel,
                        str(self.store.job_recording_path(job)),
                        str(work_dir),
                        os.getpid(),
                        self._recording_name(job),
                    ),
                    name=f"job-{job.kind}-{jid}",
                    daemon=True,
                )
                process.start()
                write_process_file(work_dir, process.pid)
                self._running[jid] = _Running(jid, process, messages, cancel)
                self._update(jid, state="running", message="started")

    def _process_params(self, params: dict) -> dict:
        """The stored parameters plus the server's own settings (the Ray address)."""
        if self.ray_address is None:
            return params
        return {**params, "ray_address": self.ray_address}

    def _poll(self, run: _Running) -> None:
        while True:
            try:
                msg = run.messages.get_nowait()
            except queue.Empty:
                break
            except (EOFError, OSError):
                msg = ("failed", "the job's queue broke")
            if msg[0] == "progress":
                run.pending = msg[1:]
            else:
                self._flush_progress(run, force=True)
                self._finish(run, msg)
                return
        self._flush_progress(run)
        if not run.process.is_alive():
            # Drain what the process wrote just before exiting, then give up on it.
            try:
                msg = run.messages.get(timeout=0.5)
                if msg[0] != "progress":
                    self._finish(run, msg)
                    return
            except (queue.Empty, EOFError, OSError):
                pass
            if run.cancel_deadline is not None:
                self._finish(run, ("cancelled", None))
            else:
                code = run.process.exitcode
                self._finish(run, ("failed", f"the job process exited with code {code}"))
            return
        if run.cancel_deadline is not None and time.monotonic() > run.cancel_deadline:
            run.process.terminate()
            run.process.join(2.0)
            self._finish(run, ("cancelled", None))

    def _flush_progress(self, run: _Running, force: bool = False) -> None:
        now = time.monotonic()
        if run.pending is None or (not force and now - run.last_write < 0.1):
            return
        p, message = run.pending
        run.pending = None
        run.last_write = now
        self._update(run.job_id, progress=p, message=message)

    def _finish(self, run: _Running, msg: tuple) -> None:
        if run.done:
            return
        run.done = True
        state, payload = msg[0], msg[1]
        try:
            if state == "succeeded":
                job = self.store.get_job(run.job_id)
                spec = self.kinds[job.kind]
                result = payload if isinstance(payload, dict) else {"value": payload}
                if spec.finish is not None:
                    result = spec.finish(self.store, job, result)
                self._update(
                    run.job_id, state="succeeded", progress=1.0, message="done", result=result
                )
            elif state == "cancelled":
                self._update(run.job_id, state="cancelled", message="cancelled")
            else:
                # The user sees one line; the traceback (server paths) goes to the log only.
                line = str(payload).strip().splitlines()[0] if str(payload).strip() else "failed"
                if len(msg) > 2 and msg[2]:
                    log.error("job %s failed: %s\n%s", run.job_id, line, msg[2])
                else:
                    log.error("job %s failed: %s", run.job_id, line)
                self._update(run.job_id, state="failed", message=line[:200], error=line)
        except Exception as exc:  # a failing finish hook fails the job, not the scheduler
            log.exception("storing the result of job %s failed", run.job_id)
            self._update(
                run.job_id,
                state="failed",
                message="storing the result failed",
                error=f"storing the result failed: {error_line(exc)}",
            )
        finally:
            with self._lock:
                self._running.pop(run.job_id, None)
            if run.process.is_alive():
                run.process.join(1.0)
            if not run.process.is_alive():
                (self.store.data_dir / "work" / run.job_id / PROCESS_FILE).unlink(missing_ok=True)
