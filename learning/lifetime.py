"""Worker processes that die with their parent, even when it is killed with SIGKILL.

A process pool's workers, and the studio's job processes, must not outlive the
process that started them: a ``kill -9`` gives the parent no chance to clean up, and
orphaned workers would compute (and write files) for minutes. Two mechanisms cover it:

- on Linux, ``prctl(PR_SET_PDEATHSIG)`` makes the kernel signal the child the moment
  its parent dies;
- everywhere, a heartbeat thread polls the parent's pid and ends the child (and its
  process group) once the parent is gone, which also covers the short window before
  the death signal was armed.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import threading
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

__all__ = ["HEARTBEAT_PERIOD_S", "die_with_parent", "one_thread_environment", "worker_pool"]

#: how often the heartbeat thread checks that the parent lives (s)
HEARTBEAT_PERIOD_S = 0.5
_PR_SET_PDEATHSIG = 1


def _arm_death_signal(sig: int) -> None:
    if sys.platform != "linux":
        return
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, int(sig))
    except (OSError, AttributeError):
        pass


def _end(own_group: bool) -> None:
    if own_group:
        try:
            os.killpg(os.getpgid(0), signal.SIGKILL)
        except OSError:
            pass
    os._exit(1)


def die_with_parent(parent_pid: int | None = None, own_group: bool = False) -> None:
    """Make the calling process end when its parent dies.

    Args:
        parent_pid: the parent's pid (default: the current parent). When the parent is
            already gone (another pid, e.g. 1, is the parent now), the process ends at once.
        own_group: the caller leads a process group (``os.setpgid(0, 0)``) whose
            members (its own workers) end with it.
    """
    parent = os.getppid() if parent_pid is None else int(parent_pid)
    _arm_death_signal(signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before the signal was armed
        _end(own_group)

    def heartbeat() -> None:
        while True:
            threading.Event().wait(HEARTBEAT_PERIOD_S)
            if os.getppid() != parent:
                _end(own_group)

    threading.Thread(target=heartbeat, name="parent-heartbeat", daemon=True).start()


def worker_pool(max_workers: int, initializer=None, initargs: tuple = ()) -> ProcessPoolExecutor:
    """A spawn-context process pool whose workers die with the calling process.

    Args:
        max_workers: worker processes.
        initializer: called in each worker after the death signal is armed.
        initargs: its arguments.
    """
    return ProcessPoolExecutor(
        max_workers=max_workers,
        mp_context=mp.get_context("spawn"),
        initializer=_init_worker,
        initargs=(os.getpid(), initializer, initargs),
    )


@contextmanager
def one_thread_environment() -> Iterator[None]:
    """Ask for one BLAS/OpenMP thread in the environment while the block runs.

    Spawned workers copy the environment when they start and numpy reads it when it
    is imported, so a pool started inside the block runs one thread per worker; the
    caller's own variables are restored (or removed) afterwards.
    """
    keys = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: "1" for k in keys})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _init_worker(parent_pid: int, initializer, initargs: tuple) -> None:
    die_with_parent(parent_pid)
    if initializer is not None:
        initializer(*initargs)
