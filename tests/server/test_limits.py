"""Declared sizes are checked before anything is allocated; every refusal names the field.

Covers issue 16's "Limits for every body and file" and "Integrity": Parquet footers whose
declared sizes exceed the file or the robot, archive members over their kind's limit, and
uploads whose bytes are not the ones sent or not the ones written.
"""

import hashlib
import io
import json
import zipfile

import numpy as np
import pyarrow.parquet as pq
import pytest
from studio_helpers import client_fixture, stored_files

import sessions
from sessions import DemoArrays, InvalidInput, TooLarge
from sessions.demofile import META_KEY, DemoLayout, check_layout

client = client_fixture(seed_examples=True)


@pytest.fixture(scope="module")
def sid(client):
    return client.get("/api/sessions").json()[0]["id"]


@pytest.fixture(scope="module")
def demo(client, sid):
    """A stored demonstration of the session: its arrays."""
    did = client.get(f"/api/sessions/{sid}/demonstrations").json()[0]["id"]
    raw = client.get(f"/api/sessions/{sid}/demonstrations/{did}?format=parquet").content
    return sessions.read_parquet(raw)


def _stored(client) -> dict:
    files = stored_files(client)
    listings = {
        s["id"]: client.get(f"/api/sessions/{s['id']}/demonstrations").json()
        for s in client.get("/api/sessions").json()
    }
    return {"files": files, "listings": listings}


def _with_meta(arrays: DemoArrays, **meta) -> bytes:
    table = arrays.to_table()
    old = json.loads(table.schema.metadata[META_KEY])
    table = table.replace_schema_metadata({META_KEY: json.dumps({**old, **meta}).encode()})
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


def _fewer_q(arrays: DemoArrays, n: int) -> DemoArrays:
    return DemoArrays(
        t=arrays.t,
        q=arrays.q[:, :n],
        qd=arrays.qd,
        pairs=arrays.pairs,
        poses=arrays.poses,
        twists=arrays.twists,
    )


def _post_parquet(client, sid, data: bytes, **form):
    return client.post(
        f"/api/sessions/{sid}/demonstrations/parquet",
        files={"file": ("d.parquet", data)},
        data={"context": json.dumps(form.pop("context", {})), **form},
    )


def _context(client, sid) -> dict:
    did = client.get(f"/api/sessions/{sid}/demonstrations").json()[0]
    return did["context"]


def test_declared_nq_beyond_the_file_is_refused_before_decoding(client, sid, demo):
    data = _with_meta(demo, nq=3_000_000)
    assert len(data) < 10 * 2**20
    with pytest.raises(InvalidInput) as exc:
        sessions.read_parquet(data)
    assert exc.value.field == "q" and "3000000" in exc.value.reason
    before = _stored(client)
    r = _post_parquet(client, sid, data, context=_context(client, sid))
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "q"
    assert _stored(client) == before


def test_parquet_with_the_wrong_number_of_q_columns_for_the_robot_is_refused(client, sid, demo):
    data = _fewer_q(demo, 3).to_parquet_bytes()
    before = _stored(client)
    r = _post_parquet(client, sid, data, context=_context(client, sid))
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["field"] == "q"
    assert f"nq = {demo.q.shape[1]}" in body["detail"]
    assert _stored(client) == before


def test_json_demonstration_with_the_wrong_number_of_q_columns_is_refused(client, sid, demo):
    before = _stored(client)
    body = {"arrays": _fewer_q(demo, 3).to_json(), "context": _context(client, sid), "label": ""}
    r = client.post(f"/api/sessions/{sid}/demonstrations", json=body)
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "q"
    assert _stored(client) == before


def test_archive_demonstration_with_the_wrong_q_for_the_robot_is_refused(client, sid, demo):
    archive = client.get(f"/api/sessions/{sid}/export").content
    src = zipfile.ZipFile(io.BytesIO(archive))
    manifest = json.loads(src.read("manifest.json"))
    manifest["session"]["id"] = "abcdefabcdef"
    row = manifest["demonstrations"][0]
    bad = _fewer_q(demo, 3).to_parquet_bytes()
    row["sha256"] = hashlib.sha256(bad).hexdigest()
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            if info.filename == "manifest.json":
                dst.writestr("manifest.json", json.dumps(manifest))
            elif info.filename == row["file"]:
                dst.writestr(info.filename, bad)
            else:
                dst.writestr(info.filename, src.read(info))
    before = _stored(client)
    r = client.post("/api/sessions/import", files={"file": ("a.wbcs", out.getvalue())})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "demonstrations[0].q"
    assert f"(demonstration {row['id']}): q has 3 columns" in r.json()["detail"]
    assert _stored(client) == before


@pytest.mark.parametrize(
    ("n_rows", "n_columns", "file_size"),
    [
        (sessions.demofile.MAX_SAMPLES + 1, 10, 2**30),  # too many samples
        (1_000_000, 100, 2**30),  # too many decoded bytes
        (100_000, 50, 4_000),  # far more values than a 4 KB file holds
    ],
)
def test_declared_rows_beyond_the_limits_or_the_file_are_refused(n_rows, n_columns, file_size):
    layout = DemoLayout(nq=n_columns - 1, nv=0, pairs=(), n_rows=n_rows, n_columns=n_columns)
    with pytest.raises(TooLarge) as exc:
        check_layout(layout, file_size)
    assert exc.value.field == "file"


def test_a_real_recording_passes_the_footer_checks(demo):
    data = demo.to_parquet_bytes()
    back = sessions.read_parquet(data, demo.q.shape[1], demo.qd.shape[1])
    assert back.equals(demo)
    # the real file's ratio of decoded values to file bytes is far under the limit
    ratio = 8 * demo.n_samples * (1 + demo.q.shape[1] + demo.qd.shape[1]) / len(data)
    assert ratio < sessions.demofile.MAX_DECODE_RATIO / 10
    assert np.isfinite(ratio)


def _archive_with(archive: bytes, member: str, blob: bytes, declared: int | None = None) -> bytes:
    """The archive (fresh session id) with one member replaced; its declared size forged."""
    src = zipfile.ZipFile(io.BytesIO(archive))
    manifest = json.loads(src.read("manifest.json"))
    manifest["session"]["id"] = "abcdefabcdef"
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            if info.filename == "manifest.json":
                dst.writestr("manifest.json", json.dumps(manifest))
            elif info.filename == member:
                dst.writestr(member, blob, compress_type=zipfile.ZIP_STORED)
                if declared is not None:
                    # the central directory, which readers trust, gets the forged size
                    dst.getinfo(member).file_size = declared
            else:
                dst.writestr(info.filename, src.read(info))
    return out.getvalue()


def test_a_member_declaring_200_mb_at_ratio_146_is_refused_before_it_is_read(client, sid):
    archive = client.get(f"/api/sessions/{sid}/export").content
    member = json.loads(zipfile.ZipFile(io.BytesIO(archive)).read("manifest.json"))[
        "demonstrations"
    ][0]["file"]
    declared = 200 * 2**20
    blob = np.random.default_rng(0).bytes(declared // 146)
    data = _archive_with(archive, member, blob, declared)
    info = zipfile.ZipFile(io.BytesIO(data)).getinfo(member)
    assert info.file_size / info.compress_size == pytest.approx(146, rel=0.01)
    before = _stored(client)
    r = client.post("/api/sessions/import", files={"file": ("a.wbcs", data)})
    assert r.status_code == 413, r.text
    assert r.json()["field"] == "archive.members"
    assert member in r.json()["detail"] and "declares" in r.json()["detail"]
    assert _stored(client) == before


def test_per_member_limits_follow_the_member_kind():
    limits = sessions.Limits()
    assert limits.for_member("manifest.json")[0] == limits.manifest
    assert limits.for_member("controller.yaml")[0] == limits.text
    assert limits.for_member("reproductions/0123456789ab.json")[0] == limits.text
    assert limits.for_member("demos/0123456789ab.parquet") == (
        limits.parquet,
        limits.parquet_ratio,
    )
    assert limits.for_member("models/0123456789ab.npz")[0] == limits.model
    assert limits.for_member("jobs/0123456789ab.rrd")[0] == limits.recording
    # each kind's limit is under the whole-member ceiling and 200 MB
    for name in ("manifest.json", "demos/a.parquet", "models/a.npz", "jobs/a.rrd", "x.json"):
        assert limits.for_member(name)[0] <= min(limits.member, 200 * 2**20)


def test_reading_a_member_counts_bytes_and_stops_at_its_limit():
    from sessions.archive import _read

    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("reproductions/0123456789ab.json", b" " * 5000)
    zf = zipfile.ZipFile(io.BytesIO(out.getvalue()))
    info = zf.getinfo("reproductions/0123456789ab.json")
    with pytest.raises(TooLarge) as exc:
        _read(zf, info, sessions.Limits(text=1000))
    assert exc.value.field == "archive.members" and "1000" in exc.value.reason
    assert _read(zf, info, sessions.Limits(text=5000)) == b" " * 5000


def test_an_upload_damaged_on_the_way_fails_its_sha256_before_it_is_stored(client, sid, demo):
    data = demo.to_parquet_bytes()
    sent = hashlib.sha256(data).hexdigest()
    damaged = bytearray(data)
    middle = len(damaged) // 2
    damaged[middle : middle + 64] = bytes(b ^ 0xFF for b in damaged[middle : middle + 64])
    before = _stored(client)
    r = _post_parquet(client, sid, bytes(damaged), context=_context(client, sid), sha256=sent)
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "sha256"
    assert hashlib.sha256(bytes(damaged)).hexdigest() in r.json()["detail"]
    assert _stored(client) == before
    # the same file, undamaged, is stored and reads back equal
    r = _post_parquet(client, sid, data, context=_context(client, sid), sha256=sent.upper())
    assert r.status_code == 201, r.text
    did = r.json()["id"]
    back = client.get(f"/api/sessions/{sid}/demonstrations/{did}?format=parquet").content
    assert sessions.read_parquet(back).equals(demo)
    assert client.delete(f"/api/sessions/{sid}/demonstrations/{did}").status_code == 204


def test_a_file_that_is_not_the_bytes_written_is_refused_and_leaves_no_row(
    tmp_path, monkeypatch, demo
):
    import sessions.store as store_module
    from sessions import Corrupt, SessionStore

    store = SessionStore(tmp_path)
    s = store.create_session("bad_disk", "any_robot", ["base", "hand"], [])
    arrays = DemoArrays(
        t=demo.t,
        q=demo.q,
        qd=demo.qd,
        pairs=s.pairs,
        poses=np.zeros((demo.n_samples, 1, 6)),
        twists=np.zeros((demo.n_samples, 1, 6)),
    )
    real = store_module.write_atomic

    def flips_a_byte(path, data):
        bad = bytearray(data)
        bad[len(bad) // 2] ^= 0x01
        return real(path, bytes(bad))

    monkeypatch.setattr(store_module, "write_atomic", flips_a_byte)
    with pytest.raises(Corrupt, match="differ from the bytes written"):
        store.add_demonstration(s.id, arrays, {})
    assert store.list_demonstrations(s.id) == []
    assert list((store.session_dir(s.id) / "demos").glob("*")) == []
    monkeypatch.setattr(store_module, "write_atomic", real)
    info = store.add_demonstration(s.id, arrays, {})
    assert store.load_demonstration(s.id, info.id).equals(arrays)
    store.close()
