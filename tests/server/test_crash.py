"""``kill -9`` of a real server: what was being recorded or computed is not lost or orphaned."""

import os
import signal
import time

import pytest
from serve_process import client, start_server

from server.rerun_hub import free_port


def _stop(proc) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(30)


@pytest.mark.timeout(900)
def test_kill_9_during_a_recording_recovers_the_partial_demonstration(tmp_path):
    port = free_port()
    proc = start_server(tmp_path, port)
    try:
        api = client(port)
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
    finally:
        proc.kill()  # kill -9 of the server alone
        proc.wait(30)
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
