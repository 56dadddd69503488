"""The scene's gizmos sit at the live targets after Reproduce, Replay, Reset and a switch."""

import numpy as np
import pytest
from studio_helpers import built_scene, studio_fixture

studio = studio_fixture()


@pytest.fixture(scope="module")
def scene(studio):
    with built_scene(studio) as sc:
        yield sc


def _offsets(studio, scene) -> float:
    """Largest distance (m) of a gizmo from its live target."""
    targets = studio.loop.targets()
    return max(
        float(np.linalg.norm(np.asarray(h.position) - targets[f].translation))
        for f, h in scene._gizmos.items()
    )


def _run(studio, seconds: float) -> None:
    for _ in range(int(seconds * studio.loop.rate_hz)):
        studio.loop.cycle()


def test_gizmos_follow_the_targets(studio, scene):
    sid = studio.active_session_id
    model = studio.store.list_models(sid)[0]
    context = {"width": 0.42, "direction": "acw", "arms": "both"}
    studio.services.reproduction.reproduce(sid, model.id, context, execute=True, store=False)
    _run(studio, 2.0)
    assert _offsets(studio, scene) > 0.01  # the reproduction moved the targets
    scene.redraw()
    assert _offsets(studio, scene) < 1e-4
    # at the end of the trajectory the targets hold at the hands: the gizmos too
    while studio.loop.playing:
        _run(studio, 0.5)
    scene.sync_gizmos()
    assert _offsets(studio, scene) < 1e-4
    # replay of a demonstration
    demo = studio.store.list_demonstrations(sid)[3]
    assert studio.services.reproduction.replay(sid, demo.id)
    _run(studio, 1.5)
    assert _offsets(studio, scene) > 0.01
    scene.sync_gizmos()
    assert _offsets(studio, scene) < 1e-4
    # reset, then a controller switch (targets carry over)
    studio.services.live.reset()
    assert _offsets(studio, scene) < 1e-4
    studio.services.live.set_controller("velocity", "hls")
    _run(studio, 0.2)
    scene.sync_gizmos()
    assert _offsets(studio, scene) < 1e-4
    studio.services.live.set_controller("velocity_qp", "qp")
    # a reload builds the gizmos from the live targets
    scene._build_robot()
    assert _offsets(studio, scene) < 1e-4
