"""The legs' Squat example: teach, fit and reproduce an unseen depth through the API.

The studio opens ``hybrid_ankle_legs`` on its shipped Squat example (depths S1, S3, S5
demonstrated by the scripted teacher through the actuation-space TSID). Through the
API one more depth is taught (S4), a model is fitted, and an unseen depth (S2) is
reproduced: the predicted pelvis path ends where the teacher's S2 squats end, and
executed on the live loop (torque mode, actuator forces through the closed-loop
ankles) the pelvis follows the prediction while the CoM stays over the feet.
"""

from __future__ import annotations

import numpy as np
from studio_helpers import client_fixture, fit_model
from test_arm_examples import _arrays
from test_g1_reproduction import _execute

from learning.demonstrator import generate

FAMILY = "squat@hybrid_ankle_legs"
PREDICTED_END = 0.01  # m, prediction against the unseen demonstrations' mean end
END_POSITION, END_ROTATION = 0.01, 0.05  # m, rad: executed against predicted, at the end
RMS_POSITION, RMS_ROTATION = 0.02, 0.05  # m, rad: executed against predicted, along it
COM_MARGIN = 0.05  # m inside the support polygon, throughout

client = client_fixture(robot="hybrid_ankle_legs")


def test_teach_fit_reproduce_and_execute_an_unseen_depth(client):
    st = client.app.state.studio
    sid = st.active_session_id
    session = st.store.get_session(sid)
    assert session.robot == "hybrid_ankle_legs" and session.task_frames == ["world", "pelvis"]
    shipped = [m.id for m in st.store.list_models(sid)]
    labels = {d.label for d in st.store.list_demonstrations(sid)}
    assert labels == {"S1", "S3", "S5"} and shipped

    # teach one more depth, then fit; the shipped model goes, so the new one reproduces
    (demo,) = generate(FAMILY, ["S4"], n=1)["S4"]
    body = {"context": dict(demo.context), "label": "S4", "arrays": _arrays(demo)}
    assert client.post(f"/api/sessions/{sid}/demonstrations", json=body).status_code == 201
    model_id = fit_model(client, sid, {"n_samples": 100})
    for m in shipped:  # the studio has no route for it: the store's own delete
        st.store.delete_model(sid, m)
    assert [m.id for m in st.store.list_models(sid)] == [model_id]

    # a depth nobody demonstrated, executed on the live robot from standing
    unseen = generate(FAMILY, ["S2"], n=2)["S2"]
    context = dict(unseen[0].context)
    rep, along, end, margin = _execute(client, context)
    x = np.asarray(rep["x"])
    assert rep["warnings"] == []

    # the prediction ends where the teacher's squats of that depth end
    ends = np.mean([d.poses[-1, :3] for d in unseen], axis=0)
    predicted_end = float(np.linalg.norm(x[-1, :3] - ends))
    depth = x[0, 2] - x[-1, 2]
    rms = np.sqrt((along**2).mean(axis=0))[0]
    print(
        f"unseen S2 ({context['depth']} m): predicted depth {depth:.4f} m, end "
        f"{predicted_end * 100:.2f} cm off the demonstrations; executed end "
        f"{end[0, 0] * 1e3:.2f} mm / {end[0, 1] * 1e3:.2f} mrad, RMS {rms[0] * 1e3:.2f} mm / "
        f"{rms[1] * 1e3:.2f} mrad, CoM margin {margin * 100:.2f} cm"
    )
    assert predicted_end < PREDICTED_END and abs(depth - context["depth"]) < PREDICTED_END
    # executed: the pelvis follows the prediction and the legs stay up
    assert end[0, 0] < END_POSITION and end[0, 1] < END_ROTATION, end
    assert rms[0] < RMS_POSITION and rms[1] < RMS_ROTATION, rms
    assert margin > COM_MARGIN, margin
