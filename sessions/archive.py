"""Export a whole session to one archive and import it back, with checks.

An archive (``.wbcs``) is a zip file::

    manifest.json                 format, schema version, the session's rows
    demos/<id>.parquet            one file per demonstration
    models/<id>.<npz|json>        one file per model
    reproductions/<id>.json       one file per reproduction
    jobs/<id>.rrd                 the rerun recording of a finished job, if it made one
    controller.yaml               the session's controller spec, if it has one

Jobs in a final state (succeeded, failed, cancelled) travel with their rows and
recordings; a job still queued or running belongs to a process of the exporting
server and is left out. An imported job whose id is taken in the target store
(a session imported twice under two ids) gets a new id, its recording renamed.

Import checks everything before it writes anything: member names (no absolute
paths, no ``..``, no links, nothing the manifest does not list), sizes (archive,
each member, total, compression ratio), the manifest's format and schema version,
every id, every context against the schema, each file's SHA-256, each Parquet
file's layout and frame pairs, each model file with a validator, each job's
state, progress and times, and each recording's rerun header. Then it
writes the files and inserts all rows in one transaction; if that fails, nothing
of the session remains.
"""

from __future__ import annotations

import io
import json
import math
import re
import shutil
import stat
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from learning.context import ContextError
from learning.files import write_atomic

from .demofile import DemoArrays, read_parquet
from .errors import ArchiveError, Conflict, Corrupt, InvalidInput, TooLarge
from .migrations import SCHEMA_VERSION
from .store import (
    DEMO_SOURCES,
    JOB_FINAL,
    MODEL_EXTENSIONS,
    SessionInfo,
    SessionStore,
    canonical_json,
    check_id,
    frame_pairs,
    new_id,
    parse_context_schema,
    sha256,
    write_verified,
)
from .text import MAX_NAME, MAX_TEXT, check_text

FORMAT = "wbc-studio-session"
FORMAT_VERSION = 1
_MEMBER = re.compile(
    r"^(demos/[0-9a-f]{12}\.parquet|models/[0-9a-f]{12}\.(npz|json)|"
    r"reproductions/[0-9a-f]{12}\.json|jobs/[0-9a-f]{12}\.rrd)$"
)
#: first bytes of a rerun recording (``RRF`` and a format digit)
RRD_MAGIC = b"RRF"


#: the session's controller spec (YAML), when it has one
CONTROLLER_MEMBER = "controller.yaml"


@dataclass(frozen=True)
class Limits:
    """Size limits of an import (bytes), for the whole archive and per member kind.

    A member is held to the smaller of ``member`` and its kind's limit: ``manifest``
    for ``manifest.json``, ``text`` for JSON and YAML members (reproductions, JSON
    models, the controller spec), ``parquet`` for demonstrations, ``model`` for ``.npz``
    models and ``recording`` for rerun recordings. Members over ``ratio_floor`` bytes
    must also stay under their kind's compression ratio: Parquet and rerun recordings
    are compressed already, so a high ratio there means forged or padded content.
    """

    archive: int = 512 * 2**20
    member: int = 256 * 2**20
    total: int = 1024 * 2**20
    manifest: int = 16 * 2**20
    members: int = 20_000
    ratio: float = 200.0
    text: int = 16 * 2**20
    parquet: int = 64 * 2**20
    model: int = 128 * 2**20
    recording: int = 128 * 2**20
    parquet_ratio: float = 10.0
    recording_ratio: float = 50.0
    ratio_floor: int = 2**20

    def for_member(self, name: str) -> tuple[int, float]:
        """``(size limit in bytes, compression-ratio limit)`` of the member ``name``."""
        if name == "manifest.json":
            size, ratio = self.manifest, self.ratio
        elif name.endswith(".parquet"):
            size, ratio = self.parquet, self.parquet_ratio
        elif name.endswith(".npz"):
            size, ratio = self.model, self.ratio
        elif name.endswith(".rrd"):
            size, ratio = self.recording, self.recording_ratio
        else:
            size, ratio = self.text, self.ratio
        return min(size, self.member), ratio


#: bytes read from a member at a time
_CHUNK = 2**20


def validate_model_file(data: bytes, ext: str) -> None:
    """Check that a model file holds only arrays (``npz``, no pickles) or JSON.

    Raises:
        ValueError: the file does not parse.
    """
    if ext == "json":
        json.loads(data)
        return
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        for key in npz.files:
            npz[key]


def export_session(store: SessionStore, session_id: str) -> bytes:
    """Return the archive of one session (see the module docstring)."""
    session = store.get_session(session_id)
    base = store.session_dir(session_id)
    # A missing or damaged file is left out of the archive and listed under "damaged",
    # with the rows that need it, so the archive still imports and says what is lost.
    damaged = []

    def sound(rows):
        kept = []
        for row in rows:
            try:
                store.verify_file(session_id, row)
                kept.append(row)
            except Corrupt as exc:
                damaged.append({"id": row.id, "file": row.file, "reason": str(exc)})
        return kept

    demos = sound(store.list_demonstrations(session_id))
    lost = {d["id"] for d in damaged}
    models = [m for m in sound(store.list_models(session_id)) if not lost & set(m.demonstrations)]
    models_left = {m.id for m in models}
    reps = [r for r in sound(store.list_reproductions(session_id)) if r.model_id in models_left]
    runs = [
        r
        for r in store.list_optimization_runs(session_id)
        if r.model_id is None or r.model_id in models_left
    ]
    jobs, recordings = [], {}
    for job in store.list_jobs(session_id):
        if job.state not in JOB_FINAL:
            continue
        row = job.to_dict()
        path = store.job_recording_path(job)
        row["recording"] = None
        if path.is_file():
            rel = f"jobs/{job.id}.rrd"
            recordings[rel] = path.read_bytes()
            row["recording"] = {"file": rel, "sha256": sha256(recordings[rel])}
        jobs.append(row)
    manifest = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "schema_version": SCHEMA_VERSION,
        "exported": time.time(),
        "session": session.to_dict(),
        "demonstrations": [d.to_dict() for d in demos],
        "models": [m.to_dict() for m in models],
        "reproductions": [r.to_dict() for r in reps],
        "optimization_runs": [r.to_dict() for r in runs],
        "jobs": jobs,
        "damaged": damaged,
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("manifest.json", json.dumps(manifest, indent=1, sort_keys=True))
        for row in [*demos, *models, *reps]:
            # Parquet is already compressed; storing it avoids a second pass.
            kind = zipfile.ZIP_STORED if row.file.endswith(".parquet") else zipfile.ZIP_DEFLATED
            zf.writestr(row.file, (base / row.file).read_bytes(), compress_type=kind)
        for rel, blob in recordings.items():
            zf.writestr(rel, blob)
        spec = store.controller_spec(session_id)
        if spec is not None:
            zf.writestr(CONTROLLER_MEMBER, spec)
    return buf.getvalue()


def _text(field: str, value, max_length: int = MAX_NAME, allow_empty: bool = True) -> str:
    # The same text check as the API's and the store's (sessions.text).
    try:
        return check_text(field, value, max_length, allow_empty)
    except InvalidInput as exc:
        raise ArchiveError(str(exc), field=field) from None


def _time(value, field: str) -> float:
    """A finite time stamp (s); ``"abc"``, null, NaN and infinities are refused."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ArchiveError(f"manifest: {field} must be a number", field=field)
    try:
        t = float(value)
    except OverflowError:
        t = math.inf
    if not math.isfinite(t):
        raise ArchiveError(f"manifest: {field} must be finite", field=field)
    return t


def _require(d: dict, key: str, types, where: str):
    if not isinstance(d, dict) or key not in d:
        raise ArchiveError(f"manifest: {where}.{key} missing", field=f"{where}.{key}")
    value = d[key]
    # bool is an int in Python; a flag where a number belongs is still the wrong type.
    if not isinstance(value, types) or isinstance(value, bool):
        raise ArchiveError(f"manifest: {where}.{key} has the wrong type", field=f"{where}.{key}")
    return value


def _check_members(zf: zipfile.ZipFile, limits: Limits) -> dict[str, zipfile.ZipInfo]:
    infos = zf.infolist()
    if len(infos) > limits.members:
        raise TooLarge("archive", f"more than {limits.members} members")
    members: dict[str, zipfile.ZipInfo] = {}
    total = 0
    for info in infos:
        name = info.filename
        parts = name.split("/")
        if (
            name.startswith(("/", "\\"))
            or "\\" in name
            or ".." in parts
            or ":" in name
            or "\x00" in name
        ):
            raise ArchiveError(f"unsafe member path {name!r}", field="archive.members")
        mode = info.external_attr >> 16
        if stat.S_ISLNK(mode):
            raise ArchiveError(f"member {name!r} is a link", field="archive.members")
        if info.is_dir():
            continue
        if name in members:
            raise ArchiveError(f"duplicate member {name!r}", field="archive.members")
        if name not in ("manifest.json", CONTROLLER_MEMBER) and not _MEMBER.match(name):
            raise ArchiveError(f"unexpected member {name!r}", field="archive.members")
        # Refused on the declared sizes, before a byte of the member is read.
        size_limit, ratio_limit = limits.for_member(name)
        if info.file_size > size_limit:
            raise TooLarge(
                "archive.members",
                f"{name!r} declares {info.file_size} bytes, over its limit of {size_limit}",
            )
        ratio = info.file_size / max(info.compress_size, 1)
        if info.file_size > limits.ratio_floor and ratio > ratio_limit:
            raise TooLarge(
                "archive.members",
                f"{name!r} compresses {ratio:.0f}:1, over its limit of {ratio_limit:.0f}:1",
            )
        total += info.file_size
        members[name] = info
    if total > limits.total:
        raise TooLarge("archive", f"unpacks to more than {limits.total} bytes")
    if "manifest.json" not in members:
        raise ArchiveError("no manifest.json", field="archive.manifest")
    return members


def _read(zf: zipfile.ZipFile, info: zipfile.ZipInfo, limits: Limits) -> bytes:
    # The declared size can lie: read in chunks, counting, and stop at the first byte
    # over the member's limit (or over what it declared).
    limit = min(limits.for_member(info.filename)[0], info.file_size)
    chunks, count = [], 0
    with zf.open(info) as f:
        while chunk := f.read(min(_CHUNK, limit + 1 - count)):
            count += len(chunk)
            if count > limit:
                raise TooLarge(
                    "archive.members", f"{info.filename!r} holds more than {limit} bytes"
                )
            chunks.append(chunk)
    return b"".join(chunks)


def _file_row(row: dict, where: str, folder: str, exts: tuple[str, ...]) -> tuple[str, str]:
    rid = check_id(_require(row, "id", str, where), f"{where}.id")
    rel = _require(row, "file", str, where)
    ok = [f"{folder}/{rid}.{e}" for e in exts]
    if rel not in ok:
        raise ArchiveError(f"{where}.file {rel!r} does not match its id", field=f"{where}.file")
    _require(row, "sha256", str, where)
    return rid, rel


def import_session(
    store: SessionStore,
    data: bytes,
    *,
    session_id: str | None = None,
    known_robots: Callable[[str], bool] | None = None,
    validate_model: Callable[[bytes, str], None] = validate_model_file,
    limits: Limits | None = None,
    validate_controller: Callable[[str, str], None] | None = None,
    robot_sizes: Callable[[str], tuple[int, int]] | None = None,
    check_frames: Callable[[str, list[str]], None] | None = None,
    check_demonstration: Callable[[str, DemoArrays], None] | None = None,
) -> SessionInfo:
    """Import an archive made by :func:`export_session`.

    Args:
        store: the target store.
        data: the archive's bytes.
        session_id: id of the new session; the archive's own id by default.
        known_robots: predicate on the robot name (the catalog); no check when None.
        validate_model: raises on a model file that does not load.
        limits: size limits.
        validate_controller: ``(yaml_text, robot)`` raises ``ValueError`` on a controller
            spec that is not valid for the session's robot; no check when None.
        robot_sizes: ``robot -> (nq, nv)``; every demonstration must have these sizes
            (checked from the Parquet footer before its data is read); no check when None.
        check_frames: ``(robot, task_frames)`` raises :class:`InvalidInput` for a frame the
            robot lacks; no check when None.
        check_demonstration: ``(robot, arrays)`` raises :class:`InvalidInput` naming the
            field a demonstration does not fit the robot in (the API's upload check); no
            check when None.

    Returns:
        The imported session.

    Raises:
        ArchiveError: a failed check (the message names what). TooLarge: a size
            limit. Conflict: the session id exists already.
    """
    limits = limits or Limits()
    if len(data) > limits.archive:
        raise TooLarge("archive", f"over {limits.archive} bytes")
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, ValueError) as exc:
        raise ArchiveError(f"not a zip archive ({exc})") from None
    with zf:
        try:
            return _import(
                store,
                zf,
                session_id,
                known_robots,
                validate_model,
                limits,
                validate_controller,
                robot_sizes,
                check_frames,
                check_demonstration,
            )
        except (ArchiveError, Conflict, TooLarge):
            raise
        except InvalidInput as exc:
            raise ArchiveError(exc.reason, field=exc.field) from None
        except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError) as exc:
            raise ArchiveError(f"broken archive ({exc})") from None


def _import(
    store,
    zf,
    session_id,
    known_robots,
    validate_model,
    limits,
    validate_controller=None,
    robot_sizes=None,
    check_frames=None,
    check_demonstration=None,
) -> SessionInfo:
    members = _check_members(zf, limits)
    try:
        manifest = json.loads(_read(zf, members["manifest.json"], limits))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ArchiveError(f"manifest.json is not JSON ({exc})", field="manifest") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ArchiveError("not a wbc-studio session archive", field="manifest.format")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise ArchiveError(
            f"archive format version {manifest.get('format_version')!r} is not supported",
            field="manifest.format_version",
        )
    sv = manifest.get("schema_version")
    if not isinstance(sv, int) or not 1 <= sv <= SCHEMA_VERSION:
        raise ArchiveError(
            f"schema version {sv!r} is not supported (this release: 1..{SCHEMA_VERSION})",
            field="manifest.schema_version",
        )
    s = _require(manifest, "session", dict, "manifest")
    name = _text("session.name", _require(s, "name", str, "session"), allow_empty=False)
    robot = _require(s, "robot", str, "session")
    if known_robots is not None and not known_robots(robot):
        raise ArchiveError(f"unknown robot {robot!r}", field="session.robot")
    frames = _require(s, "task_frames", list, "session")
    if len(frames) < 2 or not all(isinstance(f, str) for f in frames):
        raise ArchiveError("task_frames needs at least two names", field="session.task_frames")
    if check_frames is not None:
        try:
            check_frames(robot, frames)
        except InvalidInput as exc:
            raise ArchiveError(
                f"session.task_frames: {exc.reason}", field="session.task_frames"
            ) from None
    try:
        schema = parse_context_schema(_require(s, "context_schema", list, "session"))
    except InvalidInput as exc:
        raise ArchiveError(str(exc), field="session.context_schema") from None
    description = _text("session.description", s.get("description", ""), MAX_TEXT)
    sid = check_id(_require(s, "id", str, "session") if session_id is None else session_id)
    try:
        store.get_session(sid)
        raise Conflict(f"session {sid} already exists")
    except KeyError:
        pass
    pairs = frame_pairs(frames)
    nq, nv = (None, None) if robot_sizes is None else robot_sizes(robot)

    referenced: set[str] = set()
    files: dict[str, bytes] = {}
    demo_rows, model_rows, rep_rows, run_rows = [], [], [], []

    def take(rel: str, where: str, digest: str) -> bytes:
        if rel not in members:
            raise ArchiveError(f"{where}: file {rel!r} missing from the archive", field=where)
        if rel in referenced:
            raise ArchiveError(f"{where}: file {rel!r} referenced twice", field=where)
        referenced.add(rel)
        blob = _read(zf, members[rel], limits)
        if sha256(blob) != digest:
            raise ArchiveError(f"{where}: {rel!r} fails its SHA-256 check", field=where)
        files[rel] = blob
        return blob

    demo_ids = set()
    for i, d in enumerate(_require(manifest, "demonstrations", list, "manifest")):
        where = f"demonstrations[{i}]"
        did, rel = _file_row(d, where, "demos", ("parquet",))
        blob = take(rel, where, d["sha256"])
        try:
            arrays = read_parquet(blob, nq, nv)
            if check_demonstration is not None:
                check_demonstration(robot, arrays)
        except InvalidInput as exc:  # the demonstration does not fit the robot
            raise ArchiveError(
                f"{where} (demonstration {did}): {exc.field} {exc.reason}",
                field=f"{where}.{exc.field}",
            ) from None
        try:
            context = schema.validate(_require(d, "context", dict, where))
        except (ContextError, InvalidInput) as exc:
            raise ArchiveError(f"{where}: {exc}", field=where) from None
        if arrays.pairs != pairs:
            raise ArchiveError(f"{where}: frame pairs differ from the session's", field=where)
        source = d.get("source", "imported")
        if source not in DEMO_SOURCES:
            raise ArchiveError(f"{where}.source {source!r} is unknown", field=f"{where}.source")
        label = _text(f"{where}.label", _require(d, "label", str, where))
        created = _time(_require(d, "created", (int, float), where), f"{where}.created")
        demo_ids.add(did)
        demo_rows.append(
            (
                did,
                sid,
                label,
                canonical_json(context),
                arrays.n_samples,
                arrays.duration,
                rel,
                d["sha256"],
                created,
                source,
            )
        )
    model_ids = set()
    for i, m in enumerate(_require(manifest, "models", list, "manifest")):
        where = f"models[{i}]"
        mid, rel = _file_row(m, where, "models", MODEL_EXTENSIONS)
        blob = take(rel, where, m["sha256"])
        try:
            validate_model(blob, rel.rsplit(".", 1)[1])
        except Exception as exc:  # a validator may raise anything on foreign bytes
            raise ArchiveError(f"{where}: model file does not load ({exc})", field=where) from None
        kind = _require(m, "kind", str, where)
        model_ids.add(mid)
        model_rows.append(
            (
                mid,
                sid,
                kind,
                canonical_json(_require(m, "hyperparameters", dict, where)),
                canonical_json(_require(m, "metrics", dict, where)),
                canonical_json(_require(m, "demonstrations", list, where)),
                rel,
                m["sha256"],
                _time(_require(m, "created", (int, float), where), f"{where}.created"),
            )
        )
    for i, r in enumerate(_require(manifest, "reproductions", list, "manifest")):
        where = f"reproductions[{i}]"
        rid, rel = _file_row(r, where, "reproductions", ("json",))
        blob = take(rel, where, r["sha256"])
        try:
            json.loads(blob)
            context = schema.validate(_require(r, "context", dict, where))
        except (ValueError, InvalidInput) as exc:
            raise ArchiveError(f"{where}: {exc}", field=where) from None
        model_id = _require(r, "model_id", str, where)
        if model_id not in model_ids:
            raise ArchiveError(f"{where}: unknown model {model_id!r}", field=f"{where}.model_id")
        rep_rows.append(
            (
                rid,
                sid,
                model_id,
                canonical_json(context),
                rel,
                r["sha256"],
                _time(_require(r, "created", (int, float), where), f"{where}.created"),
            )
        )
    runs = manifest.get("optimization_runs", [])
    if not isinstance(runs, list):
        raise ArchiveError("manifest: optimization_runs must be a list", field="optimization_runs")
    for i, r in enumerate(runs):
        where = f"optimization_runs[{i}]"
        rid = check_id(_require(r, "id", str, where), f"{where}.id")
        run_rows.append(
            (
                rid,
                sid,
                r.get("model_id"),
                canonical_json(_require(r, "config", dict, where)),
                canonical_json(_require(r, "result", dict, where)),
                _time(_require(r, "created", (int, float), where), f"{where}.created"),
            )
        )
    job_rows, recordings = _job_rows(store, manifest, sid, take)
    controller = None
    if CONTROLLER_MEMBER in members:
        try:
            controller = _read(zf, members[CONTROLLER_MEMBER], limits).decode()
        except UnicodeDecodeError:
            raise ArchiveError(f"{CONTROLLER_MEMBER} is not text", field="controller") from None
        if validate_controller is not None:
            try:
                validate_controller(controller, robot)
            except ValueError as exc:
                raise ArchiveError(f"{CONTROLLER_MEMBER}: {exc}", field="controller") from None
    unlisted = set(members) - referenced - {"manifest.json", CONTROLLER_MEMBER}
    if unlisted:
        raise ArchiveError(f"members not in the manifest: {sorted(unlisted)[:5]}")

    base = store.session_dir(sid)
    try:
        for rel, blob in files.items():
            if not rel.startswith("jobs/"):
                write_verified(base / rel, blob)
        for rel, blob in recordings.items():
            write_verified(base / rel, blob)
        if controller is not None:
            write_atomic(base / CONTROLLER_MEMBER, controller.encode())
        now = time.time()
        with store.transaction() as c:
            c.execute(
                "INSERT INTO sessions VALUES (?,?,?,?,?,?,?,?)",
                (
                    sid,
                    name,
                    robot,
                    canonical_json(frames),
                    canonical_json(schema.to_list()),
                    description,
                    _time(s.get("created", now), "session.created"),
                    _time(s.get("updated", now), "session.updated"),
                ),
            )
            c.executemany(
                "INSERT INTO demonstrations (id, session_id, label, context, n_samples, "
                "duration, file, sha256, created, source) VALUES (?,?,?,?,?,?,?,?,?,?)",
                demo_rows,
            )
            c.executemany("INSERT INTO models VALUES (?,?,?,?,?,?,?,?,?)", model_rows)
            c.executemany("INSERT INTO reproductions VALUES (?,?,?,?,?,?,?)", rep_rows)
            c.executemany("INSERT INTO optimization_runs VALUES (?,?,?,?,?,?)", run_rows)
            c.executemany(
                "INSERT INTO jobs (id, session_id, kind, state, progress, message, params, "
                "result, error, created, started, finished) VALUES (?,?,?,?,?,?,?,?,?,?,?,?)",
                job_rows,
            )
    except BaseException:
        shutil.rmtree(base, ignore_errors=True)
        raise
    return store.get_session(sid)


def _optional(d: dict, key: str, types, where: str):
    if d.get(key) is None:
        return None
    return _require(d, key, types, where)


def _job_rows(
    store: SessionStore, manifest: dict, sid: str, take
) -> tuple[list[tuple], dict[str, bytes]]:
    # Rows for the jobs table and the recordings to write (``jobs/<id>.rrd`` under the
    # id the job gets here), every field checked.
    rows, recordings, seen = [], {}, set()
    jobs = manifest.get("jobs", [])
    if not isinstance(jobs, list):
        raise ArchiveError("manifest: jobs must be a list", field="jobs")
    for i, j in enumerate(jobs):
        where = f"jobs[{i}]"
        jid = check_id(_require(j, "id", str, where), f"{where}.id")
        if jid in seen:
            raise ArchiveError(f"{where}: job {jid} listed twice", field=f"{where}.id")
        seen.add(jid)
        state = _require(j, "state", str, where)
        if state not in JOB_FINAL:
            raise ArchiveError(
                f"{where}.state {state!r} is not a final state {JOB_FINAL}", field=f"{where}.state"
            )
        progress = float(_require(j, "progress", (int, float), where))
        if not 0.0 <= progress <= 1.0:
            raise ArchiveError(
                f"{where}.progress {progress} is outside [0, 1]", field=f"{where}.progress"
            )
        times = [_optional(j, k, (int, float), where) for k in ("started", "finished")]
        result = _optional(j, "result", dict, where)
        rec = _optional(j, "recording", dict, where)
        target = jid if _job_id_free(store, jid) else _fresh_job_id(store, seen)
        if rec is not None:
            rel = _require(rec, "file", str, f"{where}.recording")
            if rel != f"jobs/{jid}.rrd":
                raise ArchiveError(
                    f"{where}.recording.file {rel!r} does not match its id",
                    field=f"{where}.recording.file",
                )
            blob = take(rel, f"{where}.recording", _require(rec, "sha256", str, where))
            if not blob.startswith(RRD_MAGIC):
                raise ArchiveError(
                    f"{where}: {rel!r} is not a rerun recording", field=f"{where}.recording"
                )
            recordings[f"jobs/{target}.rrd"] = blob
        rows.append(
            (
                target,
                sid,
                _require(j, "kind", str, where),
                state,
                progress,
                _require(j, "message", str, where),
                canonical_json(_require(j, "params", dict, where)),
                None if result is None else canonical_json(result),
                _optional(j, "error", str, where),
                _time(_require(j, "created", (int, float), where), f"{where}.created"),
                *times,
            )
        )
    return rows, recordings


def _job_id_free(store: SessionStore, jid: str) -> bool:
    try:
        store.get_job(jid)
    except KeyError:
        return True
    return False


def _fresh_job_id(store: SessionStore, taken: set[str]) -> str:
    while True:
        jid = new_id()
        if jid not in taken and _job_id_free(store, jid):
            taken.add(jid)
            return jid


def export_to_file(store: SessionStore, session_id: str, path: Path) -> Path:
    """Write the archive of a session to ``path`` (atomically)."""
    write_atomic(Path(path), export_session(store, session_id))
    return Path(path)
