"""The bad inputs of issue 16 ("What was found"), each refused with the field named.

Every case asserts the status, that the error names the field, and that nothing stored
changed: the listings and the SHA-256 of every file in the data folder (the SQLite
files aside, whose pages a checkpoint may rewrite; their content is in the listings).
"""

import hashlib
import io
import json
import zipfile

import pytest
from studio_helpers import client_fixture, stored_files

import sessions
from server.security import CLIENT_HEADER
from sessions import DemoArrays

LIMIT = 8 * 2**20
EVIL = "http://evil.example"


client = client_fixture(seed_examples=True, max_upload_bytes=LIMIT)


@pytest.fixture(scope="module")
def sid(client):
    return client.get("/api/sessions").json()[0]["id"]


@pytest.fixture(scope="module")
def archive(client, sid):
    return client.get(f"/api/sessions/{sid}/export").content


def _panda_session(context_schema: list) -> dict:
    """Request arguments of ``POST /api/sessions``: a panda session with this context schema."""
    return {
        "json": {
            "name": "x",
            "robot": "panda",
            "task_frames": ["world", "hand"],
            "context_schema": context_schema,
        }
    }


def _stored(client) -> dict:
    files = stored_files(client)
    sessions = client.get("/api/sessions").json()
    per_session = {
        s["id"]: (
            client.get(f"/api/sessions/{s['id']}/demonstrations").json(),
            client.get(f"/api/sessions/{s['id']}/models").json(),
        )
        for s in sessions
    }
    return {
        "files": files,
        "sessions": sessions,
        "per_session": per_session,
        "jobs": client.get("/api/jobs").json(),
        "tasks": client.get("/api/controller/tasks").json(),
        "targets": client.get("/api/controller").json()["targets"],
    }


def _rezip(archive: bytes, edit) -> bytes:
    """The archive with its manifest edited (and a fresh session id, so no id clashes)."""
    src = zipfile.ZipFile(io.BytesIO(archive))
    manifest = json.loads(src.read("manifest.json"))
    manifest["session"]["id"] = "abcdefabcdef"
    edit(manifest)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "manifest.json":
                data = json.dumps(manifest).encode()  # NaN written as NaN on purpose
            dst.writestr(info, data)
    return out.getvalue()


def _rezip_demo(archive: bytes, edit) -> bytes:
    """The archive with its first demonstration's arrays replaced by ``edit(arrays)``."""
    src = zipfile.ZipFile(io.BytesIO(archive))
    manifest = json.loads(src.read("manifest.json"))
    manifest["session"]["id"] = "abcdefabcdef"
    row = manifest["demonstrations"][0]
    bad = edit(sessions.read_parquet(src.read(row["file"]))).to_parquet_bytes()
    row["sha256"] = hashlib.sha256(bad).hexdigest()
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "manifest.json":
                data = json.dumps(manifest).encode()
            elif info.filename == row["file"]:
                data = bad
            dst.writestr(info, data)
    return out.getvalue()


def _arrays(a: DemoArrays, **changes) -> DemoArrays:
    fields = {k: getattr(a, k) for k in ("t", "q", "qd", "pairs", "poses", "twists")}
    return DemoArrays(**{**fields, **changes})


def _bare(archive: bytes, edit) -> bytes:
    """The session alone (no demonstrations, models or jobs), its manifest edited."""
    manifest = json.loads(zipfile.ZipFile(io.BytesIO(archive)).read("manifest.json"))
    manifest["session"]["id"] = "abcdefabcdef"
    for key in ("demonstrations", "models", "reproductions", "optimization_runs", "jobs"):
        manifest[key] = []
    edit(manifest)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        dst.writestr("manifest.json", json.dumps(manifest))
    return out.getvalue()


def _ghost_pair(a: DemoArrays) -> DemoArrays:
    return _arrays(a, pairs=((a.pairs[0][0], "ghost_frame"), *a.pairs[1:]))


def _ghost_frame(m):
    m["session"]["task_frames"][-1] = "ghost_frame"


def _set(path, value):
    def edit(m):
        target = m
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return edit


def _import(blob):
    return {"files": {"file": ("s.wbcs", io.BytesIO(blob), "application/zip")}}


def _json(body):
    # allow_nan: the cases send NaN and Infinity as JSON clients do
    return {"content": json.dumps(body), "headers": {"content-type": "application/json"}}


def _chunks():
    for _ in range(160):  # 10 MiB, over LIMIT, without Content-Length
        yield b"x" * 65536


CASES = {
    # 1. the freeze
    "weights 1e12": (
        "PATCH",
        "/api/controller/tasks/left_hand~right_hand",
        lambda a: {"json": {"weights": [1e12] * 6}},
        422,
        "weights",
    ),
    # 3. cross-site requests and DNS rebinding
    "cross-origin import": (
        "POST",
        "/api/sessions/import",
        lambda a: {**_import(a), "headers": {"Origin": EVIL}},
        403,
        "origin",
    ),
    "cross-origin reset": (
        "POST",
        "/api/controller/reset",
        lambda a: {"headers": {"Origin": EVIL}},
        403,
        "origin",
    ),
    "no client header": (
        "POST",
        "/api/controller/reset",
        lambda a: {"headers": {CLIENT_HEADER: None}},
        403,
        CLIENT_HEADER,
    ),
    "rebinding Host": (
        "GET",
        "/api/sessions/{sid}/export",
        lambda a: {"headers": {"Host": "rebind.attacker.example"}},
        421,
        "host",
    ),
    # 4. where jobs connect
    "ray_address": (
        "POST",
        "/api/jobs",
        lambda a: {
            "json": {
                "kind": "experiment",
                "params": {"name": "avoidance", "ray_address": "ray://x:1"},
            }
        },
        422,
        "params.ray_address",
    ),
    # 7. limits
    "chunked body": (
        "POST",
        "/api/sessions/import",
        lambda a: {
            "content": _chunks(),
            "headers": {"content-type": "multipart/form-data; boundary=b"},
        },
        413,
        "body",
    ),
    # 8. what gave 500s
    "400-digit integer": (
        "POST",
        "/api/sessions/{sid}/demonstrations/{did}",
        None,
        422,
        "context.width",
    ),
    "manifest created abc": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _set(["session", "created"], "abc"))),
        422,
        "session.created",
    ),
    "manifest created null": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _set(["session", "created"], None))),
        422,
        "session.created",
    ),
    "manifest created NaN": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _set(["session", "created"], float("nan")))),
        422,
        "session.created",
    ),
    "optimization_runs not a list": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _set(["optimization_runs"], 5))),
        422,
        "optimization_runs",
    ),
    "jobs not a list": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _set(["jobs"], {"a": 1}))),
        422,
        "jobs",
    ),
    # 9. import and API through the same checks
    "import empty name": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _set(["session", "name"], ""))),
        422,
        "session.name",
    ),
    "import 100000-char name": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _set(["session", "name"], "n" * 100000))),
        422,
        "session.name",
    ),
    "import 10000-char label": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _set(["demonstrations", 0, "label"], "l" * 10000))),
        422,
        "demonstrations[0].label",
    ),
    "import NaN demo created": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _set(["demonstrations", 0, "created"], float("inf")))),
        422,
        "demonstrations[0].created",
    ),
    "import frame the robot lacks": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip(a, _ghost_frame)),
        422,
        "session.task_frames",
    ),
    "import bare session, frame the robot lacks": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_bare(a, _ghost_frame)),
        422,
        "session.task_frames",
    ),
    "import demo q of 3 columns": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip_demo(a, lambda d: _arrays(d, q=d.q[:, :3]))),
        422,
        "demonstrations[0].q",
    ),
    "import demo qd of 3 columns": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip_demo(a, lambda d: _arrays(d, qd=d.qd[:, :3]))),
        422,
        "demonstrations[0].qd",
    ),
    "import demo pair on a frame the robot lacks": (
        "POST",
        "/api/sessions/import",
        lambda a: _import(_rezip_demo(a, _ghost_pair)),
        422,
        "demonstrations[0].pairs",
    ),
    "NUL in a name": (
        "POST",
        "/api/sessions",
        lambda a: {"json": {"name": "a\x00b", "robot": "panda", "task_frames": ["world", "hand"]}},
        422,
        "name",
    ),
    "RTL override in a name": (
        "POST",
        "/api/sessions",
        lambda a: {
            "json": {"name": "abc\u202egpj.exe", "robot": "panda", "task_frames": ["world", "hand"]}
        },
        422,
        "name",
    ),
    "huge unit": (
        "POST",
        "/api/sessions",
        lambda a: _panda_session(
            [{"name": "w", "kind": "real", "low": 0, "high": 1, "unit": "m" * 100000}]
        ),
        422,
        "context_schema.w.unit",
    ),
    "20000 categories": (
        "POST",
        "/api/sessions",
        lambda a: _panda_session(
            [{"name": "c", "kind": "categorical", "categories": [f"c{i}" for i in range(20000)]}]
        ),
        422,
        "context_schema.c.categories",
    ),
    "target at 1e308": (
        "PUT",
        "/api/controller/targets/left_hand",
        lambda a: _json({"position": [1e308, 0.0, 0.5]}),
        422,
        "position",
    ),
    "quaternion of 1e308s": (
        "PUT",
        "/api/controller/targets/left_hand",
        lambda a: _json({"position": [0.5, 0.0, 0.5], "wxyz": [1e308] * 4}),
        422,
        "wxyz",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_refused_naming_the_field_and_changes_nothing(client, sid, archive, case):
    method, path, kwargs, status, field = CASES[case]
    demo = client.get(f"/api/sessions/{sid}/demonstrations").json()[0]
    path = path.format(sid=sid, did=demo["id"])
    if kwargs is None:  # the 400-digit integer: relabel a demonstration's context
        method, path = "PATCH", f"/api/sessions/{sid}/demonstrations/{demo['id']}"
        body = '{"context": {"width": ' + "9" * 400 + ', "direction": "cw", "arms": "both"}}'
        kwargs = {"content": body, "headers": {"content-type": "application/json"}}
    else:
        kwargs = kwargs(archive)
    headers = kwargs.pop("headers", {})
    before = _stored(client)
    saved = dict(client.headers)
    for k, v in headers.items():
        if v is None:
            client.headers.pop(k, None)
        else:
            client.headers[k] = v
    try:
        r = client.request(method, path, **kwargs)
    finally:
        client.headers.clear()
        client.headers.update(saved)
    assert r.status_code == status, r.text
    named = r.json()["field"] or ""
    assert named == field or named.startswith(field + "."), r.json()
    assert _stored(client) == before
