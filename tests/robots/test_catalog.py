"""Robot catalog: pinocchio and MuJoCo agree, the mesh cache works, bad input is caught."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import robots
from robots import meshes
from robots.agreement import pin_mujoco_agreement, random_configuration

NAMES = ["panda", "dual_panda", "g1"]
#: robots added by spec files only (robots/specs)
NEW = ["ur5", "so_arm", "talos", "dual_ur5"]


def test_names_and_summary():
    assert set(NAMES) <= set(robots.names())
    with pytest.raises(KeyError, match="known robots: .*dual_panda.*g1.*panda"):
        robots.load("pandaa")


@pytest.mark.parametrize(
    "name, n_actuated, frames",
    [
        ("panda", 9, {"world", "base", "hand"}),
        ("dual_panda", 18, {"world", "base", "left_hand", "right_hand"}),
        ("g1", 29, {"pelvis", "torso", "left_foot", "right_foot", "left_hand", "right_hand"}),
    ],
)
def test_catalog_contents(robot_cache, name, n_actuated, frames):
    robot = robot_cache(name)
    assert len(robot.actuated_joints) == n_actuated
    assert frames <= set(robot.frames)
    assert robot.mj_model.nv == robot.nv
    assert robot.mj_model.nu == 2 * n_actuated  # one torque motor and one servo per joint
    lo, hi = robot.position_limits
    assert np.all(lo < hi) and np.all(robot.effort_limit > 0) and np.all(robot.velocity_limit > 0)
    assert np.all(robot.q0[robot.actuated_q] >= lo) and np.all(robot.q0[robot.actuated_q] <= hi)
    for frame in frames:
        robot.frame_id(frame)
    with pytest.raises(KeyError, match="task frames"):
        robot.frame_id("nose")


def test_dual_panda_arm_dof(dual_panda):
    arm = [j for j in dual_panda.actuated_joints if "finger" not in j]
    assert len(arm) == 14


@pytest.mark.parametrize("name", NAMES + NEW)
def test_frame_poses_and_jacobians_agree(robot_cache, name):
    """Site poses and 6×nv Jacobians (world-aligned) agree to 1e-6 in 20 random states."""
    robot = robot_cache(name)
    worst_pose, worst_jac = pin_mujoco_agreement(robot, n=20, seed=7)
    assert worst_pose < 1e-6
    assert worst_jac < 1e-6


def test_agreement_sees_a_displaced_site(robot_cache):
    """A (1, 1, 1) mm offset of MuJoCo's hand site shows as a 1-1.73 mm pose difference."""
    robot = robot_cache("panda")
    mj_model = robot.mj_model.__copy__()
    mj_model.site_pos[robot.mj_site_id("hand")] += [1e-3, 1e-3, 1e-3]
    worst_pose, _ = pin_mujoco_agreement(replace(robot, mj_model=mj_model), n=3)
    assert 1e-3 <= worst_pose < 1e-3 * 3**0.5 + 1e-6


@pytest.mark.parametrize("name", ["panda", "dual_panda", "ur5", "so_arm", "dual_ur5"])
def test_inverse_dynamics_agree(robot_cache, name):
    """RNEA (with armature) + joint damping equals mj_inverse to 1e-5 (constraints off)."""
    robot = robot_cache(name)
    model, data = robot.model, robot.model.createData()
    mj_model = robot.mj_model.__copy__()
    mj_model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    mj_model.body_gravcomp[:] = 0.0
    mj_data = mujoco.MjData(mj_model)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(20):
        q = random_configuration(robot, rng)
        v, a = rng.normal(size=robot.nv), rng.normal(size=robot.nv)
        mj_data.qpos[:], mj_data.qvel[:], mj_data.qacc[:] = q, v, a
        mujoco.mj_inverse(mj_model, mj_data)
        tau = pin.rnea(model, data, q, v, a) + model.damping * v
        worst = max(worst, np.abs(tau - mj_data.qfrc_inverse).max())
    assert worst < 1e-5


def test_floating_base_conversions_round_trip(g1):
    rng = np.random.default_rng(1)
    q = random_configuration(g1, rng)
    v = rng.normal(size=g1.nv)
    np.testing.assert_allclose(g1.q_from_mj(g1.q_to_mj(q)), q, atol=1e-12)
    np.testing.assert_allclose(g1.v_from_mj(q, g1.v_to_mj(q, v)), v, atol=1e-12)
    assert g1.q_to_mj(q)[3] == pytest.approx(q[6])  # MuJoCo stores w first


def test_mesh_cache_is_reused_and_rebuilt(tmp_path):
    cache = tmp_path / "cache"
    before = meshes.conversions
    robots.load("panda", cache_dir=cache)
    converted = meshes.conversions - before
    assert converted >= 10  # panda has 10 DAE visual meshes
    stls = sorted(cache.glob("*.stl"))
    assert len(stls) == converted and all(meshes.stl_is_complete(p) for p in stls)

    robots.load("panda", cache_dir=cache)
    assert meshes.conversions - before == converted  # second load converted nothing

    # a truncated STL is detected and rebuilt, never handed to MuJoCo
    victim = stls[0]
    victim.write_bytes(victim.read_bytes()[:200])
    robot = robots.load("panda", cache_dir=cache)
    assert meshes.conversions - before == converted + 1
    assert meshes.stl_is_complete(victim)
    assert robot.mj_model.nmesh > 0

    # deleting the whole cache folder works too
    for p in cache.iterdir():
        p.unlink()
    cache.rmdir()
    robots.load("panda", cache_dir=cache)
    assert meshes.conversions - before == 2 * converted + 1


def test_broken_mesh_source_gives_clear_error(tmp_path):
    bad = tmp_path / "broken.dae"
    bad.write_text("<COLLADA>not a mesh")
    with pytest.raises(ValueError, match="broken.dae"):
        meshes.converted_stl(bad, tmp_path / "cache")
    with pytest.raises(FileNotFoundError):
        meshes.converted_stl(tmp_path / "missing.dae", tmp_path / "cache")


def test_viewer_urdf_matches_pinocchio(panda):
    """The viser/yourdfpy description puts the hand where pinocchio does (1e-9)."""
    urdf = panda.urdf
    assert set(urdf.actuated_joint_names) == set(panda.actuated_joints) - {"panda_finger_joint2"}
    rng = np.random.default_rng(5)
    q = random_configuration(panda, rng)
    cfg = {
        j: q[panda.model.joints[panda.model.getJointId(j)].idx_q] for j in urdf.actuated_joint_names
    }
    urdf.update_cfg(cfg)
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, q)
    T = urdf.get_transform("panda_hand_tcp", "panda_link0")
    np.testing.assert_allclose(T[:3, 3], data.oMf[panda.frame_id("hand")].translation, atol=1e-9)
    assert any(str(g.geometry.mesh.filename).endswith(".dae") for g in urdf.robot.links[0].visuals)
