"""Controllers against their equations (2.17-2.22, 5.1-5.3) and input validation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc.controllers import (
    CartesianPositionController,
    JointLimitAvoidance,
    JointPositionController,
    PlanarPotentialField,
    RadialPotentialField,
    sigmoid,
)


def test_cartesian_pd_velocity_and_saturation():
    R = pin.utils.rpyToMatrix(0.1, -0.2, 0.3)
    ref = pin.SE3(R, np.array([0.3, 0.1, 0.5]))
    pose = pin.SE3(np.eye(3), np.array([0.25, 0.1, 0.45]))
    kp = np.array([1, 2, 3, 4, 5, 6.0])
    c = CartesianPositionController(kp=kp)
    ff = np.array([0.01, 0, 0, 0, 0, 0.02])
    u = c.compute(ref, pose, ff)
    e = np.concatenate([[0.05, 0.0, 0.05], pin.log3(R)])
    assert np.abs(u - (ff + kp * e)).max() < 1e-14
    # the rotation error turns the actual frame into the reference in one unit of time
    assert np.abs(pin.exp3(c.error[3:]) @ pose.rotation - R).max() < 1e-12
    sat = CartesianPositionController(kp=kp, max_output=0.1)
    us = sat.compute(ref, pose, ff)
    assert np.abs(us).max() == pytest.approx(0.1)
    assert np.abs(us / np.linalg.norm(us) - u / np.linalg.norm(u)).max() < 1e-12  # direction kept


def test_cartesian_pd_acceleration_2_21():
    ref = pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.0]))
    pose = pin.SE3.Identity()
    c = CartesianPositionController(kp=4.0, kd=2.0)
    twist, vr, ar = np.full(6, 0.1), np.full(6, 0.05), np.full(6, 0.01)
    u = c.compute_acceleration(ref, pose, twist, vr, ar)
    e = np.array([0.1, 0, 0, 0, 0, 0])
    assert np.abs(u - (ar + 2.0 * (vr - twist) + 4.0 * e)).max() < 1e-15


def test_joint_pd_2_18_and_2_22():
    c = JointPositionController(3, kp=[1, 2, 3], kd=[0.5, 0.5, 0.5])
    qr, q, qd, qdr = np.array([1.0, 2, 3]), np.zeros(3), np.ones(3), np.full(3, 2.0)
    assert np.abs(c.compute(qr, q, qdr) - (qdr + [1, 4, 9])).max() == 0
    assert (
        np.abs(
            c.compute_acceleration(qr, q, qd, qdr, np.ones(3))
            - (1 + 0.5 * (qdr - qd) + np.array([1, 4, 9]))
        ).max()
        == 0
    )


def test_sigmoid_5_2():
    d0 = 0.4
    assert sigmoid(0.0, d0) == pytest.approx(1 / (1 + np.exp(-6)))
    assert sigmoid(d0, d0) == pytest.approx(1 / (1 + np.exp(6)))
    assert sigmoid(d0 / 2, d0) == pytest.approx(0.5)
    d = np.linspace(-0.2, 0.6, 50)
    assert (np.diff(sigmoid(d, d0)) < 0).all()


def test_joint_limit_avoidance_2_20():
    c = JointLimitAvoidance([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], kp=2.0, influence_distance=0.2)
    u = c.compute(np.array([0.95, -0.9, 0.0]))
    assert u[0] == pytest.approx(-2.0 * sigmoid(0.05, 0.2))  # pushed down from the upper limit
    assert u[1] == pytest.approx(2.0 * sigmoid(0.1, 0.2))  # pushed up from the lower limit
    assert u[2] == 0.0
    assert np.abs(c.activation - [0.75, 0.5, 0.0]).max() < 1e-12  # (d0 - d)/d0
    u = c.compute(np.array([1.1, -1.3, 0.0]))  # beyond the limits: still pushes back, bounded
    assert u[0] < 0 and u[1] > 0 and np.abs(u).max() <= 2.0
    assert (c.activation[:2] == 1.0).all()


def test_radial_potential_field_5_1_and_activation_5_3():
    f = RadialPotentialField(kp=3.0, influence_distance=0.5, max_output=10.0)
    p0 = np.array([0.0, 0.0, 1.0])
    p = p0 + np.array([0.3, 0.0, 0.4]) * 0.5  # d = 0.25
    u = f.compute(p, p0)
    assert np.abs(u[:3] - 3.0 * np.array([0.6, 0.0, 0.8]) * sigmoid(0.25, 0.5)).max() < 1e-14
    assert (u[3:] == 0).all()
    assert f.activation == pytest.approx(0.5)
    assert (f.compute(p0 + [0.6, 0, 0], p0) == 0).all() and f.activation == 0.0
    sat = RadialPotentialField(kp=3.0, influence_distance=0.5, max_output=0.1)
    assert np.abs(sat.compute(p, p0)[:3]).max() == pytest.approx(0.1)


def test_planar_potential_field():
    f = PlanarPotentialField(kp=1.0, influence_distance=0.2)
    u = f.compute(np.array([0.0, 0.0, 0.05]), np.zeros(3), np.array([0.0, 0.0, 2.0]))
    assert np.abs(u - [0, 0, sigmoid(0.05, 0.2), 0, 0, 0]).max() < 1e-15
    assert f.activation == pytest.approx(0.75)
    assert (f.compute(np.array([5.0, 1.0, 0.3]), np.zeros(3), np.array([0, 0, 1.0])) == 0).all()


def test_bad_gains_name_the_field():
    with pytest.raises(ValueError, match="kp must be non-negative"):
        CartesianPositionController(kp=-1.0)
    with pytest.raises(ValueError, match="kd must have length 6"):
        CartesianPositionController(kd=[1.0, 2.0])
    with pytest.raises(ValueError, match="max_output must be positive"):
        CartesianPositionController(max_output=0.0)
    with pytest.raises(ValueError, match="kp must not be NaN"):
        JointPositionController(2, kp=[np.nan, 1.0])
    with pytest.raises(ValueError, match="influence_distance"):
        JointLimitAvoidance([0.0], [1.0], influence_distance=-0.1)
    with pytest.raises(ValueError, match="upper must exceed lower"):
        JointLimitAvoidance([1.0], [0.0])
    with pytest.raises(ValueError, match="influence_distance"):
        RadialPotentialField(influence_distance=0.0)
    with pytest.raises(ValueError, match="normal"):
        PlanarPotentialField().compute(np.zeros(3), np.zeros(3), np.zeros(3))


def test_max_output_assigned_after_construction_saturates():
    from wbc.controllers import CartesianPositionController

    c = CartesianPositionController(kp=1.0)
    u = c.saturate(np.array([3.0, 0.0, 0.0, 0.0, 4.0, 0.0]))
    assert np.linalg.norm(u) == 5.0  # unbounded
    c.max_output = 0.5
    u = c.saturate(np.array([3.0, 0.0, 0.0, 0.0, 4.0, 0.0]))
    np.testing.assert_allclose(u, [0.375, 0, 0, 0, 0.5, 0])  # scaled, direction kept
    with pytest.raises(ValueError, match="max_output"):
        c.max_output = -1.0


def test_scene_registry_holds_every_scene_without_an_import_cycle():
    import subprocess
    import sys

    from wbc.scenes import SCENES
    from wbc.spec import SCENE_LEVELS

    assert set(SCENES) == set(SCENE_LEVELS)
    assert {name: cls.level for name, cls in SCENES.items()} == SCENE_LEVELS
    assert SCENES["actuation_tsid"].__name__ == "ActuationTSIDScene"
    # either package first, in a fresh interpreter: no cycle to hide
    for first, second in (("wbc.actuation", "wbc.scenes"), ("wbc.scenes", "wbc.actuation")):
        code = f"import {first}, {second}; print(sorted({second.split('.')[0]}.scenes.SCENES))"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        assert "actuation_velocity" in out.stdout
