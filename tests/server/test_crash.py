"""``kill -9`` of a real server: what was being recorded or computed is not lost or orphaned."""

import json
import os
import signal
import sqlite3
import threading
import time
from contextlib import contextmanager

import httpx
import pytest
from serve_process import client, start_server

from server.rerun_hub import free_port


def _stop(proc) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(30)


@contextmanager
def _killed_on_exit(data_dir, port: int):
    """A client of the studio served from ``data_dir`` in its own process.

    On exit the server process alone (not its group) gets SIGKILL: its jobs must
    follow by themselves.
    """
    proc = start_server(data_dir, port)
    try:
        yield client(port)
    finally:
        proc.kill()
        proc.wait(30)


@pytest.mark.timeout(900)
def test_kill_9_during_a_recording_recovers_the_partial_demonstration(tmp_path):
    port = free_port()
    with _killed_on_exit(tmp_path, port) as api:
        sid = api.get("/api/studio").json()["active_session"]["id"]
        n_demos = len(api.get(f"/api/sessions/{sid}/demonstrations").json())
        context = {"width": 0.4, "direction": "cw", "arms": "both"}
        r = api.post(
            "/api/recording/start", json={"session_id": sid, "context": context, "label": "cut"}
        )
        assert r.status_code == 200, r.text
        time.sleep(2.5)
        sampled = api.get("/api/recording").json()["n_samples"]
        assert sampled > 20
        time.sleep(0.6)  # more than two flush periods: those samples are on disk now
    proc = start_server(tmp_path, port)
    try:
        api = client(port)
        assert api.get("/api/recording").json()["recording"] is False
        lost = api.get("/api/recording/interrupted").json()
        assert len(lost) == 1, lost
        cut = lost[0]
        assert cut["session_id"] == sid and cut["label"] == "cut" and cut["context"] == context
        # at least what was sampled two flush periods before the kill
        assert cut["n_samples"] >= sampled
        # consecutive samples, 5 cycles of 4 ms apart on the simulation clock
        assert cut["duration"] == pytest.approx(0.02 * (cut["n_samples"] - 1), rel=1e-6)
        demo = api.post(f"/api/recording/interrupted/{cut['id']}/keep", json={}).json()
        assert demo["source"] == "interrupted" and demo["n_samples"] == cut["n_samples"]
        assert demo["context"] == context and demo["label"] == "cut"
        assert len(api.get(f"/api/sessions/{sid}/demonstrations").json()) == n_demos + 1
        assert api.get("/api/recording/interrupted").json() == []
        arrays = api.get(f"/api/sessions/{sid}/demonstrations/{demo['id']}").json()["arrays"]
        assert len(arrays["t"]) == cut["n_samples"] and arrays["t"][0] == 0.0
    finally:
        _stop(proc)


def _alive(pid: int, start) -> bool:
    try:
        stat = open(f"/proc/{pid}/stat").read()
    except OSError:
        return False
    fields = stat[stat.rindex(")") + 2 :].split()
    return fields[0] != "Z" and int(fields[19]) == start


def _start_ticks(pid: int):
    try:
        stat = open(f"/proc/{pid}/stat").read()
    except OSError:  # it ended between being listed and being read
        return None
    return int(stat[stat.rindex(")") + 2 :].split()[19])


def _descendants(pid: int) -> list[int]:
    """The pids whose parent chain leads to ``pid``."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = open(f"/proc/{entry}/stat").read()
            except OSError:
                continue
            parents[int(entry)] = int(stat[stat.rindex(")") + 2 :].split()[1])
    out, frontier = [], [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        out += kids
        frontier += kids
    return out


def _wait_running(api, jid: str, timeout: float = 180) -> None:
    deadline = time.monotonic() + timeout
    while api.get(f"/api/jobs/{jid}").json()["state"] != "running":
        assert time.monotonic() < deadline, "the job did not start"
        time.sleep(0.2)


def _wait_generations(api, jid: str, timeout: float = 240) -> None:
    """Wait until an optimize job has reported a finished CMA-ES generation."""
    _wait_running(api, jid)
    deadline = time.monotonic() + timeout
    while True:
        job = api.get(f"/api/jobs/{jid}").json()
        assert job["state"] == "running", job  # not failed, and not finished already
        if job["message"].startswith("generation "):
            return
        assert time.monotonic() < deadline, "the optimization reported no generation"
        time.sleep(0.2)


def _job_processes(data_dir, jid: str) -> list[tuple[int, int]]:
    """(pid, start ticks) of a job's process and of every process it started."""
    record = json.loads((data_dir / "work" / jid / "process.json").read_text())
    assert _start_ticks(record["pid"]) == record["start"], "the job process is not running"
    procs = [(p, _start_ticks(p)) for p in [record["pid"], *_descendants(record["pid"])]]
    return [(p, t) for p, t in procs if t is not None]


def _survivors(procs: list[tuple[int, int]], timeout: float = 10.0) -> list[tuple[int, int]]:
    """The processes of ``procs`` still alive after waiting up to ``timeout`` s for them."""
    deadline = time.monotonic() + timeout
    while any(_alive(*p) for p in procs) and time.monotonic() < deadline:
        time.sleep(0.1)
    return [p for p in procs if _alive(*p)]


def _interrupted_job(api, jid: str) -> dict:
    """Job ``jid`` after a restart, asserted failed with the message ``interrupted``."""
    job = api.get(f"/api/jobs/{jid}").json()
    assert job["state"] == "failed" and job["message"] == "interrupted", job
    return job


def _integrity(data_dir) -> str:
    with sqlite3.connect(data_dir / "studio.sqlite") as db:
        return db.execute("PRAGMA integrity_check").fetchone()[0]


@pytest.mark.timeout(1200)
def test_kill_9_during_a_fit_an_optimize_and_an_import_leaves_no_process_and_a_sound_store(
    tmp_path,
):
    port = free_port()
    results = {}
    with _killed_on_exit(tmp_path, port) as api:
        sid = api.get("/api/studio").json()["active_session"]["id"]
        model_id = api.get(f"/api/sessions/{sid}/models").json()[0]["id"]
        fit = api.post(
            f"/api/sessions/{sid}/models/fit", json={"grid": {"n_components": [5, 10, 20, 30]}}
        ).json()
        _wait_running(api, fit["id"])
        fit_procs = _job_processes(tmp_path, fit["id"])
    results["fit"] = _survivors(fit_procs)

    with _killed_on_exit(tmp_path, port) as api:
        assert "interrupted" in _interrupted_job(api, fit["id"])["error"]
        opt = api.post(
            f"/api/sessions/{sid}/optimize",
            json={"model_id": model_id, "popsize": 8, "generations": 300, "steps": 400},
        )
        assert opt.status_code == 202, opt.text
        opt = opt.json()
        # Killed while CMA-ES runs its rollouts (in the job process: one serial backend).
        _wait_generations(api, opt["id"])
        opt_procs = _job_processes(tmp_path, opt["id"])
        assert len(opt_procs) >= 1, opt_procs
    results["optimize"] = _survivors(opt_procs)

    with _killed_on_exit(tmp_path, port) as api:
        _interrupted_job(api, opt["id"])
        sessions_before = api.get("/api/sessions").json()
        archive = api.get(f"/api/sessions/{sid}/export").content
        sent = threading.Event()
        head = b'--b\r\nContent-Disposition: form-data; name="file"; filename="s.wbcs"\r\n'
        head += b"Content-Type: application/zip\r\n\r\n"

        def parts():  # the archive, slowly after its first half: killed while receiving
            yield head
            for k in range(0, len(archive), 4096):
                yield archive[k : k + 4096]
                if k > len(archive) // 2:
                    sent.set()
                    time.sleep(0.05)
            yield b"\r\n--b--\r\n"

        upload = threading.Thread(
            target=_post_quietly,
            args=(port, "/api/sessions/import", parts(), "multipart/form-data; boundary=b"),
            daemon=True,
        )
        upload.start()
        assert sent.wait(60)
    upload.join(30)
    assert _integrity(tmp_path) == "ok"
    proc = start_server(tmp_path, port)
    try:
        api = client(port)
        assert api.get("/api/sessions").json() == sessions_before  # the import never landed
        for j in (fit, opt):
            assert api.get(f"/api/jobs/{j['id']}").json()["state"] == "failed"
        assert api.get("/api/health").json()["jobs_running"] == 0
    finally:
        _stop(proc)
    assert _integrity(tmp_path) == "ok"
    assert results == {"fit": [], "optimize": []}, results  # no job process survived


def _post_quietly(port: int, path: str, parts, content_type: str) -> None:
    try:
        client(port).post(path, content=parts, headers={"Content-Type": content_type})
    except httpx.HTTPError:
        pass  # the server was killed mid-request
