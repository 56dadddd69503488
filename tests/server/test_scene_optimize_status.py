"""The 3D panel's job status after *Optimize priorities*: the costs and where the results are."""

import viser
from fastapi.testclient import TestClient

from server.app import create_app
from server.config import StudioConfig
from server.rerun_hub import free_port
from web.scene import TeachingScene


def test_a_finished_optimization_reports_its_costs_and_points_to_the_results(tmp_path):
    config = StudioConfig(data_dir=tmp_path, viser=False, rerun=False, seed_examples=False)
    app = create_app(config)
    with TestClient(app) as client:
        studio = app.state.studio
        body = {
            "name": "Optimized",
            "robot": "dual_panda",
            "task_frames": ["base", "left_hand", "right_hand"],
            "context_schema": [{"name": "width", "kind": "real", "low": 0.3, "high": 0.5}],
        }
        sid = client.post("/api/sessions", json=body).json()["id"]
        assert client.put("/api/studio/session", json={"session_id": sid}).status_code == 200
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
        try:
            scene = TeachingScene(server, studio.services)
            scene._build_robot()
            scene._build_gui()
            job = studio.store.create_job("optimize", {}, sid)
            result = {"seed_cost": 0.50491, "best_cost": 0.26153, "optimization_run_id": "ab"}
            studio.store.update_job(job.id, state="succeeded", progress=1.0, result=result)
            scene._fit_job = job.id
            scene._refresh_fit()
            assert scene._fit_status.content == (
                "optimize succeeded: 0.5049 → 0.2615; "
                "see *Optimization results* on the page to view and apply"
            )
            assert scene._fit_job is None and not scene._cancel.visible
        finally:
            server.stop()
