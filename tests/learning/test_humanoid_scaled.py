"""Rotate Panel on another humanoid than g1 (``rotate_panel@talos``), scaled to it."""

import numpy as np
import pinocchio as pin
import pytest

from learning.demonstrator import family
from learning.demonstrator.base import rotx


def test_the_talos_family_is_scaled_to_talos():
    fam = family("rotate_panel@talos")
    assert (fam.name, fam.robot_name) == ("rotate_panel@talos", "talos")
    assert fam.frames == ("world", "pelvis", "left_hand", "right_hand")
    assert set(fam.contexts) == {"R11", "R12", "R13", "R21", "R22", "R23"}
    small, middle, large = (fam.contexts[c]["angle"] for c in ("R11", "R13", "R12"))
    assert small < middle < large and middle == pytest.approx(0.5 * (small + large), abs=1e-4)
    for c in fam.contexts.values():  # every context validates against the schema
        fam.schema.validate(c)
    # Talos's pelvis stands 1.02 m high, g1's 0.783 m; its hands 0.434 m off the middle
    assert fam.scale == pytest.approx(1.02 / 0.783, abs=1e-3)
    assert fam.grip == pytest.approx(0.5 * 0.434, abs=1e-3)


def test_the_plan_turns_the_grasps_about_the_forward_axis():
    import robots

    fam = family("rotate_panel@talos")
    robot = robots.load("talos")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q0)
    home = {h: pin.SE3(data.oMf[robot.frame_id(h)]) for h in fam.hands}
    context = fam.context("R12")
    plan = fam.plan(context, home, np.random.default_rng(0))
    start, goal = plan.hand_targets(0.0), plan.hand_targets(1.0)
    apart = start["left_hand"].translation - start["right_hand"].translation
    np.testing.assert_allclose(apart, [0.0, 2 * fam.grip, 0.0], atol=1e-12)
    sign = -1.0 if context["direction"] == "cw" else 1.0
    for h in fam.hands:
        # each hand turns with the panel by the context's angle about world x
        turn = goal[h].rotation @ start[h].rotation.T
        np.testing.assert_allclose(turn, rotx(sign * context["angle"]), atol=1e-9)
        # at the start the forearm (the elbow joint to the hand) points forward
        fid = robot.frame_id(h)
        j = robot.model.frames[fid].parentJoint
        p = data.oMf[fid].translation
        while np.linalg.norm(data.oMi[j].translation - p) < 0.15:
            j = robot.model.parents[j]
        forearm = home[h].rotation.T @ (p - data.oMi[j].translation)  # hand axes
        forward = start[h].rotation @ forearm / np.linalg.norm(forearm)
        np.testing.assert_allclose(forward, [1.0, 0.0, 0.0], atol=1e-9)


def test_bad_humanoid_families_are_refused():
    with pytest.raises(ValueError, match="robot: 'ur5' needs a floating base"):
        family("rotate_panel@ur5")
    with pytest.raises(KeyError, match="unknown arm family"):
        family("juggle@talos")
