"""An executed reproduction on g1, in torque mode, follows its prediction and keeps it up.

The studio opens g1 on its shipped Rotate Panel example, on its default controller
(``acceleration_tsid``). Through the API the model is reproduced for a demonstrated
and an unseen context and executed on the live loop (its thread): from the default
posture the TSID controller first moves the robot to the predicted start (an
approach through the task targets, no joint is set), then plays the predicted
relative poses of every pair with the learned priorities as weights, while the
contacts, the CoM and the pelvis keep it standing. At the end every pair is within
1 cm and 0.05 rad of the predicted end; along the motion the RMS stays small and
the CoM stays inside the support polygon.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from studio_helpers import client_fixture
from test_g1_studio import com_margin
from test_reproduction_accuracy import _errors, assert_end_and_rms

from learning.recorder import RelativeKinematics
from sessions import InvalidInput

END_POSITION, END_ROTATION = 0.01, 0.05  # m, rad
# The predicted pairs disagree with each other along the motion (pelvis~hand against
# world~pelvis and world~hand by up to 4 cm and 0.25 rad): the weighted tasks settle
# between them, so the RMS bound is looser than the end's.
RMS_POSITION, RMS_ROTATION = 0.03, 0.15  # m, rad
COM_MARGIN = 0.01  # m inside the support polygon, throughout
WALL_S = 300.0  # the loop thread under a loaded machine runs slower than real time


client = client_fixture(robot="g1")


def _execute(client, context: dict) -> tuple[dict, np.ndarray, np.ndarray, float]:
    """Execute a reproduction from the default posture through the API.

    Returns:
        The reproduction, the errors along it (samples, pairs, 2) and at its end
        (pairs, 2), and the smallest CoM margin (m) from the request to the end.
    """
    st = client.app.state.studio
    loop = st.loop
    sid = st.active_session_id
    session = st.store.get_session(sid)
    (model, *_) = client.get(f"/api/sessions/{sid}/models").json()
    assert client.post("/api/controller/reset").status_code == 200
    samples: list[tuple[float, np.ndarray, np.ndarray, bool]] = []
    lock = threading.Lock()

    def record(t, q, v):
        with lock:
            samples.append((t, q.copy(), v.copy(), loop.playing))

    loop.add_hook(record)
    try:
        r = client.post(
            f"/api/sessions/{sid}/reproduce",
            json={"model_id": model["id"], "context": context, "execute": True},
        )
        assert r.status_code == 200, r.text
        rep = r.json()
        assert rep["executed"]
        deadline = time.monotonic() + WALL_S
        while loop.playing and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not loop.playing, "the trajectory did not end"
    finally:
        loop.remove_hook(record)
    assert not loop.stats().fallen and loop.stats().diverged == 0
    with lock:
        first = next(i for i, s in enumerate(samples) if s[3])
        played = [s for s in samples[first:] if s[3]]
    x = np.asarray(rep["x"])
    times = np.asarray(rep["t"]) / rep["t"][-1] * rep["duration_s"] + rep["approach_s"]
    kin = RelativeKinematics(loop.robot, session.task_frames)
    t0 = played[0][0] - loop.period  # the trajectory starts one cycle before that sample
    along = []
    for t, q, v, _ in played:
        if t - t0 >= times[0]:
            k = min(int(np.searchsorted(times, t - t0)), len(times) - 1)
            along.append(_errors(kin.compute(q, v).poses, x[k]))
    _, q, v, _ = played[-1]
    margin = min(com_margin(loop.robot, s[1]) for s in samples[first:])
    return rep, np.array(along), _errors(kin.compute(q, v).poses, x[-1]), margin


@pytest.mark.parametrize(
    "context",
    [{"angle": 0.5236, "direction": "cw"}, {"angle": 0.75, "direction": "cw"}],
    ids=["demonstrated", "unseen"],
)
def test_g1_executes_a_reproduction_in_torque_mode(client, context):
    st = client.app.state.studio
    assert (st.loop.scene_name, st.loop.solver_name) == ("acceleration_tsid", "qp")
    demonstrated = {d.context["angle"] for d in st.store.list_demonstrations(st.active_session_id)}
    assert (context["angle"] in demonstrated) == (context["angle"] == 0.5236)
    rep, along, end, margin = _execute(client, context)
    # the default posture is away from the demonstrated starts: the robot walked its
    # hands there through the TSID tasks first
    assert rep["start"] == "predicted" and rep["approach_s"] > 1.0
    rms = assert_end_and_rms(end, along, (END_POSITION, END_ROTATION), (RMS_POSITION, RMS_ROTATION))
    assert margin > COM_MARGIN, margin
    print(f"end {end.max(axis=0)} rms {rms.max(axis=0)} com margin {margin:.3f} m")


def test_a_fixed_base_still_refuses_trajectories_in_torque_mode(client):
    """Only a floating base has the support tasks that keep a torque-level playback damped."""
    from robots import load
    from server.live import LiveLoop

    panda = load("panda")
    loop = LiveLoop(panda, panda.driven_frames)
    loop.set_controller("acceleration_tsid", "qp")
    name = next(iter(loop.tasks))
    pose = loop.model.relative_pose(*name.split("~"))
    with pytest.raises(InvalidInput, match="fixed base") as err:
        loop.play(np.array([0.0, 1.0]), {name: [pose, pose]})
    assert err.value.field == "execute"
