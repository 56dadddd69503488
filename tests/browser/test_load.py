"""Load check: four viewers on the scene socket, the API driven, a fit job running."""

import time

import httpx
import numpy as np
import pytest
from browser_helpers import ServedStudio, wait_for, write_metrics

from experiments.bench.live_load import Viewer
from server.security import CLIENT_HEADER
from server.viser_access import TOKEN_HEADER


def scene_viewer(studio) -> Viewer:
    """A scene socket client on viser's own port, with the token only the studio knows."""
    url = f"ws://127.0.0.1:{studio.viser_server.get_port()}"
    return Viewer(url, headers={TOKEN_HEADER: studio.viser_token})


@pytest.mark.timeout(600)
def test_four_viewers_api_and_a_fit_job(tmp_path):
    with ServedStudio(tmp_path) as served:
        studio = served.studio
        sid = studio.active_session_id
        viewers = [scene_viewer(studio) for _ in range(4)]
        for v in viewers:
            v.start()
        wait_for(lambda: len(studio.viser_server.get_clients()) == 4, timeout=30)
        # the client header the page's fetch sends with state changes (server.security)
        api = httpx.Client(base_url=served.url, timeout=30, headers={CLIENT_HEADER: "1"})
        demos = api.get(f"/api/sessions/{sid}/demonstrations").json()
        chosen = [
            d["id"]
            for d in demos
            if d["context"]["direction"] == "cw" and d["context"]["width"] in (0.3, 0.4, 0.5)
        ]
        s0, t0 = studio.loop.stats(), time.monotonic()
        counts0 = [v.messages for v in viewers]
        job = api.post(
            f"/api/sessions/{sid}/models/fit",
            json={"grid": {"n_components": [3, 5]}, "n_samples": 40, "demonstrations": chosen},
        ).json()
        home = np.array(api.get("/api/controller").json()["targets"]["left_hand"]["position"])
        statuses = []
        k = 0
        # drive the API while the job runs, and for at least 10 s
        while (
            api.get(f"/api/jobs/{job['id']}").json()["state"] in ("queued", "running")
            or time.monotonic() - t0 < 10.0
        ):
            offset = 0.05 * np.array([np.cos(k / 10), np.sin(k / 10), 0.0])
            statuses.append(
                api.put(
                    "/api/controller/targets/left_hand", json={"position": (home + offset).tolist()}
                ).status_code
            )
            statuses.append(api.get("/api/health").status_code)
            statuses.append(api.get(f"/api/sessions/{sid}/demonstrations").status_code)
            k += 1
            time.sleep(0.05)
            assert time.monotonic() - t0 < 400
        s1, t1 = studio.loop.stats(), time.monotonic()
        final = api.get(f"/api/jobs/{job['id']}").json()
        for v in viewers:
            v.stop.set()
        assert final["state"] == "succeeded", final["error"]
        assert set(statuses) == {200} and k > 10
        # every viewer kept receiving scene updates while the job ran
        assert all(v.messages > c + 10 for v, c in zip(viewers, counts0, strict=True))
        cycles = s1.cycles - s0.cycles
        missed = s1.missed_deadlines - s0.missed_deadlines
        assert cycles > 0
        write_metrics(
            "load_check",
            {
                "viewers": 4,
                "duration_s": t1 - t0,
                "api_requests": len(statuses),
                "loop_rate_hz": s1.rate_hz,
                "loop_measured_hz": cycles / (t1 - t0),
                "cycles": cycles,
                "missed_deadlines": missed,
                "missed_fraction": missed / cycles,
                "viewer_messages_per_s": [
                    (v.messages - c) / (t1 - t0) for v, c in zip(viewers, counts0, strict=True)
                ],
                "note": "missed = cycle started more than one period (4 ms) late; machine shared",
            },
        )
