"""The recording journal: samples of a running recording, appended to disk as they come.

A recording keeps its samples in memory until it is stopped; a crash would lose them.
The journal makes them durable: one file per running recording in
``<data_dir>/journal/``, a header line of JSON (session, context, label, sizes, start
time) followed by fixed-size little-endian float64 rows ``(t, q…, v…)``. A background
thread writes the pending rows and fsyncs every :data:`FLUSH_PERIOD_S`, so after a
``kill -9`` at most that much is lost. A clean stop or cancel removes the file.

On the next start :func:`list_interrupted` finds the files that remain: each is a
demonstration interrupted by a crash, which the user can keep (stored with source
``"interrupted"``) or discard. A torn last row is ignored.
"""

from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InvalidInput, NotFound
from .store import check_id, new_id

__all__ = ["FLUSH_PERIOD_S", "InterruptedRecording", "RecordingJournal", "list_interrupted"]

#: longest time between two flushes of the journal (s)
FLUSH_PERIOD_S = 0.25
_MAGIC = "wbc-studio-journal/1"
_SUFFIX = ".journal"


def journal_dir(data_dir: Path) -> Path:
    """The folder of the journal files."""
    return Path(data_dir) / "journal"


class RecordingJournal:
    """The journal of one running recording.

    Args:
        data_dir: the store's data folder.
        session_id: the session the demonstration belongs to.
        context: its context (validated).
        label: its label.
        nq: size of ``q``.
        nv: size of ``v``.
    """

    def __init__(
        self, data_dir: Path, session_id: str, context: dict, label: str, nq: int, nv: int
    ):
        self.id = new_id()
        self.nq, self.nv = int(nq), int(nv)
        folder = journal_dir(data_dir)
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / f"{self.id}{_SUFFIX}"
        header = {
            "format": _MAGIC,
            "session_id": session_id,
            "context": context,
            "label": label,
            "nq": self.nq,
            "nv": self.nv,
            "started": time.time(),
        }
        self._file = open(self.path, "xb")  # noqa: SIM115 - closed by close()
        self._file.write((json.dumps(header) + "\n").encode())
        self._file.flush()
        os.fsync(self._file.fileno())
        self._pending: list[tuple] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._flusher, name="journal", daemon=True)
        self._thread.start()

    def append(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Queue one sample (written by the flusher thread within the flush period)."""
        # The control loop calls this: keep it to a list append, pack in the flusher.
        with self._lock:
            self._pending.append((t, q, v))

    def flush(self) -> None:
        """Write the queued samples and fsync."""
        with self._lock:
            rows, self._pending = self._pending, []
        if rows and not self._file.closed:
            packed = np.empty((len(rows), 1 + self.nq + self.nv), dtype="<f8")
            for k, (t, q, v) in enumerate(rows):
                packed[k, 0], packed[k, 1 : 1 + self.nq], packed[k, 1 + self.nq :] = t, q, v
            self._file.write(packed.tobytes())
            self._file.flush()
            os.fsync(self._file.fileno())

    def _flusher(self) -> None:
        while not self._stop.wait(FLUSH_PERIOD_S):
            self.flush()

    def close(self, remove: bool = True) -> None:
        """Stop the flusher; remove the file (the recording was stored or dropped)."""
        self._stop.set()
        self._thread.join(2 * FLUSH_PERIOD_S + 1.0)
        self.flush()
        self._file.close()
        if remove:
            self.path.unlink(missing_ok=True)


@dataclass(frozen=True)
class InterruptedRecording:
    """A recording a crash interrupted, read back from its journal.

    Attributes:
        id: the journal's id.
        session_id: the session it was recorded for.
        context: its context.
        label: its label.
        started: when it started (Unix time, s).
        t: sample times (s, from the simulation clock), shape (n,).
        q: joint positions, shape (n, nq).
        qd: joint velocities, shape (n, nv).
        path: the journal file.
    """

    id: str
    session_id: str
    context: dict
    label: str
    started: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    path: Path

    @property
    def n_samples(self) -> int:
        """Samples recovered."""
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Recorded time recovered (s)."""
        return float(self.t[-1] - self.t[0]) if self.t.size > 1 else 0.0

    def to_dict(self) -> dict:
        """Metadata as plain data (for the API)."""
        return {
            "id": self.id,
            "session_id": self.session_id,
            "context": self.context,
            "label": self.label,
            "started": self.started,
            "n_samples": self.n_samples,
            "duration": self.duration,
        }


def read_journal(path: Path) -> InterruptedRecording:
    """Read one journal file (a torn last row is dropped).

    Raises:
        InvalidInput: the file is no journal (``journal`` field).
    """
    raw = Path(path).read_bytes()
    head, sep, body = raw.partition(b"\n")
    try:
        header = json.loads(head) if sep else None
    except (json.JSONDecodeError, UnicodeDecodeError):
        header = None
    if not isinstance(header, dict) or header.get("format") != _MAGIC:
        raise InvalidInput("journal", f"{Path(path).name} is not a recording journal")
    nq, nv = int(header["nq"]), int(header["nv"])
    width = 1 + nq + nv
    n = len(body) // (8 * width)
    rows = np.frombuffer(body[: n * 8 * width], dtype="<f8").reshape(n, width)
    finite = np.isfinite(rows).all(axis=1)
    rows = rows[: int(np.argmin(finite)) if not finite.all() else n]
    return InterruptedRecording(
        id=Path(path).name.removesuffix(_SUFFIX),
        session_id=str(header["session_id"]),
        context=dict(header["context"]),
        label=str(header["label"]),
        started=float(header["started"]),
        t=rows[:, 0].copy(),
        q=rows[:, 1 : 1 + nq].copy(),
        qd=rows[:, 1 + nq :].copy(),
        path=Path(path),
    )


def list_interrupted(
    data_dir: Path, open_ids: set[str] = frozenset()
) -> list[InterruptedRecording]:
    """The interrupted recordings in ``data_dir`` (journals not in ``open_ids``), oldest first.

    Unreadable files are skipped (they stay on disk for inspection).
    """
    out = []
    folder = journal_dir(data_dir)
    if not folder.is_dir():
        return out
    for path in sorted(folder.glob(f"*{_SUFFIX}")):
        if path.name.removesuffix(_SUFFIX) in open_ids:
            continue
        try:
            out.append(read_journal(path))
        except (InvalidInput, KeyError, TypeError, ValueError, OSError):
            continue
    return sorted(out, key=lambda r: r.started)


def get_interrupted(data_dir: Path, journal_id: str) -> InterruptedRecording:
    """One interrupted recording.

    Raises:
        InvalidInput: a malformed id. NotFound: no such journal.
    """
    check_id(journal_id, "journal_id")
    path = journal_dir(data_dir) / f"{journal_id}{_SUFFIX}"
    if not path.is_file():
        raise NotFound(f"no interrupted recording {journal_id}")
    return read_journal(path)
