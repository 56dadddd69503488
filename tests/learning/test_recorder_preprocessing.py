import time

import numpy as np
import pinocchio as pin
import pytest

import robots
from learning.demonstration import Demonstration
from learning.preprocessing import Normalizer, continuous_poses, prepare, trim_still
from learning.recorder import Recorder, RelativeKinematics
from wbc.so3 import exp3, log3


@pytest.fixture(scope="module")
def panda():
    return robots.load("panda")


def test_relative_pose_and_twist_match_pinocchio_and_finite_differences(panda):
    """Pose of hand in base vs pin.SE3 algebra (1e-12); the twist vs central differences of
    the relative pose over h = 1e-6 s (error O(h²)+rounding/h ≈ 1e-9; bound 1e-6)."""
    kin = RelativeKinematics(panda, ["world", "base", "hand"])
    assert kin.pairs == [("world", "base"), ("world", "hand"), ("base", "hand")]
    rng = np.random.default_rng(0)
    q = panda.q0 + 0.3 * rng.normal(size=panda.nq)
    v = rng.normal(size=panda.nv)
    rel = kin.compute(q, v)
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, q)
    base = data.oMf[panda.frame_id("base")]
    hand = data.oMf[panda.frame_id("hand")]
    m = base.actInv(hand)
    assert np.abs(rel.poses[12:15] - m.translation).max() < 1e-12
    assert np.abs(rel.poses[15:18] - pin.log3(m.rotation)).max() < 1e-9
    h = 1e-6
    plus = kin.compute(pin.integrate(panda.model, q, v * h), v).poses.reshape(3, 6)
    minus = kin.compute(pin.integrate(panda.model, q, -v * h), v).poses.reshape(3, 6)
    for k in range(3):
        lin_fd = (plus[k, :3] - minus[k, :3]) / (2 * h)
        rp, rm = exp3(plus[k, 3:]), exp3(minus[k, 3:])
        omega_fd = log3(rp @ rm.T) / (2 * h)  # R_dot Rᵀ = [ω]× in the root frame
        assert np.abs(rel.twists.reshape(3, 6)[k, :3] - lin_fd).max() < 1e-6
        assert np.abs(rel.twists.reshape(3, 6)[k, 3:] - omega_fd).max() < 1e-6


def test_recorder_samples_between_start_and_stop(panda):
    """The background sampler records the source between start() and stop(); every sample
    holds the relative poses of its own q (bit-exact: same computation), time stamps
    increase strictly. No wall-clock rate is asserted (the machine is shared)."""
    clock0 = time.monotonic()

    def source():
        t = time.monotonic() - clock0
        q = panda.q0.copy()
        q[0] += 0.5 * t
        v = np.zeros(panda.nv)
        v[0] = 0.5
        return t, q, v

    rec = Recorder(panda, ["base", "hand"], source, rate_hz=200.0)
    rec.start()
    deadline = time.monotonic() + 20.0
    while rec.n_samples < 5 and time.monotonic() < deadline:
        time.sleep(0.01)
    demo = rec.stop(label="test")
    assert demo.n_samples >= 5 and np.all(np.diff(demo.t) > 0)
    assert demo.poses.shape == (demo.n_samples, 6) and demo.label == "test"
    kin = RelativeKinematics(panda, ["base", "hand"])
    for i in range(demo.n_samples):
        assert np.array_equal(kin.compute(demo.q[i], demo.v[i]).poses, demo.poses[i])
    with pytest.raises(ValueError, match="at least 2"):
        rec.start(background=False)
        rec.stop()
    rec.start(background=False)
    for _ in range(3):
        rec.sample()
    assert rec.stop().n_samples == 3


def demo_with_still_ends():
    t = np.linspace(0, 3, 301)
    s = np.clip((t - 1.0) / 1.0, 0, 1)
    angle = 2.6 + 1.2 * (10 * s**3 - 15 * s**4 + 6 * s**5)  # crosses θ = π
    axis = np.array([0.0, 0.6, 0.8])
    rot = log3(exp3(axis * angle[:, None]))
    poses = np.hstack([np.c_[s, 0 * s, 0 * s], rot])
    q = np.c_[s]
    v = np.gradient(q, t, axis=0)
    return Demonstration(
        t=t,
        q=q,
        v=v,
        frames=["a", "b"],
        poses=poses,
        twists=np.gradient(poses, t, axis=0),
        context={},
        label="x",
    )


def test_trim_resample_and_continuous_rotations():
    """Still periods (speed 0 before 1 s and after 2 s) are cut to within one sample; the
    resampled rotation crosses π without jumps (max step < 0.05 rad for a 1.2 rad sweep
    over 200 samples: 1.2/199 x the peak-to-mean speed ratio 1.875 = 0.011)."""
    demo = demo_with_still_ends()
    trimmed = trim_still(demo, 1e-3)
    assert abs(trimmed.t[0] - 1.0) <= 0.011 and abs(trimmed.t[-1] - 2.0) <= 0.011
    data = prepare([demo], n_samples=200, speed_threshold=1e-3)
    assert data.x.shape == (1, 200, 6) and data.t[0] == 0 and data.t[-1] == 1
    steps = np.linalg.norm(np.diff(data.x[0, :, 3:], axis=0), axis=1)
    assert steps.max() < 0.05
    assert np.linalg.norm(np.diff(demo.poses[:, 3:], axis=0), axis=1).max() > 5.0
    assert np.abs(continuous_poses(demo.poses)[:, :3] - demo.poses[:, :3]).max() == 0


def test_normalizer_round_trip_and_constant_columns():
    y = np.c_[np.arange(10.0), np.full(10, 3.0)]
    n = Normalizer().fit(y)
    z = n.transform(y)
    assert np.allclose(z[:, 0].std(), 1.0) and np.all(np.isfinite(z))
    assert np.abs(n.inverse_transform(z) - y).max() < 1e-12
