"""Scene sockets as a browser uses them: one viewer controls, the others watch."""

import time

import msgspec
import numpy as np
import pytest
from browser_helpers import ServedStudio, wait_for, write_metrics
from test_load import Viewer, scene_viewer


def _drag(viewer: Viewer, frame: str, position, wxyz) -> None:
    """What the viser client sends while a gizmo is dragged."""
    viewer.ws.send(
        msgspec.msgpack.encode(
            {
                "type": "TransformControlsUpdateMessage",
                "name": f"/targets/{frame}",
                "wxyz": [float(v) for v in wxyz],
                "position": [float(v) for v in position],
            }
        )
    )


@pytest.mark.timeout(300)
def test_one_viewer_controls_the_others_watch(tmp_path):
    with ServedStudio(tmp_path) as served:
        studio = served.studio
        a, b = scene_viewer(studio), scene_viewer(studio)
        a.start()
        b.start()
        wait_for(lambda: len(studio.viser_server.get_clients()) == 2, timeout=30)
        start = studio.loop.targets()["right_hand"]
        q = __import__("pinocchio").Quaternion(start.rotation)
        wxyz = [q.w, q.x, q.y, q.z]
        goal = start.translation + np.array([0.0, 0.04, 0.06])
        _drag(a, "right_hand", goal, wxyz)
        wait_for(
            lambda: np.linalg.norm(studio.loop.targets()["right_hand"].translation - goal) < 1e-9,
            timeout=10,
        )
        controller = studio.controller_client
        assert controller is not None and controller.startswith("client ")

        # the other viewer's drag is refused while the first one controls
        _drag(b, "right_hand", goal + [0.1, 0.0, 0.0], wxyz)
        time.sleep(0.5)
        assert np.linalg.norm(studio.loop.targets()["right_hand"].translation - goal) < 1e-9
        assert studio.controller_client == controller

        wait_for(
            lambda: np.linalg.norm(studio.loop.poses()["right_hand"].translation - goal) < 3e-3,
            timeout=10,
        )

        # latency over the socket: drag message sent -> redraw of a cycle run with its target
        scene, loop = studio.scene, studio.loop

        def until(predicate, timeout=10.0):
            deadline = time.monotonic() + timeout
            while not predicate():
                assert time.monotonic() < deadline
                time.sleep(0.0005)

        latencies = []
        for i in range(20):
            target = goal + np.array([0.0, 0.0, 0.01 * (i % 2)])
            t_send = time.monotonic()
            _drag(a, "right_hand", target, wxyz)
            until(
                lambda t=target: np.linalg.norm(loop.targets()["right_hand"].translation - t) < 1e-9
            )
            version = loop.version
            until(lambda v=version: scene.last_drawn_version > v + 1)
            latencies.append(scene.last_draw_time - t_send)
            time.sleep(0.05)
        # the viewer that controls leaves: control is free, the other one takes it
        a.stop.set()
        a.ws.close()
        wait_for(lambda: studio.controller_client is None, timeout=10)
        _drag(b, "right_hand", goal + [0.0, -0.03, 0.0], wxyz)
        wait_for(lambda: studio.controller_client not in (None, controller), timeout=10)
        b.stop.set()
        lat = np.array(latencies)
        write_metrics(
            "gizmo_socket_to_robot",
            {
                "latency_ms_median": 1e3 * float(np.median(lat)),
                "latency_ms_p95": 1e3 * float(np.percentile(lat, 95)),
                "latency_ms_max": 1e3 * float(lat.max()),
                "samples": int(lat.size),
                "definition": "TransformControlsUpdateMessage sent on the scene socket -> first "
                "scene redraw after a control cycle that ran with the new target",
            },
        )
