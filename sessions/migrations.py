"""Schema of the session database and its migrations.

The version lives in SQLite's ``PRAGMA user_version``. ``MIGRATIONS[i]`` takes a
database from version ``i`` to ``i + 1``; :func:`migrate` applies the missing ones,
each in its own transaction, so a database from any older release opens.
"""

from __future__ import annotations

import sqlite3

from .errors import StoreError

_V1 = """
CREATE TABLE sessions (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL,
    robot TEXT NOT NULL,
    task_frames TEXT NOT NULL,       -- JSON list of task-frame names
    context_schema TEXT NOT NULL,    -- JSON list of variables
    description TEXT NOT NULL DEFAULT '',
    created REAL NOT NULL,
    updated REAL NOT NULL
);
CREATE TABLE demonstrations (
    id TEXT NOT NULL,
    session_id TEXT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    label TEXT NOT NULL,
    context TEXT NOT NULL,           -- JSON object, validated against the schema
    n_samples INTEGER NOT NULL,
    duration REAL NOT NULL,
    file TEXT NOT NULL,              -- relative to the session folder
    sha256 TEXT NOT NULL,
    created REAL NOT NULL,
    PRIMARY KEY (session_id, id)
);
CREATE TABLE models (
    id TEXT NOT NULL,
    session_id TEXT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    kind TEXT NOT NULL,
    hyperparameters TEXT NOT NULL,   -- JSON
    metrics TEXT NOT NULL,           -- JSON
    demonstrations TEXT NOT NULL,    -- JSON list of the demonstration ids it was fitted on
    file TEXT NOT NULL,
    sha256 TEXT NOT NULL,
    created REAL NOT NULL,
    PRIMARY KEY (session_id, id)
);
CREATE TABLE reproductions (
    id TEXT NOT NULL,
    session_id TEXT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    model_id TEXT NOT NULL,
    context TEXT NOT NULL,
    file TEXT NOT NULL,              -- JSON file with the predicted trajectory
    sha256 TEXT NOT NULL,
    created REAL NOT NULL,
    PRIMARY KEY (session_id, id)
);
CREATE TABLE optimization_runs (
    id TEXT NOT NULL,
    session_id TEXT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    model_id TEXT,
    config TEXT NOT NULL,
    result TEXT NOT NULL,
    created REAL NOT NULL,
    PRIMARY KEY (session_id, id)
);
CREATE TABLE jobs (
    id TEXT PRIMARY KEY,
    session_id TEXT REFERENCES sessions(id) ON DELETE CASCADE,
    kind TEXT NOT NULL,
    state TEXT NOT NULL,
    progress REAL NOT NULL DEFAULT 0,
    message TEXT NOT NULL DEFAULT '',
    params TEXT NOT NULL,
    result TEXT,
    error TEXT,
    created REAL NOT NULL,
    started REAL,
    finished REAL
);
CREATE INDEX demonstrations_session ON demonstrations(session_id);
CREATE INDEX models_session ON models(session_id);
CREATE INDEX jobs_session ON jobs(session_id);
"""

# v2: where a demonstration came from (recorded in the scene, uploaded, scripted).
_V2 = """
ALTER TABLE demonstrations ADD COLUMN source TEXT NOT NULL DEFAULT 'recorded';
"""

# v3: the demonstration trash. A deleted (or trimmed-away) demonstration keeps its row
# and file; this table marks it, so a delete can be undone until it is purged.
_V3 = """
CREATE TABLE demonstration_trash (
    session_id TEXT NOT NULL,
    id TEXT NOT NULL,
    trashed REAL NOT NULL,
    reason TEXT NOT NULL,            -- 'deleted', 'trimmed' (replaced by a trimmed version)
    replaced_by TEXT,                -- id of the trimmed version, for 'trimmed'
    PRIMARY KEY (session_id, id),
    FOREIGN KEY (session_id, id) REFERENCES demonstrations(session_id, id) ON DELETE CASCADE
);
"""

MIGRATIONS: tuple[str, ...] = (_V1, _V2, _V3)
SCHEMA_VERSION = len(MIGRATIONS)


def version(conn: sqlite3.Connection) -> int:
    """Return the schema version of an open database."""
    return int(conn.execute("PRAGMA user_version").fetchone()[0])


def migrate(conn: sqlite3.Connection, target: int = SCHEMA_VERSION) -> int:
    """Bring the database to ``target``; return the version it had before.

    Raises:
        StoreError: the database is newer than this code.

    """
    current = version(conn)
    if current > SCHEMA_VERSION:
        raise StoreError(
            f"database schema version {current} is newer than supported ({SCHEMA_VERSION})"
        )
    for v in range(current, target):
        conn.execute("BEGIN IMMEDIATE")
        try:
            for statement in MIGRATIONS[v].split(";"):
                if statement.strip():
                    conn.execute(statement)
            conn.execute(f"PRAGMA user_version = {v + 1}")
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
    return current
