"""Talos's example session: teach, fit and reproduce an unseen context through the API.

Talos was added by a spec file only; its *Rotate Panel* example
(``sessions/examples/humanoids/rotate_panel_talos.wbcs``) was made by the scripted demonstrator
of :mod:`learning.demonstrator.humanoid_scaled`, standing on torque-level TSID, with
the panel turned by the small and the large angle both ways. The reproduction of the
angle halfway between (R13, never taught) is compared with scripted demonstrations
of that context, and executed on the live Talos in torque mode.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
from studio_helpers import fit_model, import_archive, reproduce_from_prediction
from test_arm_examples import _arrays

from learning.demonstrator import generate

FAMILY = "rotate_panel@talos"
ARCHIVE = Path(
    str(resources.files("sessions") / "examples" / "humanoids" / "rotate_panel_talos.wbcs")
)
#: the hands relative to the pelvis and to each other
PAIRS = ("pelvis-left_hand", "pelvis-right_hand", "left_hand-right_hand")
UNSEEN_ERROR = 0.02  # m, at the end and along the path


def test_teach_fit_reproduce_an_unseen_context_on_the_talos_example(client):
    session = import_archive(client, ARCHIVE)
    sid = session["id"]
    assert session["robot"] == "talos"
    assert session["task_frames"] == ["world", "pelvis", "left_hand", "right_hand"]
    taught = {d["label"] for d in client.get(f"/api/sessions/{sid}/demonstrations").json()}
    assert taught == {"R11", "R12", "R21", "R22"}

    # teach: one more demonstration of R11 through the API
    demo = generate(FAMILY, ["R11"], n=3)["R11"][2]
    r = client.post(
        f"/api/sessions/{sid}/demonstrations",
        json={"context": dict(demo.context), "label": "R11", "arrays": _arrays(demo)},
    )
    assert r.status_code == 201, r.text

    # fit
    model_id = fit_model(client, sid, {"n_samples": 100})

    # reproduce the angle halfway between the taught ones, clockwise
    unseen = generate(FAMILY, ["R13"], n=2)["R13"]
    context = dict(unseen[0].context)
    rep = reproduce_from_prediction(client, sid, model_id, context)
    assert not rep["warnings"], rep["warnings"]  # inside the demonstrated range
    names = rep["names"]
    pairs = [f"{a}~{b}" for a, b in unseen[0].pairs]
    x = np.array(rep["x"])
    goal, path = [], []
    for pair in PAIRS:
        cols = [names.index(f"{pair}/{a}") for a in ("x", "y", "z")]
        k = pairs.index(pair.replace("-", "~"))
        ends = np.array([d.poses[-1].reshape(-1, 6)[k, :3] for d in unseen])
        goal.append(float(np.linalg.norm(x[-1, cols] - ends.mean(axis=0))))
        points = np.vstack([d.poses.reshape(len(d.t), -1, 6)[:, k, :3] for d in unseen])
        nearest = np.linalg.norm(x[:, None, cols] - points[None, :, :], axis=2).min(axis=1)
        path.append(float(nearest.mean()))
    print(f"unseen R13: goal error {np.round(goal, 4)} m, mean path error {np.round(path, 4)} m")
    assert max(goal) <= UNSEEN_ERROR
    assert max(path) <= UNSEEN_ERROR
