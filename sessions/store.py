"""The session store: SQLite (WAL) metadata plus one file per time series or model.

Layout of a data directory::

    <data_dir>/studio.sqlite                     metadata (sessions, demonstrations, …)
    <data_dir>/sessions/<sid>/demos/<id>.parquet one demonstration (see demofile)
    <data_dir>/sessions/<sid>/models/<id>.<ext>  one fitted model (bytes of its format)
    <data_dir>/sessions/<sid>/reproductions/<id>.json
    <data_dir>/sessions/<sid>/jobs/<id>.rrd      the rerun recording of a job

Every change is one transaction. A file is written first (temporary file, fsync,
rename) and its row inserted after, so a crash leaves at worst an unreferenced file,
which :meth:`SessionStore.open` removes; a deleted row's file goes after the commit.
Jobs found queued or running when a store opens belong to a process that died:
they are marked failed.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import shutil
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import ClassVar, TypeVar

from learning.context import ContextError, ContextSchema
from learning.files import write_atomic

from .demofile import DemoArrays, read_parquet
from .errors import Conflict, Corrupt, InvalidInput, NotFound, context_input
from .migrations import SCHEMA_VERSION, migrate
from .text import MAX_TEXT, check_text

JOB_STATES = ("queued", "running", "succeeded", "failed", "cancelled")
JOB_FINAL = ("succeeded", "failed", "cancelled")
DEMO_SOURCES = ("recorded", "uploaded", "scripted", "imported", "interrupted")
MODEL_EXTENSIONS = ("npz", "json")
_ID_CHARS = set("0123456789abcdef")


def new_id() -> str:
    """Return a fresh 12-hex-digit id."""
    return uuid.uuid4().hex[:12]


def check_id(value: str, field: str = "id") -> str:
    """Return ``value`` if it is a valid id (12 lowercase hex digits)."""
    if not isinstance(value, str) or len(value) != 12 or not set(value) <= _ID_CHARS:
        raise InvalidInput(field, f"invalid id {value!r}")
    return value


def frame_pairs(task_frames: list[str]) -> tuple[tuple[str, str], ...]:
    """Return the unordered pairs of task frames in the order demonstrations store them."""
    return tuple(itertools.combinations(task_frames, 2))


def write_verified(path: Path, data: bytes) -> Path:
    """Write a file atomically, then read it back and check its SHA-256.

    Raises:
        Corrupt: the bytes on disk are not the ones written (the file is removed).
    """
    write_atomic(path, data)
    try:
        back = Path(path).read_bytes()
    except OSError as exc:
        Path(path).unlink(missing_ok=True)
        raise Corrupt(f"{Path(path).name}: cannot be read back after writing ({exc})") from None
    if sha256(back) != sha256(data):
        Path(path).unlink(missing_ok=True)
        raise Corrupt(f"{Path(path).name}: the bytes on disk differ from the bytes written")
    return Path(path)


def sha256(data: bytes) -> str:
    """Return the hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


class _Row:
    """Base of the stored records: one field per column, JSON columns decoded.

    ``_JSON`` names the columns stored as JSON text (NULL stays ``None``).
    """

    _JSON: ClassVar[tuple[str, ...]] = ()
    _TABLE: ClassVar[str] = ""
    _ID_FIELD: ClassVar[str] = "id"

    @classmethod
    def from_row(cls, row: sqlite3.Row):
        """Build the record from its database row."""
        values = {}
        for f in fields(cls):
            v = row[f.name]
            values[f.name] = json.loads(v) if f.name in cls._JSON and v is not None else v
        return cls(**values)

    def to_dict(self) -> dict:
        """Return the JSON form."""
        return asdict(self)


def parse_context_schema(items: list[dict] | ContextSchema) -> ContextSchema:
    """Return the context schema of a session from its stored (JSON) form.

    :mod:`learning.context` checks what the variables mean; their units and
    categories are stored texts, so they pass the one text check as well.

    Raises:
        InvalidInput: naming the field (``context_schema.<name>.<key>``).
    """
    if not isinstance(items, ContextSchema):
        with context_input():
            items = ContextSchema.from_list(items)
    for v in items.variables:
        where = f"context_schema.{v.name}"
        check_text(f"{where}.unit", v.unit)
        for k, cat in enumerate(v.categories):
            check_text(f"{where}.categories.{k}", cat, allow_empty=False)
    return items


@dataclass(frozen=True)
class SessionInfo(_Row):
    """A session's metadata."""

    _JSON = ("task_frames", "context_schema")
    id: str
    name: str
    robot: str
    task_frames: list[str]
    context_schema: list[dict]
    description: str
    created: float
    updated: float

    @property
    def schema(self) -> ContextSchema:
        """The context schema as an object."""
        return ContextSchema.from_list(self.context_schema)

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        """Frame pairs of the demonstrations."""
        return frame_pairs(self.task_frames)


@dataclass(frozen=True)
class DemoInfo(_Row):
    """A demonstration's metadata (its arrays are in the Parquet file)."""

    _JSON = ("context",)
    _TABLE, _ID_FIELD = "demonstrations", "demo_id"
    id: str
    session_id: str
    label: str
    context: dict
    n_samples: int
    duration: float
    source: str
    file: str
    sha256: str
    created: float

    @property
    def title(self) -> str:
        """What pickers and lists show: the label, or for an unlabelled one its take time."""
        return self.label or demo_title(self.created)


def demo_title(created: float) -> str:
    """The readable name of an unlabelled demonstration (``created``: s since the epoch)."""
    return "demo · " + time.strftime("%m-%d %H:%M:%S", time.localtime(created))


#: SQL condition on ``demonstrations d``: the demonstration is not in the trash
_NOT_TRASHED = (
    "NOT EXISTS (SELECT 1 FROM demonstration_trash t WHERE t.session_id=d.session_id AND t.id=d.id)"
)


@dataclass(frozen=True)
class TrashedDemo:
    """A demonstration in the trash: its metadata, when and why it went there.

    Attributes:
        demo: the demonstration (its row and file are kept).
        trashed: when it was trashed (s since the epoch).
        reason: ``"deleted"``; ``"trimmed"`` when a trimmed version replaced it;
            ``"untrimmed"`` for a trimmed version whose original was restored.
        replaced_by: id of that trimmed version, or None.
    """

    demo: DemoInfo
    trashed: float
    reason: str
    replaced_by: str | None

    def to_dict(self) -> dict:
        """Return the JSON form (the demonstration's fields and the trash's)."""
        return {
            **self.demo.to_dict(),
            "trashed": self.trashed,
            "reason": self.reason,
            "replaced_by": self.replaced_by,
        }


@dataclass(frozen=True)
class ModelInfo(_Row):
    """A fitted model's metadata (its parameters are in the model file)."""

    _JSON = ("hyperparameters", "metrics", "demonstrations")
    _TABLE, _ID_FIELD = "models", "model_id"
    id: str
    session_id: str
    kind: str
    hyperparameters: dict
    metrics: dict
    demonstrations: list[str]
    file: str
    sha256: str
    created: float


@dataclass(frozen=True)
class ReproductionInfo(_Row):
    """A stored reproduction (predicted trajectory and priorities in its JSON file)."""

    _JSON = ("context",)
    _TABLE, _ID_FIELD = "reproductions", "reproduction_id"
    id: str
    session_id: str
    model_id: str
    context: dict
    file: str
    sha256: str
    created: float


@dataclass(frozen=True)
class OptimizationRunInfo(_Row):
    """A finished optimization run."""

    _JSON = ("config", "result")
    id: str
    session_id: str
    model_id: str | None
    config: dict
    result: dict
    created: float


@dataclass(frozen=True)
class JobInfo(_Row):
    """A background job."""

    _JSON = ("params", "result")
    id: str
    session_id: str | None
    kind: str
    state: str
    progress: float
    message: str
    params: dict
    result: dict | None
    error: str | None
    created: float
    started: float | None
    finished: float | None


_R = TypeVar("_R", bound=_Row)


def canonical_json(value) -> str:
    """Return ``value`` as JSON with sorted keys; NaN and infinity are refused."""
    return json.dumps(value, sort_keys=True, allow_nan=False)


class SessionStore:
    """All sessions under one data directory; thread-safe (one lock, one connection).

    Args:
        data_dir: folder of the database and files; created when missing.

    """

    def __init__(self, data_dir: Path | str):
        self.data_dir = Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self._conn = sqlite3.connect(
            self.data_dir / "studio.sqlite", isolation_level=None, check_same_thread=False
        )
        self._conn.row_factory = sqlite3.Row
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=FULL")
        self._conn.execute("PRAGMA foreign_keys=ON")
        self.migrated_from = migrate(self._conn)
        self.recovered_jobs = self._fail_interrupted_jobs()
        self._sweep_unreferenced_files()

    schema_version = SCHEMA_VERSION

    def close(self) -> None:
        """Close the database connection."""
        with self._lock:
            self._conn.close()

    def __enter__(self) -> SessionStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._conn.execute("BEGIN IMMEDIATE")
            try:
                yield self._conn
            except BaseException:
                self._conn.execute("ROLLBACK")
                raise
            self._conn.execute("COMMIT")

    def transaction(self) -> contextlib.AbstractContextManager[sqlite3.Connection]:
        """One write transaction (``BEGIN IMMEDIATE`` … ``COMMIT``, rolled back on error).

        For writers of several tables at once (the archive import).
        """
        return self._tx()

    def _rows(self, sql: str, args: tuple = ()) -> list[sqlite3.Row]:
        with self._lock:
            return self._conn.execute(sql, args).fetchall()

    # Tables are module constants, never user input: formatting them into SQL is safe.
    def _list(self, cls: type[_R], session_id: str) -> list[_R]:
        """Records of ``cls`` in a session, oldest first (raises NotFound for the session)."""
        self.get_session(session_id)
        sql = f"SELECT * FROM {cls._TABLE} WHERE session_id=? ORDER BY created, id"
        return [cls.from_row(r) for r in self._rows(sql, (session_id,))]

    def _get(self, cls: type[_R], session_id: str, item_id: str) -> _R:
        """One record of ``cls`` in a session; a malformed id names ``cls._ID_FIELD``."""
        check_id(item_id, cls._ID_FIELD)
        sql = f"SELECT * FROM {cls._TABLE} WHERE session_id=? AND id=?"
        rows = self._rows(sql, (session_id, item_id))
        if not rows:
            raise NotFound(f"no {cls._TABLE[:-1]} {item_id} in session {session_id}")
        return cls.from_row(rows[0])

    def session_dir(self, session_id: str) -> Path:
        """Folder of a session's files."""
        return self.data_dir / "sessions" / check_id(session_id, "session_id")

    def _insert_with_file(
        self, session_id: str, path: Path, data: bytes, sql: str, args: tuple, touch: bool = True
    ) -> None:
        # The file first, then its row: a crash in between leaves only an unreferenced
        # file (swept at open); a failed insert removes it at once. The file is read
        # back and checked before its row exists, so no row names a file that is wrong.
        write_verified(path, data)
        try:
            with self._tx() as c:
                c.execute(sql, args)
                if touch:
                    self._touch(c, session_id)
        except BaseException:
            path.unlink(missing_ok=True)
            raise

    def _delete_with_file(self, table: str, session_id: str, info) -> None:
        # The row first, then its file (a crash in between leaves an unreferenced file).
        with self._tx() as c:
            c.execute(f"DELETE FROM {table} WHERE session_id=? AND id=?", (session_id, info.id))
            self._touch(c, session_id)
        (self.session_dir(session_id) / info.file).unlink(missing_ok=True)

    def _file_bytes(self, session_id: str, info) -> bytes:
        """The bytes of a row's file, verified against the row's SHA-256.

        Raises:
            Corrupt: the file is missing or its bytes are not the ones stored, naming
                the object (``demonstration <id>``, ``model <id>``, …).
        """
        kind = {"DemoInfo": "demonstration", "ModelInfo": "model"}.get(type(info).__name__)
        what = f"{kind or type(info).__name__.removesuffix('Info').lower()} {info.id}"
        try:
            data = (self.session_dir(session_id) / info.file).read_bytes()
        except FileNotFoundError:
            raise Corrupt(f"{what}: its file {info.file} is missing") from None
        except OSError as exc:
            raise Corrupt(f"{what}: its file {info.file} cannot be read ({exc})") from None
        if sha256(data) != info.sha256:
            raise Corrupt(f"{what}: its file {info.file} fails its SHA-256 check (damaged)")
        return data

    def verify_file(self, session_id: str, info) -> None:
        """Check a row's file against its SHA-256 (``Corrupt`` when it fails)."""
        self._file_bytes(session_id, info)

    # -- recovery ----------------------------------------------------------------------
    def _fail_interrupted_jobs(self) -> list[str]:
        rows = self._rows("SELECT id FROM jobs WHERE state IN ('queued', 'running')")
        ids = [r["id"] for r in rows]
        if ids:
            with self._tx() as c:
                c.execute(
                    "UPDATE jobs SET state='failed', error=?, message=?, finished=? "
                    "WHERE state IN ('queued', 'running')",
                    (
                        "interrupted: the server stopped while the job ran",
                        "interrupted",  # not the last progress message of the dead job
                        time.time(),
                    ),
                )
        return ids

    def _sweep_unreferenced_files(self) -> None:
        root = self.data_dir / "sessions"
        if not root.exists():
            return
        known = {r["id"] for r in self._rows("SELECT id FROM sessions")}
        files = set()
        for table in ("demonstrations", "models", "reproductions"):
            files |= {(r[0], r[1]) for r in self._rows(f"SELECT session_id, file FROM {table}")}
        for sdir in root.iterdir():
            if sdir.name not in known:
                shutil.rmtree(sdir, ignore_errors=True)
                continue
            for sub in ("demos", "models", "reproductions"):
                for f in (sdir / sub).glob("*") if (sdir / sub).exists() else ():
                    if (sdir.name, f"{sub}/{f.name}") not in files:
                        f.unlink(missing_ok=True)

    # -- sessions ----------------------------------------------------------------------
    def create_session(
        self,
        name: str,
        robot: str,
        task_frames: list[str],
        context_schema: list[dict] | ContextSchema,
        description: str = "",
        session_id: str | None = None,
    ) -> SessionInfo:
        """Create a session.

        Args:
            name: display name (1–200 characters).
            robot: catalog robot name (checked by the caller against the catalog).
            task_frames: at least two distinct task frames; demonstrations hold one
                relative pose and twist per unordered pair of them.
            context_schema: the context variables.
            description: free text.
            session_id: keep this id (import); a fresh one by default.

        Raises:
            InvalidInput: a bad field. Conflict: ``session_id`` already exists.

        """
        check_text("name", name, allow_empty=False)
        check_text("description", description, MAX_TEXT)
        if not isinstance(robot, str) or not robot:
            raise InvalidInput("robot", "missing")
        if (
            not isinstance(task_frames, list | tuple)
            or len(task_frames) < 2
            or len(set(task_frames)) != len(task_frames)
            or not all(isinstance(f, str) and f for f in task_frames)
        ):
            raise InvalidInput("task_frames", "needs at least two distinct frame names")
        context_schema = parse_context_schema(context_schema)
        if not isinstance(description, str) or len(description) > 10_000:
            raise InvalidInput("description", "must be a string of at most 10000 characters")
        sid = new_id() if session_id is None else check_id(session_id, "session_id")
        now = time.time()
        with self._tx() as c:
            if c.execute("SELECT 1 FROM sessions WHERE id=?", (sid,)).fetchone():
                raise Conflict(f"session {sid} already exists")
            c.execute(
                "INSERT INTO sessions VALUES (?,?,?,?,?,?,?,?)",
                (
                    sid,
                    name,
                    robot,
                    canonical_json(list(task_frames)),
                    canonical_json(context_schema.to_list()),
                    description,
                    now,
                    now,
                ),
            )
        return self.get_session(sid)

    def get_session(self, session_id: str) -> SessionInfo:
        """Return one session. Raises :class:`NotFound`."""
        check_id(session_id, "session_id")
        rows = self._rows("SELECT * FROM sessions WHERE id=?", (session_id,))
        if not rows:
            raise NotFound(f"no session {session_id}")
        return SessionInfo.from_row(rows[0])

    def list_sessions(self) -> list[SessionInfo]:
        """Return every session, oldest first."""
        return [
            SessionInfo.from_row(r) for r in self._rows("SELECT * FROM sessions ORDER BY created")
        ]

    def update_session(
        self,
        session_id: str,
        name: str | None = None,
        description: str | None = None,
        context_schema: list[dict] | None = None,
    ) -> SessionInfo:
        """Change name, description or context schema.

        A new schema must accept the context of every stored demonstration.

        Raises:
            InvalidInput: bad field, or a demonstration whose context the new schema
                rejects (named in the message).

        """
        current = self.get_session(session_id)
        if name is not None and (not isinstance(name, str) or not 0 < len(name) <= 200):
            raise InvalidInput("name", "needs 1 to 200 characters")
        if description is not None and (
            not isinstance(description, str) or len(description) > 10_000
        ):
            raise InvalidInput("description", "must be a string of at most 10000 characters")
        schema_json = None
        if context_schema is not None:
            schema = parse_context_schema(context_schema)
            for d in self.list_demonstrations(session_id):
                try:
                    schema.validate(d.context)
                except ContextError as exc:
                    raise InvalidInput(
                        "context_schema", f"rejects demonstration {d.id}: {exc}"
                    ) from None
            schema_json = canonical_json(schema.to_list())
        with self._tx() as c:
            c.execute(
                "UPDATE sessions SET name=?, description=?, context_schema=?, updated=? WHERE id=?",
                (
                    current.name if name is None else name,
                    current.description if description is None else description,
                    canonical_json(current.context_schema) if schema_json is None else schema_json,
                    time.time(),
                    session_id,
                ),
            )
        return self.get_session(session_id)

    def _touch(self, c: sqlite3.Connection, session_id: str) -> None:
        c.execute("UPDATE sessions SET updated=? WHERE id=?", (time.time(), session_id))

    def delete_session(self, session_id: str) -> None:
        """Delete a session with all its rows and files."""
        self.get_session(session_id)
        with self._tx() as c:
            c.execute("DELETE FROM sessions WHERE id=?", (session_id,))
        shutil.rmtree(self.session_dir(session_id), ignore_errors=True)

    # -- controller spec ---------------------------------------------------------------
    #: file of a session's controller spec (YAML text), beside its other files
    CONTROLLER_FILE = "controller.yaml"

    def set_controller_spec(self, session_id: str, text: str) -> None:
        """Save the session's controller spec (YAML text, validated by the caller)."""
        self.get_session(session_id)
        if not isinstance(text, str):
            raise InvalidInput("spec", "the controller spec must be text")
        write_atomic(self.session_dir(session_id) / self.CONTROLLER_FILE, text.encode())
        with self._tx() as c:
            self._touch(c, session_id)

    def controller_spec(self, session_id: str) -> str | None:
        """The session's controller spec (YAML text), or None when it has none."""
        self.get_session(session_id)
        path = self.session_dir(session_id) / self.CONTROLLER_FILE
        return path.read_text() if path.is_file() else None

    # -- demonstrations ----------------------------------------------------------------
    def add_demonstration(
        self,
        session_id: str,
        arrays: DemoArrays,
        context: dict,
        label: str = "",
        source: str = "recorded",
        demo_id: str | None = None,
        created: float | None = None,
    ) -> DemoInfo:
        """Store one demonstration (Parquet file, then its row).

        Raises:
            InvalidInput: pairs that are not the session's frame pairs, a context the
                schema rejects, a bad label or source.

        """
        session = self.get_session(session_id)
        if not isinstance(arrays, DemoArrays):
            raise InvalidInput("demonstration", "expected DemoArrays")
        if arrays.pairs != session.pairs:
            raise InvalidInput(
                "pairs",
                f"expected {['~'.join(p) for p in session.pairs]}, "
                f"got {['~'.join(p) for p in arrays.pairs]}",
            )
        with context_input():
            context = session.schema.validate(context)
        label = _check_label(label)
        if source not in DEMO_SOURCES:
            raise InvalidInput("source", f"must be one of {DEMO_SOURCES}")
        did = new_id() if demo_id is None else check_id(demo_id, "demo_id")
        data = arrays.to_parquet_bytes()
        rel = f"demos/{did}.parquet"
        path = self.session_dir(session_id) / rel
        if path.exists():
            raise Conflict(f"demonstration {did} already exists")
        self._insert_with_file(
            session_id,
            path,
            data,
            "INSERT INTO demonstrations (id, session_id, label, context, n_samples, "
            "duration, file, sha256, created, source) VALUES (?,?,?,?,?,?,?,?,?,?)",
            (
                did,
                session_id,
                label,
                canonical_json(context),
                arrays.n_samples,
                arrays.duration,
                rel,
                sha256(data),
                time.time() if created is None else created,
                source,
            ),
        )
        return self.get_demonstration(session_id, did)

    def list_demonstrations(self, session_id: str) -> list[DemoInfo]:
        """Return a session's demonstrations, oldest first (those in the trash left out)."""
        self.get_session(session_id)
        sql = (
            f"SELECT d.* FROM demonstrations d WHERE session_id=? AND {_NOT_TRASHED} "
            "ORDER BY created, id"
        )
        return [DemoInfo.from_row(r) for r in self._rows(sql, (session_id,))]

    def get_demonstration(self, session_id: str, demo_id: str) -> DemoInfo:
        """Return one demonstration's metadata. Raises :class:`NotFound` (also when trashed)."""
        info = self._get(DemoInfo, session_id, demo_id)
        if self._trash_row(session_id, demo_id) is not None:
            raise NotFound(f"demonstration {demo_id} is in the trash (restore it first)")
        return info

    # -- the demonstration trash -------------------------------------------------------
    def _trash_row(self, session_id: str, demo_id: str) -> sqlite3.Row | None:
        rows = self._rows(
            "SELECT * FROM demonstration_trash WHERE session_id=? AND id=?", (session_id, demo_id)
        )
        return rows[0] if rows else None

    def list_trash(self, session_id: str) -> list[TrashedDemo]:
        """The session's trashed demonstrations, most recently trashed first."""
        self.get_session(session_id)
        rows = self._rows(
            "SELECT d.*, t.trashed AS t_trashed, t.reason AS t_reason, "
            "t.replaced_by AS t_replaced_by FROM demonstrations d JOIN demonstration_trash t "
            "ON t.session_id=d.session_id AND t.id=d.id WHERE d.session_id=? "
            "ORDER BY t.trashed DESC, d.id",
            (session_id,),
        )
        return [
            TrashedDemo(DemoInfo.from_row(r), r["t_trashed"], r["t_reason"], r["t_replaced_by"])
            for r in rows
        ]

    def _trashed(self, session_id: str, demo_id: str) -> TrashedDemo:
        check_id(demo_id, "demo_id")
        for item in self.list_trash(session_id):
            if item.demo.id == demo_id:
                return item
        raise NotFound(f"no demonstration {demo_id} in the trash of session {session_id}")

    def trash_demonstration(self, session_id: str, demo_id: str) -> DemoInfo:
        """Move a demonstration to the trash: its row and file stay, lists leave it out."""
        info = self.get_demonstration(session_id, demo_id)
        with self._tx() as c:
            c.execute(
                "INSERT INTO demonstration_trash (session_id, id, trashed, reason) "
                "VALUES (?,?,?,'deleted')",
                (session_id, demo_id, time.time()),
            )
            self._touch(c, session_id)
        return info

    def restore_demonstration(self, session_id: str, demo_id: str) -> DemoInfo:
        """Take a demonstration out of the trash, its file checked against its SHA-256.

        A demonstration trimmed away comes back in place of its trimmed version (which
        goes to the trash), so a restore undoes a trim.

        Raises:
            NotFound: it is not in the trash.
            Conflict: the session's context schema now rejects its context.
            Corrupt: its file is missing or damaged.
        """
        item = self._trashed(session_id, demo_id)
        try:
            self.get_session(session_id).schema.validate(item.demo.context)
        except ContextError as exc:
            reason = f"demonstration {demo_id}: the session's schema rejects it ({exc})"
            raise Conflict(reason) from None
        self.verify_file(session_id, item.demo)
        replacement = item.replaced_by
        if replacement is not None and self._trash_row(session_id, replacement) is not None:
            replacement = None
        if replacement is not None and not self._rows(
            "SELECT 1 FROM demonstrations WHERE session_id=? AND id=?", (session_id, replacement)
        ):
            replacement = None
        with self._tx() as c:
            c.execute(
                "DELETE FROM demonstration_trash WHERE session_id=? AND id=?", (session_id, demo_id)
            )
            if replacement is not None:
                c.execute(
                    "INSERT INTO demonstration_trash (session_id, id, trashed, reason) "
                    "VALUES (?,?,?,'untrimmed')",
                    (session_id, replacement, time.time()),
                )
            self._touch(c, session_id)
        return self.get_demonstration(session_id, demo_id)

    def purge_demonstration(self, session_id: str, demo_id: str) -> None:
        """Delete a trashed demonstration for good (row, then file)."""
        item = self._trashed(session_id, demo_id)
        self._delete_with_file("demonstrations", session_id, item.demo)

    def replace_demonstration(self, session_id: str, demo_id: str, arrays: DemoArrays) -> DemoInfo:
        """Store ``arrays`` as a new version of a demonstration; the old one goes to the trash.

        The new version keeps the label, context and source. Both changes are one
        transaction, after the new file is written and verified.
        """
        old = self.get_demonstration(session_id, demo_id)
        if arrays.pairs != self.get_session(session_id).pairs:
            raise InvalidInput("pairs", "a new version must keep the session's frame pairs")
        did = new_id()
        data = arrays.to_parquet_bytes()
        rel = f"demos/{did}.parquet"
        path = self.session_dir(session_id) / rel
        write_verified(path, data)
        try:
            with self._tx() as c:
                c.execute(
                    "INSERT INTO demonstrations (id, session_id, label, context, n_samples, "
                    "duration, file, sha256, created, source) VALUES (?,?,?,?,?,?,?,?,?,?)",
                    (
                        did,
                        session_id,
                        old.label,
                        canonical_json(old.context),
                        arrays.n_samples,
                        arrays.duration,
                        rel,
                        sha256(data),
                        # the new version takes the old one's place in the (oldest first) lists
                        old.created,
                        old.source,
                    ),
                )
                c.execute(
                    "INSERT INTO demonstration_trash (session_id, id, trashed, reason, "
                    "replaced_by) VALUES (?,?,?,'trimmed',?)",
                    (session_id, demo_id, time.time(), did),
                )
                self._touch(c, session_id)
        except BaseException:
            path.unlink(missing_ok=True)
            raise
        return self.get_demonstration(session_id, did)

    def load_demonstration(self, session_id: str, demo_id: str) -> DemoArrays:
        """Return one demonstration's arrays."""
        info = self.get_demonstration(session_id, demo_id)
        return read_parquet(self._file_bytes(session_id, info))

    def demonstration_bytes(self, session_id: str, demo_id: str) -> bytes:
        """Return the Parquet file of one demonstration."""
        return self._file_bytes(session_id, self.get_demonstration(session_id, demo_id))

    def relabel_demonstration(
        self, session_id: str, demo_id: str, label: str | None = None, context: dict | None = None
    ) -> DemoInfo:
        """Change a demonstration's label and/or context."""
        info = self.get_demonstration(session_id, demo_id)
        new_label = info.label if label is None else _check_label(label)
        new_context = info.context
        if context is not None:
            with context_input():
                new_context = self.get_session(session_id).schema.validate(context)
        with self._tx() as c:
            c.execute(
                "UPDATE demonstrations SET label=?, context=? WHERE session_id=? AND id=?",
                (new_label, canonical_json(new_context), session_id, demo_id),
            )
            self._touch(c, session_id)
        return self.get_demonstration(session_id, demo_id)

    def delete_demonstration(self, session_id: str, demo_id: str) -> None:
        """Delete a demonstration for good (row, then file); the trash keeps it instead."""
        info = self.get_demonstration(session_id, demo_id)
        self._delete_with_file("demonstrations", session_id, info)

    # -- models ------------------------------------------------------------------------
    def add_model(
        self,
        session_id: str,
        kind: str,
        data: bytes,
        ext: str = "npz",
        hyperparameters: dict | None = None,
        metrics: dict | None = None,
        demonstrations: list[str] | None = None,
        model_id: str | None = None,
        created: float | None = None,
    ) -> ModelInfo:
        """Store a fitted model's file and metadata.

        Args:
            session_id: the session.
            kind: model class name (e.g. ``"GMRPolicy"``).
            data: the model file's bytes in the learning package's format.
            ext: file extension, one of ``MODEL_EXTENSIONS``.
            hyperparameters: the constructor arguments it was fitted with.
            metrics: scores (e.g. cross-validation MAE).
            demonstrations: ids of the demonstrations it was fitted on.
            model_id: keep this id (import); a fresh one by default.
            created: creation time (s since the epoch); now by default.

        """
        self.get_session(session_id)
        if not isinstance(kind, str) or not 0 < len(kind) <= 64:
            raise InvalidInput("kind", "needs 1 to 64 characters")
        if ext not in MODEL_EXTENSIONS:
            raise InvalidInput("ext", f"must be one of {MODEL_EXTENSIONS}")
        if not isinstance(data, bytes | bytearray) or not data:
            raise InvalidInput("data", "empty model file")
        mid = new_id() if model_id is None else check_id(model_id, "model_id")
        rel = f"models/{mid}.{ext}"
        path = self.session_dir(session_id) / rel
        if path.exists():
            raise Conflict(f"model {mid} already exists")
        data = bytes(data)
        self._insert_with_file(
            session_id,
            path,
            data,
            "INSERT INTO models VALUES (?,?,?,?,?,?,?,?,?)",
            (
                mid,
                session_id,
                kind,
                canonical_json(hyperparameters or {}),
                canonical_json(metrics or {}),
                canonical_json(list(demonstrations or [])),
                rel,
                sha256(data),
                time.time() if created is None else created,
            ),
        )
        return self.get_model(session_id, mid)

    def list_models(self, session_id: str) -> list[ModelInfo]:
        """Return a session's models, oldest first."""
        return self._list(ModelInfo, session_id)

    def get_model(self, session_id: str, model_id: str) -> ModelInfo:
        """Return one model's metadata. Raises :class:`NotFound`."""
        return self._get(ModelInfo, session_id, model_id)

    def model_bytes(self, session_id: str, model_id: str) -> bytes:
        """Return a model's file."""
        return self._file_bytes(session_id, self.get_model(session_id, model_id))

    def delete_model(self, session_id: str, model_id: str) -> None:
        """Delete a model (row, then file)."""
        self._delete_with_file("models", session_id, self.get_model(session_id, model_id))

    # -- reproductions -----------------------------------------------------------------
    def add_reproduction(
        self,
        session_id: str,
        model_id: str,
        context: dict,
        result: dict,
        reproduction_id: str | None = None,
        created: float | None = None,
    ) -> ReproductionInfo:
        """Store a reproduction: the context and the predicted trajectory (JSON)."""
        session = self.get_session(session_id)
        self.get_model(session_id, model_id)
        with context_input():
            context = session.schema.validate(context)
        try:
            data = canonical_json(result).encode()
        except (TypeError, ValueError) as exc:
            raise InvalidInput("result", f"not JSON-able without NaN ({exc})") from None
        rid = new_id() if reproduction_id is None else check_id(reproduction_id)
        rel = f"reproductions/{rid}.json"
        path = self.session_dir(session_id) / rel
        self._insert_with_file(
            session_id,
            path,
            data,
            "INSERT INTO reproductions VALUES (?,?,?,?,?,?,?)",
            (
                rid,
                session_id,
                model_id,
                canonical_json(context),
                rel,
                sha256(data),
                time.time() if created is None else created,
            ),
            touch=False,
        )
        return self.get_reproduction(session_id, rid)

    def get_reproduction(self, session_id: str, reproduction_id: str) -> ReproductionInfo:
        """Return one reproduction's metadata."""
        return self._get(ReproductionInfo, session_id, reproduction_id)

    def list_reproductions(self, session_id: str) -> list[ReproductionInfo]:
        """Return a session's reproductions, oldest first."""
        return self._list(ReproductionInfo, session_id)

    def reproduction_result(self, session_id: str, reproduction_id: str) -> dict:
        """Return the stored predicted trajectory of a reproduction."""
        info = self.get_reproduction(session_id, reproduction_id)
        return json.loads(self._file_bytes(session_id, info))

    # -- optimization runs -------------------------------------------------------------
    def add_optimization_run(
        self,
        session_id: str,
        config: dict,
        result: dict,
        model_id: str | None = None,
        run_id: str | None = None,
        created: float | None = None,
    ) -> OptimizationRunInfo:
        """Store a finished optimization run (configuration and result as JSON)."""
        self.get_session(session_id)
        rid = new_id() if run_id is None else check_id(run_id)
        with self._tx() as c:
            c.execute(
                "INSERT INTO optimization_runs VALUES (?,?,?,?,?,?)",
                (
                    rid,
                    session_id,
                    model_id,
                    canonical_json(config),
                    canonical_json(result),
                    time.time() if created is None else created,
                ),
            )
        return self.list_optimization_runs(session_id, rid)[0]

    def set_optimization_result(self, session_id: str, run_id: str, result: dict) -> None:
        """Replace a stored run's result (a computation added to it afterwards).

        Raises:
            NotFound: no such run in the session.
        """
        with self._tx() as c:
            n = c.execute(
                "UPDATE optimization_runs SET result=? WHERE session_id=? AND id=?",
                (canonical_json(result), session_id, run_id),
            ).rowcount
        if n != 1:
            raise NotFound(f"no optimization run {run_id!r}")

    def list_optimization_runs(
        self, session_id: str, run_id: str | None = None
    ) -> list[OptimizationRunInfo]:
        """Return a session's optimization runs (or only ``run_id``)."""
        self.get_session(session_id)
        sql = "SELECT * FROM optimization_runs WHERE session_id=?"
        args: tuple = (session_id,)
        if run_id is not None:
            sql, args = sql + " AND id=?", (session_id, run_id)
        rows = self._rows(sql + " ORDER BY created, id", args)
        return [OptimizationRunInfo.from_row(r) for r in rows]

    # -- jobs --------------------------------------------------------------------------
    def create_job(self, kind: str, params: dict, session_id: str | None = None) -> JobInfo:
        """Create a queued job."""
        if session_id is not None:
            self.get_session(session_id)
        jid = new_id()
        with self._tx() as c:
            c.execute(
                "INSERT INTO jobs (id, session_id, kind, state, params, created) "
                "VALUES (?,?,?,?,?,?)",
                (jid, session_id, kind, "queued", canonical_json(params), time.time()),
            )
        return self.get_job(jid)

    def update_job(
        self,
        job_id: str,
        state: str | None = None,
        progress: float | None = None,
        message: str | None = None,
        result: dict | None = None,
        error: str | None = None,
    ) -> JobInfo:
        """Change a job's state, progress (clipped to [0, 1]), message, result or error."""
        job = self.get_job(job_id)
        if state is not None and state not in JOB_STATES:
            raise InvalidInput("state", f"must be one of {JOB_STATES}")
        now = time.time()
        new_state = job.state if state is None else state
        started = job.started if not (state == "running" and job.started is None) else now
        finished = now if state in JOB_FINAL else job.finished
        prog = job.progress if progress is None else min(1.0, max(0.0, float(progress)))
        with self._tx() as c:
            c.execute(
                "UPDATE jobs SET state=?, progress=?, message=?, result=?, error=?, started=?, "
                "finished=? WHERE id=?",
                (
                    new_state,
                    prog,
                    job.message if message is None else message,
                    canonical_json(result)
                    if result is not None
                    else (None if job.result is None else canonical_json(job.result)),
                    job.error if error is None else error,
                    started,
                    finished,
                    job_id,
                ),
            )
        return self.get_job(job_id)

    def get_job(self, job_id: str) -> JobInfo:
        """Return one job. Raises :class:`NotFound`."""
        check_id(job_id, "job_id")
        rows = self._rows("SELECT * FROM jobs WHERE id=?", (job_id,))
        if not rows:
            raise NotFound(f"no job {job_id}")
        return JobInfo.from_row(rows[0])

    def list_jobs(self, session_id: str | None = None) -> list[JobInfo]:
        """Return jobs (of one session, or all), newest first."""
        if session_id is None:
            rows = self._rows("SELECT * FROM jobs ORDER BY created DESC, id")
        else:
            rows = self._rows(
                "SELECT * FROM jobs WHERE session_id=? ORDER BY created DESC, id", (session_id,)
            )
        return [JobInfo.from_row(r) for r in rows]

    def job_recording_path(self, job: JobInfo) -> Path:
        """Where a job's rerun recording (``.rrd``) is kept."""
        base = self.session_dir(job.session_id) if job.session_id else self.data_dir / "jobs"
        return base / "jobs" / f"{job.id}.rrd"


def _check_label(label: str) -> str:
    return check_text("label", label)
