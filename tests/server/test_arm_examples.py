"""A new arm's example session: teach, fit and reproduce an unseen context through the API.

The UR5, the SO-100 (5 dof: its hand's task leaves one rotation free, by its spec)
and the two-UR5 workcell (both hands carry the box) were added by spec files only,
and the Panda had no example of its own; their *Place Object* examples
(``sessions/examples/arms/<robot>_place_object.wbcs``) were made by the scripted
demonstrator of :mod:`learning.demonstrator.arm` with every other table height. The
reproduction of a height nobody demonstrated is compared with the scripted
demonstrations of that context, hand by hand.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from studio_helpers import fit_model, import_archive, reproduce_from_prediction

from learning.demonstrator import generate
from learning.demonstrator.examples import ARM_EXAMPLES
from server.config import StudioConfig
from server.examples import ARM_EXAMPLE_PER_CONTEXT, arm_example_name
from server.live import initial_controller
from server.studio import Studio
from sessions import SessionStore

ARMS = Path(str(resources.files("sessions") / "examples" / "arms"))
TAUGHT = {"P11", "P13", "P15", "P21", "P23", "P25"}
#: arm -> its hands (the example's task frames after ``base``)
HANDS = {
    "ur5": ["hand"],
    "so_arm": ["hand"],
    "dual_ur5": ["left_hand", "right_hand"],
    "panda": ["hand"],
    # closed-loop elbow: demonstrated in actuation space (learning.demonstrator.hybrid_arm)
    "hybrid_elbow_arm": ["hand"],
}


def _arrays(d) -> dict:
    p = len(d.pairs)
    return {
        "t": d.t.tolist(),
        "q": d.q.tolist(),
        "qd": d.v.tolist(),
        "pairs": [f"{a}~{b}" for a, b in d.pairs],
        "poses": d.poses.reshape(-1, p, 6).tolist(),
        "twists": d.twists.reshape(-1, p, 6).tolist(),
    }


@pytest.mark.parametrize("robot", sorted(HANDS))
def test_teach_fit_reproduce_an_unseen_context_on_the_arm_example(client, robot):
    family = f"place_object@{robot}"
    archive = ARMS / arm_example_name(family)
    session = import_archive(client, archive)
    sid = session["id"]
    hands = HANDS[robot]
    assert session["robot"] == robot and session["task_frames"] == ["base", *hands]
    taught = {d["label"] for d in client.get(f"/api/sessions/{sid}/demonstrations").json()}
    assert taught == TAUGHT

    # teach: one more demonstration (context P14) through the API
    (demo,) = generate(family, ["P14"], n=1)["P14"]
    r = client.post(
        f"/api/sessions/{sid}/demonstrations",
        json={"context": dict(demo.context), "label": "P14", "arrays": _arrays(demo)},
    )
    assert r.status_code == 201, r.text
    assert r.json()["id"] in {
        d["id"] for d in client.get(f"/api/sessions/{sid}/demonstrations").json()
    }

    # fit: leave-one-context-out CV picks how contexts are compared
    body = {"n_samples": 100, "grid": {"context_metric": ["relevance", "zscore"]}}
    model_id = fit_model(client, sid, body)

    # the studio shows the arm with its default controller
    r = client.put("/api/studio/session", json={"session_id": sid})
    assert r.status_code == 200, r.text
    assert client.get("/api/studio").json()["robot"] == robot

    # reproduce a table height between the taught ones (P12: left, 0.12 reach below)
    unseen = generate(family, ["P12"], n=2)["P12"]
    context = dict(unseen[0].context)
    rep = reproduce_from_prediction(client, sid, model_id, context)
    names = rep["names"]
    for hand in hands:
        i = unseen[0].pairs.index(("base", hand))
        cols = [names.index(f"base-{hand}/{a}") for a in ("x", "y", "z")]
        x = np.array(rep["x"])[:, cols]
        ends = np.array([d.poses[-1, 6 * i : 6 * i + 3] for d in unseen])
        goal_error = float(np.linalg.norm(x[-1] - ends.mean(axis=0)))
        # the path, timing aside: each reproduced sample's distance to the demonstrated paths
        demo_points = np.vstack([d.poses[:, 6 * i : 6 * i + 3] for d in unseen])
        nearest = np.linalg.norm(x[:, None, :] - demo_points[None, :, :], axis=2).min(axis=1)
        path_error = float(nearest.mean())
        print(
            f"{robot} {hand} unseen P12: goal error {goal_error * 100:.2f} cm, "
            f"mean path error {path_error * 100:.2f} cm"
        )
        assert goal_error <= 0.02
        assert path_error <= 0.02


@pytest.mark.parametrize("robot", sorted(HANDS))
def test_the_studio_opens_an_arm_on_its_example_session(tmp_path, robot):
    """``serve --robot <arm>`` on a store without that arm seeds its shipped examples."""
    other = "ur5" if robot == "hybrid_elbow_arm" else "hybrid_elbow_arm"
    with SessionStore(tmp_path) as store:  # a store in use, with another robot's session
        store.create_session("other", other, ["base", "hand"], [])
    studio = Studio(StudioConfig(data_dir=tmp_path, viser=False, rerun=False, robot=robot))
    try:
        active = studio.active_session()
        assert active is not None and active.robot == robot
        assert studio.robot_name == robot
        # the robot's default controller (a closed-loop arm's: actuation_velocity + qp)
        assert (studio.loop.scene_name, studio.loop.solver_name) == initial_controller(
            studio.loop.robot
        )
        mine = [s for s in studio.store.list_sessions() if s.robot == robot]
        expected = sorted(arm_example_name(f) for f in ARM_EXAMPLES if f.endswith(f"@{robot}"))
        assert len(mine) == len(expected) >= 1
        demos = studio.store.list_demonstrations(active.id)
        assert len(demos) == 6 * ARM_EXAMPLE_PER_CONTEXT
        assert len(studio.store.list_models(active.id)) >= 1
        # only that arm's examples came in, not the whole shelf
        assert {s.robot for s in studio.store.list_sessions()} == {other, robot}
    finally:
        studio.stop()
