"""A real ``wbc-studio serve`` process killed with SIGKILL, then restarted on its data."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from metrics_out import write_metrics
from studio_helpers import demo_json

from server.rerun_hub import free_port
from server.security import CLIENT_HEADER

PAGE = {CLIENT_HEADER: "1"}  # what the studio page sends with state changes

ROOT = Path(__file__).resolve().parents[2]


def _start(data_dir: Path, port: int) -> tuple[subprocess.Popen, float]:
    exe = str(Path(sys.executable).with_name("wbc-studio"))
    cmd = [
        exe,
        "serve",
        "--port",
        str(port),
        "--viser-port",
        str(free_port()),
        "--data-dir",
        str(data_dir),
    ]
    t0 = time.monotonic()
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = t0 + 180
    while True:
        assert proc.poll() is None, "the server exited"
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1).status_code == 200:
                return proc, time.monotonic() - t0
        except httpx.HTTPError:
            pass
        assert time.monotonic() < deadline, "the server did not come up"
        time.sleep(0.2)


def _snapshot(api: httpx.Client, sid: str) -> dict:
    demos = api.get(f"/api/sessions/{sid}/demonstrations").json()
    return {
        "session": api.get(f"/api/sessions/{sid}").json() | {"updated": 0},
        "demos": demos,
        "arrays": [
            api.get(
                f"/api/sessions/{sid}/demonstrations/{d['id']}", params={"format": "parquet"}
            ).content
            for d in demos
        ],
        "models": api.get(f"/api/sessions/{sid}/models").json(),
    }


@pytest.mark.timeout(600)
def test_kill_9_loses_nothing_stored_and_fails_the_running_job(tmp_path):
    port = free_port()
    proc, first_start = _start(tmp_path, port)
    try:
        api = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30, headers=PAGE)
        sid = api.get("/api/studio").json()["active_session"]["id"]
        stored = api.post(
            f"/api/sessions/{sid}/demonstrations",
            json={
                "context": {"width": 0.42, "direction": "cw", "arms": "both"},
                "label": "uploaded",
                "arrays": demo_json(root="base"),
            },
        )
        assert stored.status_code == 201
        api.post(
            "/api/recording/start",
            json={
                "session_id": sid,
                "context": {"width": 0.33, "direction": "acw", "arms": "left"},
            },
        )
        time.sleep(1.0)
        recorded = api.post("/api/recording/stop", json={"label": "recorded"}).json()
        before = _snapshot(api, sid)
        sessions_before = sorted(s["id"] for s in api.get("/api/sessions").json())
        assert len(before["demos"]) == 22
        job = api.post(
            f"/api/sessions/{sid}/models/fit", json={"grid": {"n_components": [5, 10, 20, 30]}}
        ).json()
        deadline = time.monotonic() + 120
        while api.get(f"/api/jobs/{job['id']}").json()["state"] != "running":
            assert time.monotonic() < deadline
            time.sleep(0.1)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the server, its job process, its rerun hub
        proc.wait(30)

    proc, second_start = _start(tmp_path, port)
    try:
        api = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30, headers=PAGE)
        assert _snapshot(api, sid) == before
        ids = [d["id"] for d in before["demos"]]
        assert stored.json()["id"] in ids and recorded["id"] in ids
        after = api.get(f"/api/jobs/{job['id']}").json()
        assert after["state"] == "failed" and "interrupted" in after["error"]
        # not re-seeded: the shipped examples were imported once, at the first start
        assert sorted(s["id"] for s in api.get("/api/sessions").json()) == sessions_before
        # the store still takes changes
        again = api.post(
            f"/api/sessions/{sid}/demonstrations",
            json={
                "context": {"width": 0.5, "direction": "cw", "arms": "right"},
                "arrays": demo_json(seed=3, root="base"),
            },
        )
        assert again.status_code == 201
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(30)
    write_metrics(
        "serve_startup",
        {
            "first_start_s": first_start,
            "restart_s": second_start,
            "note": "process start to /api/health answering; the "
            "first start imports the example session "
            "(demonstrations and fitted model)",
        },
    )
