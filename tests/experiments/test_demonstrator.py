"""The scripted demonstrator: physically consistent, seeded, cached demonstrations."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from learning.demonstrator import cache, family
from learning.demonstrator.humanoid import RotatePanel
from learning.demonstrator.runner import CONTROL_HZ, Demonstrator, context_seed
from learning.demonstrator.teacher import Teacher, minimum_jerk
from learning.preprocessing import prepare


@pytest.fixture(scope="module")
def rotate():
    return Demonstrator(family("rotate_object"))


def test_minimum_jerk_profile():
    tau = np.linspace(0, 1, 101)
    s = minimum_jerk(tau)
    assert s[0] == 0.0 and s[-1] == 1.0
    assert np.all(np.diff(s) >= 0)
    # Symmetric bell-shaped velocity peaking at 15/8 in the middle.
    ds = np.gradient(s, tau)
    assert abs(ds[50] - 1.875) < 1e-3
    assert np.allclose(s + s[::-1], 1.0)


def test_teacher_timing_noise_and_hesitation():
    teacher = Teacher(hesitation_prob=1.0)
    durations = []
    for k in range(20):
        p = teacher.draw(3.0, 0.004, np.random.default_rng(k))
        assert p.phase[0] == 0.0 and p.phase[-1] == 1.0
        assert np.all(np.diff(p.phase) >= -1e-15)
        # Noise vanishes at both ends (envelope sin(pi s)) and stays in its bounds.
        assert np.abs(p.noise[0]).max() < 1e-12 and np.abs(p.noise[-1]).max() < 1e-12
        # Three sinusoids of amplitude <= a/sqrt(3) each: |noise| <= sqrt(3) a.
        assert np.abs(p.noise[:, :3]).max() <= np.sqrt(3) * 0.004 + 1e-12
        t0, length = p.hesitation
        assert 0.15 <= length <= 0.4
        durations.append(p.duration - length)
    # Timing spread ±20 % (plus the hesitation's extra time, removed above).
    assert 0.8 * 3.0 - 0.1 <= min(durations) and max(durations) <= 1.2 * 3.0 + 0.1
    with pytest.raises(ValueError, match="timing"):
        Teacher(timing=1.5)


def test_rotate_object_demo_is_physically_consistent(rotate):
    res = rotate.perform("R13", context_seed(7, "rotate_object", "R13", 0))
    demo = res.demo
    assert demo.label == "R13" and demo.context["width"] == pytest.approx(0.40)
    assert res.fallbacks == 0
    assert res.tracking_error < 0.03
    # Recorded at the control rate from the simulation.
    assert np.allclose(np.diff(demo.t), 1.0 / CONTROL_HZ, atol=1e-9)
    poses = demo.poses.reshape(len(demo.t), 3, 6)
    rel = poses[:, 2, :3]  # left_hand -> right_hand, in the left hand
    # The welded object keeps the hands at its width all along (rigid grasp).
    assert np.abs(np.linalg.norm(rel, axis=1) - 0.40).max() < 0.01
    # The object ends turned by 90 deg about the forward axis: left hand below (cw).
    left_end = poses[-1, 0, :3]
    right_end = poses[-1, 1, :3]
    assert left_end[2] < right_end[2] - 0.35
    r_end = pin.exp3(poses[-1, 0, 3:])
    r_start = pin.exp3(poses[0, 0, 3:])
    turned = np.linalg.norm(pin.log3(r_end @ r_start.T))
    assert abs(turned - np.pi / 2) < 0.2
    # The same seed performs the same demonstration. Not bit for bit: one full-suite run
    # of five differed (the second run in the same process, single-threaded BLAS), which
    # round-off in reductions whose SIMD path depends on array alignment can explain;
    # the message reports the size of any difference.
    again = rotate.perform("R13", context_seed(7, "rotate_object", "R13", 0)).demo
    assert again.poses.shape == demo.poses.shape
    diff = float(np.abs(again.poses - demo.poses).max())
    assert diff < 1e-9, f"same seed, demonstrations differ by {diff:.3g}"


def test_start_poses_vary_goal_is_shared(rotate):
    demos = [
        rotate.perform("R11", context_seed(3, "rotate_object", "R11", i)).demo for i in range(3)
    ]
    data = prepare(demos, family("rotate_object").schema, 50)
    j = data.names.index("base-left_hand/x")
    starts = data.x[:, 0, j]
    ends = data.x[:, -1, j]
    assert starts.std() > 3 * ends.std()
    assert ends.std() < 0.005


def test_cache_roundtrip(tmp_path, monkeypatch, rotate):
    monkeypatch.setenv("WBC_STUDIO_DEMO_CACHE", str(tmp_path))
    demo = rotate.perform("R21", context_seed(0, "rotate_object", "R21", 0)).demo
    path = cache.store("rotate_object", "R21", 5, [demo])
    assert path.is_file() and str(path).startswith(str(tmp_path))
    back = cache.load_cached("rotate_object", "R21", 5)
    assert len(back) == 1
    for k, v in demo.to_arrays().items():
        assert np.array_equal(back[0].to_arrays()[k], v)
    assert back[0].meta() == demo.meta()
    path.write_bytes(b"truncated")
    assert cache.load_cached("rotate_object", "R21", 5) == []


def test_unknown_family_and_context():
    with pytest.raises(KeyError, match="family"):
        family("juggling")
    with pytest.raises(KeyError, match="R99"):
        family("rotate_object").context("R99")


@pytest.fixture(scope="module")
def g1_place():
    return Demonstrator(family("place_object"))


def test_g1_stands_on_its_feet_only(g1_place):
    # Nothing but the soles touches the world: no weld holds the pelvis, the base
    # is MuJoCo's free joint, balance is the torque loop's (CoM task + contacts).
    m = g1_place.sim.model
    pelvis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pelvis")
    welds = [i for i in range(m.neq) if m.eq_type[i] == mujoco.mjtEq.mjEQ_WELD]
    assert all(pelvis not in (m.eq_obj1id[i], m.eq_obj2id[i]) for i in welds)
    assert m.jnt_type[m.body_jntadr[pelvis]] == mujoco.mjtJoint.mjJNT_FREE
    assert type(g1_place.loop).__name__ == "TorqueLoop"
    assert g1_place.loop.scene.contacts.names == ("left_foot", "right_foot")


def test_g1_place_object_keeps_balance(g1_place):
    res = g1_place.perform("P14", context_seed(0, "place_object", "P14", 0))
    # The CoM stays at least 1 cm inside the support polygon, the soles within 2 mm.
    assert res.com_margin is not None and res.com_margin > 0.01
    assert res.foot_slip is not None and res.foot_slip < 0.002
    assert res.fallbacks == 0
    poses = res.demo.poses.reshape(len(res.demo.t), 6, 6)
    # world -> left hand ends on the table top (0.85 m) plus the box's half height.
    assert abs(poses[-1, 1, 2] - 0.90) < 0.03
    # The pelvis stays at standing height.
    assert np.abs(poses[:, 0, 2] - poses[0, 0, 2]).max() < 0.02


class _FastRotatePanel(RotatePanel):
    """Rotate Panel at the fast end of the teacher's timing spread (−20 %)."""

    def plan(self, context, home, rng):
        plan = super().plan(context, home, rng)
        plan.duration *= 0.8
        return plan


def test_g1_fast_two_arm_motion_keeps_balance():
    # 60° in 2.4 s with both arms and the 0.4 kg panel, no timing spread: the fastest
    # demonstration the teacher draws; balance is kept on the feet alone.
    dem = Demonstrator(_FastRotatePanel(), teacher=Teacher(timing=0.0, hesitation_prob=0.0))
    res = dem.perform("R12", context_seed(0, "rotate_panel", "R12", 0))
    assert res.demo.t[-1] < 3.2  # rests included
    assert res.com_margin > 0.01
    assert res.foot_slip < 0.002
    assert res.fallbacks == 0


@pytest.fixture(scope="module")
def g1_panel():
    return Demonstrator(family("rotate_panel"))


@pytest.mark.parametrize("cid", ["R12", "R22"])
def test_g1_rotate_panel_60deg_is_within_reach(g1_panel, cid):
    # 60° is the widest turn: both hands follow the panel to within 1 cm (measured
    # 3.4-3.8 mm; at the old workspace the lower hand trailed by 5-6 cm) and end
    # turned with it, every arm joint at least 0.2 rad inside its limits (measured
    # 0.29 rad, a wrist roll), balanced on the feet.
    fam = g1_panel.family
    # perform draws its plan first from the same generator: this is its plan
    plan = fam.plan(
        fam.schema.validate(fam.context(cid)),
        g1_panel.home,
        context_seed(0, "rotate_panel", cid, 0),
    )
    res = g1_panel.perform(cid, context_seed(0, "rotate_panel", cid, 0))
    assert res.tracking_error < 0.01
    robot = g1_panel.robot
    q_end = res.demo.q[-1]
    ends = g1_panel.hand_poses(q_end)
    for hand, target in plan.hand_targets(1.0).items():
        assert np.linalg.norm(ends[hand].translation - target.translation) < 0.01, hand
        assert np.linalg.norm(pin.log3(target.rotation.T @ ends[hand].rotation)) < 0.03, hand
    start = g1_panel.hand_poses(res.demo.q[0])["right_hand"]
    turn = pin.log3(ends["right_hand"].rotation @ start.rotation.T)
    sign = -1.0 if fam.context(cid)["direction"] == "cw" else 1.0
    assert abs(turn[0] - sign * fam.context(cid)["angle"]) < 0.03
    lo, hi = robot.position_limits
    arm = [
        i
        for i, j in enumerate(robot.actuated_joints)
        if any(k in j for k in ("shoulder", "elbow", "wrist"))
    ]
    qa = res.demo.q[:, robot.actuated_q][:, arm]
    assert np.minimum(qa - lo[arm], hi[arm] - qa).min() > 0.2
    assert res.com_margin > 0.05
    assert res.foot_slip < 0.002
    assert res.fallbacks == 0


@pytest.fixture(scope="module")
def dual_arm():
    return {name: Demonstrator(family(name)) for name in ("rotate_object", "hrc_carry", "assembly")}


@pytest.mark.parametrize(
    ("name", "cid"),
    [("rotate_object", "R15"), ("rotate_object", "R31"), ("hrc_carry", "H12"), ("assembly", "A11")],
)
def test_dual_arm_demo_inside_limits_rigid_grasp_reaches_goal(dual_arm, name, cid):
    # The widest turn with both arms, a one-arm turn, the tilted carry and the two-part
    # join: every arm joint stays >= 0.15 rad inside its limits, the hands keep their
    # grasp poses on the welded objects within 5 mm / 0.03 rad, and the objects end
    # within 1 cm / 0.02 rad of their goals. Before the workspaces were moved, joints
    # 2, 4 and 5 sat at their limits and the grasps slid by 1-6 cm. Measured: margin
    # 0.18 / 0.22 / 0.30 / 0.33 rad, grasp 2.4 / 0.4 / 0.1 / 0.6 mm, goal 1.5 / 4.0 /
    # 0.3 / 0.5 mm (R15 / R31 / H12 / A11).
    dem = dual_arm[name]
    res = dem.perform(cid, context_seed(0, name, cid, 0))
    robot = dem.robot
    lo, hi = robot.position_limits
    arm = [i for i, j in enumerate(robot.actuated_joints) if "finger" not in j]
    assert len(arm) == 14
    qa = res.demo.q[:, robot.actuated_q][:, arm]
    margin = float(np.minimum(qa - lo[arm], hi[arm] - qa).min())
    assert margin > 0.15, f"closest joint {margin:.3f} rad from its limit"
    assert res.grasp_error[0] < 0.005 and res.grasp_error[1] < 0.03, res.grasp_error
    assert res.goal_error[0] < 0.01 and res.goal_error[1] < 0.02, res.goal_error
    assert res.fallbacks == 0
    # Every recorded rotation (base-left, base-right, left-right) stays >= 0.5 rad away
    # from pi, where its so(3) vector would flip sign (measured at most 2.40 rad).
    rot = res.demo.poses.reshape(len(res.demo.t), 3, 6)[:, :, 3:]
    assert np.linalg.norm(rot, axis=2).max() < np.pi - 0.5


def test_grasp_and_goal_errors_measure_the_held_object(dual_arm):
    # An object placed 2 cm above its carrier pose is welded there: the hand keeps
    # tracking the plan, so the hand sits 2 cm from its grasp pose on the object all
    # along and the object ends 2 cm above its goal; both errors must read that.
    dem = dual_arm["assembly"]
    place = dem._place
    dem._place = lambda body, pose: place(
        body, pin.SE3(pose.rotation, pose.translation + np.array([0.0, 0.0, 0.02]))
    )
    try:
        res = dem.perform("A21", context_seed(0, "assembly", "A21", 0))
    finally:
        del dem._place
    assert abs(res.grasp_error[0] - 0.02) < 0.002, res.grasp_error
    assert abs(res.goal_error[0] - 0.02) < 0.002, res.goal_error


def test_unknown_ready_posture_joint_is_named():
    class Bad(type(family("assembly"))):
        posture = {"left_panda_joint9": 0.0}

    with pytest.raises(KeyError, match="left_panda_joint9"):
        Demonstrator(Bad())
