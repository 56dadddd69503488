"""Issue 16: job recordings reach the rerun viewer only through the studio's checks."""

import asyncio
import threading
import time

import pytest
import rerun as rr
from studio_helpers import TEST_KINDS, guarded_fixture, studio_client

from server import jobs
from server.rerun_proxy import follow_file, recording_path, viewer_url


def _write_recording(path, n: int, recording_id: str = "rec") -> bytes:
    rec = rr.RecordingStream("wbc-studio", recording_id=recording_id)
    rec.set_sinks(rr.FileSink(str(path)))
    for k in range(n):
        rec.set_time("step", sequence=k)
        rec.log("score", rr.Scalars(float(k)))
    rec.flush()
    rec.disconnect()  # writes the file's end, as a job's context does
    return path.read_bytes()


def _finished_job(store, n: int = 20) -> tuple[str, bytes]:
    job = store.create_job("fit", {})
    path = store.job_recording_path(job)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = _write_recording(path, n, job.id)
    store.update_job(job.id, state="succeeded")
    return job.id, data


def test_follow_file_sends_what_is_appended_until_the_writer_stops(tmp_path):
    path = tmp_path / "grow.bin"
    pieces = [bytes([k]) * (1000 + k) for k in range(4)]
    done = threading.Event()
    written: list[float] = []

    def writer():
        time.sleep(0.3)  # the file appears after the follower started
        with path.open("ab") as f:
            for piece in pieces:
                f.write(piece)
                f.flush()
                written.append(time.monotonic())
                time.sleep(0.4)
        done.set()

    async def read():
        got, arrived = [], []
        async for chunk in follow_file(path, lambda: not done.is_set()):
            got.append(chunk)
            arrived.append(time.monotonic())
        return got, arrived

    t = threading.Thread(target=writer)
    t.start()
    got, arrived = asyncio.run(read())
    t.join()
    assert b"".join(got) == b"".join(pieces)
    # the first piece was sent while the writer was still writing the others
    assert arrived[0] < written[-1]
    assert len(got) >= 2


def test_follow_file_ends_at_once_for_a_finished_writer_without_a_file(tmp_path):
    async def read():
        return [c async for c in follow_file(tmp_path / "none.rrd", lambda: False)]

    assert asyncio.run(read()) == []


guarded = guarded_fixture()


def test_a_recording_needs_the_token_on_a_non_loopback_bind(guarded):
    client, token = guarded
    jid, data = _finished_job(client.app.state.studio.store)
    url = recording_path(jid)
    r = client.get(url)
    assert r.status_code == 401 and r.json()["field"] == "token"
    assert client.get(url, headers={"Authorization": "Bearer wrong"}).status_code == 401
    ok = client.get(url, headers={"Authorization": f"Bearer {token}"})
    assert ok.status_code == 200 and ok.content == data and data.startswith(b"RRF")
    # a page on another origin gets nothing, token or not
    foreign = {"Authorization": f"Bearer {token}", "Origin": "http://evil.example"}
    r = client.get(url, headers=foreign)
    assert r.status_code == 403 and r.json()["field"] == "origin"


@pytest.fixture(scope="module")
def loopback(tmp_path_factory):
    data_dir = tmp_path_factory.mktemp("l")
    with studio_client(data_dir, TEST_KINDS, seed_examples=False) as c:
        yield c


def test_a_foreign_origin_gets_no_recording_on_loopback(loopback):
    jid, data = _finished_job(loopback.app.state.studio.store)
    assert loopback.get(recording_path(jid)).content == data
    r = loopback.get(recording_path(jid), headers={"Origin": "http://evil.example"})
    assert r.status_code == 403 and r.json()["field"] == "origin"
    r = loopback.get(recording_path(jid), headers={"Host": "evil.example"})
    assert r.status_code == 421


def test_a_running_job_is_followed_until_it_ends(loopback):
    store = loopback.app.state.studio.store
    job = store.create_job("fit", {})
    store.update_job(job.id, state="running")
    path = store.job_recording_path(job)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("wbc-studio", recording_id=job.id)
    rec.set_sinks(rr.FileSink(str(path)))

    def job_body():
        for k in range(30):
            rec.set_time("step", sequence=k)
            rec.log("score", rr.Scalars(float(k)))
            time.sleep(0.05)
        rec.flush()
        rec.disconnect()
        store.update_job(job.id, state="succeeded")

    t = threading.Thread(target=job_body)
    t.start()
    r = loopback.get(recording_path(job.id))
    t.join()
    assert r.status_code == 200 and r.content == path.read_bytes() and len(r.content) > 0


def test_unknown_and_finished_jobs_without_a_recording_are_404(loopback):
    store = loopback.app.state.studio.store
    assert loopback.get(recording_path("nosuchjob")).status_code == 404
    job = store.create_job("fit", {})
    store.update_job(job.id, state="failed")
    r = loopback.get(recording_path(job.id))
    assert r.status_code == 404 and job.id in r.json()["detail"]


def test_the_viewer_url_lists_the_newest_recordings(loopback):
    from server.rerun_proxy import MAX_VIEWER_RECORDINGS, viewer_recordings

    studio = loopback.app.state.studio
    ids = [_finished_job(studio.store, 3)[0] for _ in range(MAX_VIEWER_RECORDINGS + 2)]
    listed = viewer_recordings(studio)
    assert set(listed) <= set(ids) | {j.id for j in studio.store.list_jobs()}
    assert len(listed) == MAX_VIEWER_RECORDINGS and set(ids[-MAX_VIEWER_RECORDINGS:]) <= set(listed)

    class _Req:
        class url:  # noqa: N801 - what viewer_url reads from a request
            scheme, netloc = "http", "127.0.0.1:18123"

    url = viewer_url(_Req, ids[:2])
    assert url.count("url=http%3A%2F%2F127.0.0.1%3A18123%2Fapi%2Fjobs%2F") == 2


def test_a_job_process_recording_is_streamed_to_its_end(loopback):
    job = loopback.post("/api/jobs", json={"kind": "logs", "params": {"n": 40}}).json()
    with loopback.stream("GET", recording_path(job["id"]), timeout=120) as r:
        assert r.status_code == 200
        got = b"".join(r.iter_bytes())
    assert loopback.get(f"/api/jobs/{job['id']}").json()["state"] == "succeeded"
    stored = loopback.get(f"/api/jobs/{job['id']}/recording").content
    assert got == stored and got.startswith(b"RRF") and len(got) > 100


def test_a_job_samples_its_progress_into_its_recording(tmp_path, monkeypatch):
    import queue

    monkeypatch.setattr(jobs, "PROGRESS_SAMPLE_S", 0.05)
    path = tmp_path / "job.rrd"
    ctx = jobs.JobContext("ab12", queue.Queue(), threading.Event(), path, tmp_path, "fit")
    ctx.rerun()
    ctx.progress(0.25, "a quarter")
    time.sleep(1.0)
    ctx.close()
    size = path.stat().st_size
    time.sleep(0.3)
    # the samples are in the file, and they stop with the job
    assert b"job/progress" in path.read_bytes() and path.stat().st_size == size
