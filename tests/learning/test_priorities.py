import numpy as np
import pytest

from learning.demonstration import Demonstration
from learning.models.base import (
    pose_quantities,
    priorities_from_variance,
    reference_variance,
)
from learning.models.gmr_policy import GMRPolicy
from learning.models.promp import ProMPPolicy
from learning.preprocessing import prepare


def test_priorities_eq_4_10_properties():
    """w ∈ [0, 1]; w = 0 exactly where σ² is largest, w = 1 − σ²_min/σ̄² where smallest
    (≥ 0.999 here, σ²_min/σ̄² = 1e-3); per-sample normalization gives 0 in every row."""
    rng = np.random.default_rng(0)
    var = rng.uniform(1e-3, 1.0, (50, 18))
    var[7, 3] = 1.0
    var[11, 5] = 1e-3
    w = priorities_from_variance(var)
    assert np.all((w >= 0) & (w <= 1))
    assert w[7, 3] == 0.0 and w.min() == 0.0
    assert w[11, 5] == w.max() and w[11, 5] >= 0.999
    assert np.allclose(w, 1 - var / var.max(), atol=1e-15)
    rows = priorities_from_variance(var, per_sample=True)
    assert np.all(rows.min(axis=1) == 0.0)
    assert np.all(priorities_from_variance(np.zeros((3, 4))) == 1.0)


def test_priorities_per_quantity_do_not_depend_on_units():
    """(4.10) per quantity: positions in m or cm give the same priorities, and a large
    rotation variance (rad²) no longer flattens the position priorities to ~1."""
    rng = np.random.default_rng(1)
    var = rng.uniform(1e-6, 1e-3, (40, 18))  # positions: up to (3 cm)²
    q = pose_quantities(18)
    assert q.tolist() == [0, 0, 0, 1, 1, 1] * 3 and pose_quantities(7) is None
    var[:, q == 1] *= 50.0  # rotations: up to (0.22 rad)²
    w = priorities_from_variance(var, q)
    cm = var.copy()
    cm[:, q == 0] *= 1e4  # the same positions in cm²
    assert np.allclose(priorities_from_variance(cm, q), w, atol=1e-12)
    # per quantity, the largest variance of each gets exactly 0, the rest 1 − σ²/σ̄²_q
    for label in (0, 1):
        sel = q == label
        assert w[:, sel].min() == 0.0
        assert np.allclose(w[:, sel], 1 - var[:, sel] / var[:, sel].max(), atol=1e-15)
    # over all variables σ̄² ≈ 50·1e-3 (a rotation): every position priority ≈ 0.98
    assert priorities_from_variance(var)[:, q == 0].min() > 0.97
    # per sample: every row has a 0 in each quantity
    rows = priorities_from_variance(var, q, per_sample=True)
    assert np.all(rows[:, q == 0].min(axis=1) == 0) and np.all(rows[:, q == 1].min(axis=1) == 0)


def test_reference_variance_shared_by_contexts():
    """σ̄² shared by two reproductions: the quiet one keeps high priorities, the other
    one's largest variance gets 0; each normalized alone, both would reach 0."""
    q = pose_quantities(6)
    quiet = np.full((10, 6), 1e-4)
    quiet[:, 3] = 2e-4
    loud = quiet.copy()
    loud[5:, 3] = np.linspace(2e-4, 4e-2, 5)
    ref = reference_variance([quiet, loud], q)
    assert np.allclose(ref, [1e-4] * 3 + [4e-2] * 3)
    w_quiet = priorities_from_variance(quiet, q, reference=ref)
    w_loud = priorities_from_variance(loud, q, reference=ref)
    assert w_quiet[:, 3].min() == pytest.approx(1 - 2e-4 / 4e-2)
    assert w_loud[-1, 3] == 0.0
    assert priorities_from_variance(quiet, q)[:, 3].min() == 0.0
    with pytest.raises(ValueError, match="reference"):
        priorities_from_variance(quiet, q, reference=-1.0)
    with pytest.raises(ValueError, match="quantities"):
        reference_variance(quiet, q[:4])


def held_object_demos(n=10, s=80, seed=0):
    """Frames base, left, right; both hands carry a rigid object: the left-right relative
    pose is constant (0.3 m apart) up to 0.3 mm noise, the hands start from poses spread by
    8 cm and end at the same place (fig. 4.9a)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2.0, s)
    h = (10 * (t / 2) ** 3 - 15 * (t / 2) ** 4 + 6 * (t / 2) ** 5)[:, None]
    demos = []
    for _ in range(n):
        start = np.array([0.5, 0.0, 0.3]) + rng.normal(0, 0.08, 3)
        goal = np.array([0.6, 0.1, 0.5])
        left = start + h * (goal - start) + 0.002 * rng.normal(size=(s, 3))
        offset = np.array([0.0, -0.3, 0.0])
        right = left + offset + 0.0003 * rng.normal(size=(s, 3))
        rel = right - left
        rot = 0.001 * rng.normal(size=(s, 3, 3))
        poses = np.hstack([left, rot[:, 0], right, rot[:, 1], rel, rot[:, 2]])
        v = np.gradient(poses, t, axis=0)
        demos.append(
            Demonstration(
                t=t,
                q=poses[:, :3],
                v=v[:, :3],
                frames=["base", "left", "right"],
                poses=poses,
                twists=v,
            )
        )
    return demos


@pytest.fixture(scope="module")
def held():
    return prepare(held_object_demos(), n_samples=80, speed_threshold=None)


@pytest.mark.parametrize(
    "model",
    [
        GMRPolicy(n_components=6),
        GMRPolicy(n_components=6, mode="time"),
        ProMPPolicy(n_components=1),
    ],
    ids=["gmr-autonomous", "gmr-time", "promp"],
)
def test_held_object_priority_high_throughout_moving_pair_rises(model, held):
    """Fig. 4.9a. Position priorities of left-right (constant pair): ≥ 0.95 all along (its
    variance is ~(0.3 mm)², against (8 cm)² for the start spread). Base-left and
    base-right x/y/z, averaged over the three axes: < 0.6 during the first 10 % (the
    start spread sets σ̄²; the axis with the largest sample spread gets 0, the others
    stay below 1 by the sampling scatter of 10 starts, ±45 % in variance), and > 0.9 on
    every axis in the last 10 % (all hands end at the same pose, within 2 mm)."""
    model.fit(held)
    rep = model.reproduce(None, x0=held.x[:, 0].mean(axis=0))
    w = rep.priorities
    n = len(w)
    assert np.all((w >= 0) & (w <= 1))
    assert np.all(w[:, 12:15] >= 0.95)
    for pair in (slice(0, 3), slice(6, 9)):
        assert w[: n // 10, pair].mean() < 0.6
        assert np.all(w[-n // 10 :, pair] > 0.9)
