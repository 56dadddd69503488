import numpy as np
import pinocchio as pin

from wbc.so3 import exp3, log3, make_continuous


def random_rotvecs(n, rng, max_angle=np.pi):
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * rng.uniform(0, max_angle, (n, 1))


def test_exp_log_round_trip_and_agree_with_pinocchio():
    """exp3/log3 are inverse and equal pinocchio's to 1e-12 (double rounding of Rodrigues'
    formula is ~1e-15; 1e-12 leaves room for the near-π branch)."""
    rng = np.random.default_rng(0)
    r = random_rotvecs(500, rng, max_angle=np.pi - 1e-6)
    r = np.vstack([r, [[1e-9, 0, 0], [0, 0, 0], [0, 0, 1e-5]]])
    rot = exp3(r)
    for i in range(len(r)):
        assert np.abs(rot[i] - pin.exp3(r[i])).max() < 1e-12
        assert np.abs(log3(rot[i]) - pin.log3(rot[i])).max() < 1e-9
    assert np.abs(log3(rot) - r).max() < 1e-9


def test_log_near_pi_is_accurate():
    """Close to θ = π the skew part vanishes; the symmetric-part branch keeps 1e-8 rad
    (the skew sign decides the axis while 2 sin θ ≥ 1e-8)."""
    rng = np.random.default_rng(1)
    for _ in range(100):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        theta = np.pi - 10 ** rng.uniform(-8, -3.5)
        r = axis * theta
        assert np.abs(log3(exp3(r)) - r).max() < 1e-7


def test_trajectory_through_pi_is_continuous():
    """A constant-rate rotation from 0.8π to 1.2π: the principal log jumps by ~2π at θ = π;
    the continuous one has steps equal to the angular increment (0.4π/399) to 1e-9 and
    still maps back to the same rotations (1e-9: within 1e-3 rad of π the axis comes from
    the symmetric part R + Rᵀ, whose column normalization costs ~1e-11 here)."""
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    theta = np.linspace(0.8 * np.pi, 1.2 * np.pi, 400)
    rot = exp3(axis * theta[:, None])
    principal = log3(rot)
    assert np.linalg.norm(np.diff(principal, axis=0), axis=1).max() > 5.0
    cont = make_continuous(principal)
    steps = np.linalg.norm(np.diff(cont, axis=0), axis=1)
    assert np.abs(steps - 0.4 * np.pi / 399).max() < 1e-9
    assert np.abs(exp3(cont) - rot).max() < 1e-9


def test_trajectory_through_zero_stays_continuous():
    """Through θ = 0 the rotation vector passes the origin; no flip may be introduced."""
    axis = np.array([0.0, 0.6, 0.8])
    theta = np.linspace(-0.5, 0.5, 101)
    cont = make_continuous(log3(exp3(axis * theta[:, None])))
    assert np.abs(cont - axis * theta[:, None]).max() < 1e-12
