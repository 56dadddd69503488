import io
import json
import zipfile

import numpy as np
import pytest
from session_helpers import make_arrays

from sessions import (
    ArchiveError,
    Conflict,
    Limits,
    SessionStore,
    TooLarge,
    export_session,
    import_session,
)


@pytest.fixture(scope="module")
def rrd_bytes(tmp_path_factory):
    """A real rerun recording (what a job writes), a few scalars long."""
    import rerun as rr

    path = tmp_path_factory.mktemp("rrd") / "job.rrd"
    rec = rr.RecordingStream("wbc-studio", recording_id="archive-test")
    rec.set_sinks(rr.FileSink(str(path)))
    for k in range(20):
        rec.set_time("step", sequence=k)
        rec.log("cv/score", rr.Scalars(np.sin(0.3 * k)))
    rec.flush()
    del rec
    return path.read_bytes()


def _fill_jobs(store, session, rrd):
    """A succeeded job with its recording, a failed one without, one still running."""
    done = store.create_job("fit", {"grid": {"n_components": [3, 5]}}, session.id)
    store.update_job(done.id, state="running")
    store.update_job(
        done.id,
        state="succeeded",
        progress=1.0,
        message="fitted",
        result={"model_id": "abcabcabcabc", "score": 0.25},
    )
    path = store.job_recording_path(store.get_job(done.id))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(rrd)
    failed = store.create_job("optimize", {"generations": 3}, session.id)
    store.update_job(failed.id, state="failed", error="ValueError: bad things")
    running = store.create_job("fit", {}, session.id)
    store.update_job(running.id, state="running", progress=0.5)
    return done, failed, running


def _fill(store, session):
    demos = []
    for i, (w, d) in enumerate([(0.3, "clockwise"), (0.5, "anticlockwise")]):
        demos.append(
            store.add_demonstration(
                session.id, make_arrays(seed=i), {"width": w, "direction": d}, f"d{i}"
            )
        )
    buf = io.BytesIO()
    np.savez(buf, means=np.arange(6.0).reshape(2, 3))
    model = store.add_model(
        session.id,
        "GMRPolicy",
        buf.getvalue(),
        hyperparameters={"k": 5},
        demonstrations=[d.id for d in demos],
    )
    store.add_reproduction(
        session.id, model.id, {"width": 0.4, "direction": "clockwise"}, {"x": [[1.0, 2.0]]}
    )
    store.add_optimization_run(session.id, {"algo": "cma"}, {"best": 0.1}, model.id)
    return demos, model


def _snapshot(store, sid):
    """Everything that defines a session, read back through the store."""
    return {
        "session": store.get_session(sid).to_dict(),
        "demos": [d.to_dict() for d in store.list_demonstrations(sid)],
        "arrays": [
            store.load_demonstration(sid, d.id).to_json() for d in store.list_demonstrations(sid)
        ],
        "models": [(m.to_dict(), store.model_bytes(sid, m.id)) for m in store.list_models(sid)],
        "reps": [
            (r.to_dict(), store.reproduction_result(sid, r.id))
            for r in store.list_reproductions(sid)
        ],
        "runs": [r.to_dict() for r in store.list_optimization_runs(sid)],
        "jobs": [
            (j.to_dict(), _recording(store, j))
            for j in store.list_jobs(sid)
            if j.state in ("succeeded", "failed", "cancelled")
        ],
    }


def _recording(store, job):
    path = store.job_recording_path(job)
    return path.read_bytes() if path.exists() else None


def test_export_delete_import_is_identical(store, session, rrd_bytes):
    _fill(store, session)
    done, failed, running = _fill_jobs(store, session, rrd_bytes)
    before = _snapshot(store, session.id)
    assert [j[0]["id"] for j in before["jobs"]] == [failed.id, done.id]  # newest first
    assert before["jobs"][1][1] == rrd_bytes and before["jobs"][0][1] is None
    archive = export_session(store, session.id)
    store.delete_session(session.id)
    assert store.list_sessions() == [] and store.list_jobs(session.id) == []
    imported = import_session(store, archive, known_robots=lambda r: r == "dual_panda")
    assert imported.id == session.id
    assert _snapshot(store, session.id) == before
    # the running job belonged to the exporting server's process: not in the archive
    assert running.id not in {j.id for j in store.list_jobs(session.id)}
    with pytest.raises(Conflict):
        import_session(store, archive)
    copy = import_session(store, archive, session_id="abcdefabcdef")
    assert len(store.list_demonstrations(copy.id)) == 2
    # the copy's jobs get fresh ids (job ids are global), with the same rows and bytes
    jobs = store.list_jobs(copy.id)
    assert {j.id for j in jobs}.isdisjoint({done.id, failed.id}) and len(jobs) == 2
    strip = [
        {k: v for k, v in j[0].items() if k not in ("id", "session_id")} for j in before["jobs"]
    ]
    assert [
        {k: v for k, v in j.to_dict().items() if k not in ("id", "session_id")} for j in jobs
    ] == strip
    assert [_recording(store, j) for j in jobs] == [None, rrd_bytes]


def _tampered(archive: bytes, edit) -> bytes:
    src = zipfile.ZipFile(io.BytesIO(archive))
    files = {i.filename: src.read(i) for i in src.infolist()}
    manifest = json.loads(files["manifest.json"])
    extra = edit(manifest, files) or {}
    files["manifest.json"] = json.dumps(manifest).encode()
    files.update(extra)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        for name, blob in files.items():
            zf.writestr(name, blob)
    return out.getvalue()


def _names(store):
    return sorted(
        str(p.relative_to(store.data_dir))
        for p in store.data_dir.rglob("*")
        if p.is_file() and not p.name.startswith("studio.sqlite")
    )


def test_import_rejects_bad_archives_and_writes_nothing(store, session, rrd_bytes):
    demos, model = _fill(store, session)
    _fill_jobs(store, session, rrd_bytes)
    archive = export_session(store, session.id)
    store.delete_session(session.id)
    files_before = _names(store)

    def flip_demo(m, f):
        name = m["demonstrations"][0]["file"]
        blob = bytearray(f[name])
        blob[len(blob) // 2] ^= 0xFF
        return {name: bytes(blob)}

    def break_model(m, f):
        import hashlib

        bad = b"\x93NUMPY pickled?"
        m["models"][0]["sha256"] = hashlib.sha256(bad).hexdigest()
        return {m["models"][0]["file"]: bad}

    def flip_recording(m, f):
        name = _rrd_member(m)
        blob = bytearray(f[name])
        blob[-1] ^= 0xFF
        return {name: bytes(blob)}

    def not_a_recording(m, f):
        import hashlib

        bad = b"PAR1 not rerun"
        job = next(j for j in m["jobs"] if j["recording"])
        job["recording"]["sha256"] = hashlib.sha256(bad).hexdigest()
        return {job["recording"]["file"]: bad}

    cases = {
        "traversal": lambda m, f: {"../evil.txt": b"x"},
        "absolute": lambda m, f: {"/etc/evil": b"x"},
        "unlisted": lambda m, f: {"demos/ffffffffffff.parquet": b"x"},
        "sha": flip_demo,
        "schema": lambda m, f: m.update(schema_version=99),
        "format": lambda m, f: m.update(format="zip"),
        "context": lambda m, f: m["demonstrations"][1]["context"].update(width=7.0),
        "id": lambda m, f: m["demonstrations"][0].update(id="../../x"),
        "model": break_model,
        "robot": lambda m, f: m["session"].update(robot="r2d2"),
        "job_state": lambda m, f: m["jobs"][0].update(state="running"),
        "job_progress": lambda m, f: m["jobs"][0].update(progress=1.5),
        "job_id": lambda m, f: m["jobs"][1].update(id=m["jobs"][0]["id"]),
        "rrd_sha": flip_recording,
        "rrd_magic": not_a_recording,
        "rrd_missing": lambda m, f: f.pop(_rrd_member(m)) and None,
    }
    for case, edit in cases.items():
        with pytest.raises(ArchiveError) as info:
            import_session(store, _tampered(archive, edit), known_robots=lambda r: r != "r2d2")
        assert info.value.reason, case
        assert store.list_sessions() == [], case
        assert _names(store) == files_before, case
    with pytest.raises(ArchiveError, match="not a zip"):
        import_session(store, b"hello")
    with pytest.raises(ArchiveError, match="not a zip"):
        import_session(store, archive[: len(archive) // 2])
    with pytest.raises(TooLarge):
        import_session(store, archive, limits=Limits(archive=1000))
    with pytest.raises(TooLarge):
        import_session(store, archive, limits=Limits(member=100))
    assert store.list_sessions() == []


def _rrd_member(manifest):
    return next(j["recording"]["file"] for j in manifest["jobs"] if j["recording"])


def test_zip_bomb_ratio_rejected(tmp_path):
    with SessionStore(tmp_path / "s") as store:
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("manifest.json", b" " * 10_000_000)
        with pytest.raises(TooLarge, match="compresses"):
            import_session(store, out.getvalue())
