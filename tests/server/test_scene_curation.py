"""The scene's curation: per-demonstration 3D paths, delete and undo, the nearest
demonstrations drawn with a reproduction, and a hint on every control."""

import hashlib

import numpy as np
import pinocchio as pin
import pytest
from studio_helpers import built_scene, studio_fixture

from web.scene import NEAREST_K

studio = studio_fixture()


@pytest.fixture(scope="module")
def scene(studio):
    with built_scene(studio) as sc:
        yield sc


def _controls(container):
    """Every GUI handle under a container, depth first."""
    for h in list(getattr(container, "_children", {}).values()):
        yield h
        yield from _controls(h)


def test_every_viser_control_has_a_hint(scene):
    root = scene.server.gui._container_handle_from_uuid["root"]
    inputs = [h for h in _controls(root) if hasattr(h, "hint")]
    kinds = {type(h).__name__ for h in inputs}
    assert {"GuiButtonHandle", "GuiSliderHandle", "GuiDropdownHandle", "GuiCheckboxHandle"} <= kinds
    missing = [getattr(h, "label", type(h).__name__) for h in inputs if not (h.hint or "").strip()]
    assert missing == [] and len(inputs) >= 25


def test_demo_paths_follow_the_forward_kinematics_and_toggle(studio, scene):
    sid = studio.active_session_id
    demos = studio.store.list_demonstrations(sid)
    assert list(scene._path_boxes) == [d.id for d in demos]  # one checkbox per demonstration
    demo = demos[2]
    assert scene.show_demo_path(demo.id) == 2  # left_hand and right_hand, relative to base
    assert scene.shown_demo_paths() == [demo.id]
    arrays = studio.store.load_demonstration(sid, demo.id)
    robot = studio.loop.robot
    data = robot.model.createData()
    for node in scene._path_nodes[demo.id]:
        frame = node.name.rsplit("/", 1)[1]
        fk = []
        for q in arrays.q:
            pin.framesForwardKinematics(robot.model, data, q)
            fk.append(data.oMf[robot.frame_id(frame)].translation.copy())
        # drawn from the recorded relative poses, equal to the forward kinematics of q
        np.testing.assert_allclose(np.asarray(node.points), np.array(fk), atol=1e-6)
    # the checkbox callback draws and hides
    toggle = scene._path_toggle(demos[0].id)
    toggle(type("E", (), {"target": type("T", (), {"value": True})()})())
    assert scene.shown_demo_paths() == sorted([demo.id, demos[0].id])
    scene.show_demo_path(demo.id, False)
    scene.show_demo_path(demos[0].id, False)
    assert scene.shown_demo_paths() == []


def test_delete_and_undo_in_the_panel(studio, scene):
    sid = studio.active_session_id
    before = studio.store.list_demonstrations(sid)
    victim = before[1]
    digest = hashlib.sha256(studio.store.demonstration_bytes(sid, victim.id)).hexdigest()
    label = next(k for k, v in scene._demo_options.items() if v == victim.id)
    scene._demo_pick.value = label
    scene._delete_demo()
    after = [d.id for d in studio.store.list_demonstrations(sid)]
    assert victim.id not in after and len(after) == len(before) - 1
    assert victim.id not in scene._demo_options.values()  # the panel's lists follow
    assert victim.id not in scene._path_boxes
    assert "Undo" in scene._curation_status.content
    scene._undo_delete()
    assert [d.id for d in studio.store.list_demonstrations(sid)] == [d.id for d in before]
    assert hashlib.sha256(studio.store.demonstration_bytes(sid, victim.id)).hexdigest() == digest
    assert studio.store.list_trash(sid) == []


def test_reproduction_is_drawn_against_its_nearest_demonstrations(studio, scene):
    sid = studio.active_session_id
    model = studio.store.list_models(sid)[0]
    context = {"width": 0.42, "direction": "acw", "arms": "both"}
    studio.services.reproduction.reproduce(sid, model.id, context, execute=False, store=False)
    nearest = studio.services.demonstrations.nearest(sid, context, k=NEAREST_K)
    assert scene.nearest_drawn == [n.demo.id for n in nearest] and len(nearest) == NEAREST_K
    assert len(scene._nearest_nodes) == 2 * NEAREST_K  # two hands each
    # the nearest are the closest by the same metric over all demonstrations
    demos = studio.store.list_demonstrations(sid)
    session = studio.store.get_session(sid)
    kappa = session.schema.encode_many([d.context for d in demos])
    scale = np.where(kappa.std(axis=0) > 1e-12, kappa.std(axis=0), 1.0)
    dist = np.linalg.norm((kappa - session.schema.encode(context)) / scale, axis=1)
    assert nearest[0].distance == pytest.approx(dist.min(), rel=1e-12)
    assert nearest[1].distance == pytest.approx(np.sort(dist)[1], rel=1e-12)
    assert "nearest demonstrations" in scene._curation_status.content
