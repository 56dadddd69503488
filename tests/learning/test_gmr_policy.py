import numpy as np
import pytest
import sklearn.base

from learning.models.gmr_policy import GMRPolicy
from learning.preprocessing import prepare
from tests.learning.conftest import S, mae_per_context
from tests.learning.toy import SCHEMA, make_set

POS, ROT = [0, 1, 2], [3, 4, 5]


def neighbour_copy_mae(train, test, cols):
    """MAE of the best *training* context's mean trajectory against each test context:
    what a model that does not interpolate at best achieves."""
    out = []
    for g in test.context_groups():
        ref = test.x[g].mean(axis=0)
        same_cat = [
            h
            for h in train.context_groups()
            if train.contexts[h[0]]["direction"] == test.contexts[g[0]]["direction"]
        ]
        out.append(min(np.abs(train.x[h].mean(0)[:, cols] - ref[:, cols]).mean() for h in same_cat))
    return np.array(out)


@pytest.fixture(scope="module")
def time_policy(toy_train):
    return GMRPolicy(n_components=10, mode="time", context_reg=0.25).fit(toy_train, SCHEMA)


@pytest.fixture(scope="module")
def auto_policy(toy_train):
    return GMRPolicy(n_components=10).fit(toy_train, SCHEMA)


def test_time_indexed_gmr_interpolates_the_middle_context(time_policy, toy_train, toy_middle):
    """Trained on widths {0.3, 0.5} m, reproduced at the unseen 0.4 m (both directions).

    Bound: position MAE < 1 cm and < 0.5 x the MAE of the nearest training context's mean
    (~2.4 cm here: the goal moves 8 cm in x and 5 cm in z per 0.1 m of width), rotation
    MAE < 0.06 rad and < 0.5 x its neighbour value. Half the neighbour error can only be
    reached by interpolating; 1 cm is ~2x the measured 5-6 mm (demonstration deviations
    are 4 mm / 10 mrad, so the mean of 10 demos is itself uncertain by ~1-2 mm)."""
    pos = mae_per_context(time_policy, toy_middle, POS)
    rot = mae_per_context(time_policy, toy_middle, ROT)
    assert np.all(pos < 0.01)
    assert np.all(pos < 0.5 * neighbour_copy_mae(toy_train, toy_middle, POS))
    assert np.all(rot < 0.06)
    assert np.all(rot < 0.5 * neighbour_copy_mae(toy_train, toy_middle, ROT))


def test_autonomous_gmr_interpolates_the_middle_context(toy_train, toy_middle):
    """Algorithm 1 (autonomous, p(v | x, κ)) at the unseen width 0.4 m, started at the mean
    start of its demonstrations; same bounds as the time-indexed test (position < 1 cm and
    < 0.5 x the nearest training context; rotation < 0.06 rad and < 0.5 x; measured
    1.5-3 mm / 0.007-0.01 rad).

    K = 6 for 2 directions: each phase-localized component must cover both demonstrated
    widths to hold the x-κ covariance that interpolates (with K = 10 most components
    specialize on one width and the reproduction follows the nearer training context,
    ~2 cm off). Leave-one-context-out selection cannot choose K here, since holding out
    one of two widths leaves nothing to interpolate between."""
    policy = GMRPolicy(n_components=6, phase_weight=6.0).fit(toy_train, SCHEMA)
    pos = mae_per_context(policy, toy_middle, POS)
    rot = mae_per_context(policy, toy_middle, ROT)
    assert np.all(pos < 0.01)
    assert np.all(pos < 0.5 * neighbour_copy_mae(toy_train, toy_middle, POS))
    assert np.all(rot < 0.06)
    assert np.all(rot < 0.5 * neighbour_copy_mae(toy_train, toy_middle, ROT))


def test_autonomous_gmr_adapts_to_new_starts(auto_policy, toy_train):
    """Algorithm 1 on the training contexts from start poses it has not seen (12 new
    demonstrations, start spread 3 cm / 0.05 rad). Bounds, averaged over them: position
    MAE < 1.5 cm (measured ~9 mm; the start offsets alone are 3 cm per axis), and below
    the MAE of the context's demonstrated mean trajectory (~13 mm), which ignores the
    start: integrating from x0 must use the start; rotation MAE < 0.1 rad (measured ~0.05)."""
    demos = prepare(
        make_set([0.3, 0.5], per_context=3, seed=7), SCHEMA, n_samples=S, speed_threshold=None
    )
    pos, rot, base = [], [], []
    for i in range(demos.n_demos):
        rep = auto_policy.reproduce(demos.contexts[i], x0=demos.x[i, 0])
        assert rep.x.shape == (S, 6)
        pos.append(np.abs(rep.x[:, POS] - demos.x[i][:, POS]).mean())
        rot.append(np.abs(rep.x[:, ROT] - demos.x[i][:, ROT]).mean())
        g = [
            h
            for h in toy_train.context_groups()
            if np.allclose(toy_train.kappa[h[0]], demos.kappa[i])
        ][0]
        base.append(np.abs(toy_train.x[g].mean(0)[:, POS] - demos.x[i][:, POS]).mean())
    assert np.mean(pos) < 0.015
    assert np.mean(pos) < np.mean(base)
    assert np.mean(rot) < 0.1


def test_rollout_past_the_horizon_stops_at_the_goal_and_stays_bounded(auto_policy, toy_train):
    """5x the demonstrated horizon: the end lies within 1 % of the workspace size (the
    diagonal of the demonstrations' bounding box) of the demonstrated mean goal, and no
    sample leaves the box scaled 1.5x about its center."""
    lo = toy_train.x.reshape(-1, 6).min(axis=0)
    hi = toy_train.x.reshape(-1, 6).max(axis=0)
    size = np.linalg.norm(hi - lo)
    center, half = (hi + lo) / 2, 0.75 * (hi - lo)
    for g in toy_train.context_groups():
        goal = toy_train.x[g, -1].mean(axis=0)
        for i in g[:3]:
            rep = auto_policy.rollout(toy_train.x[i, 0], toy_train.contexts[i], n_steps=5 * (S - 1))
            assert rep.x.shape == (5 * (S - 1) + 1, 6)
            assert np.linalg.norm(rep.x[-1] - goal) < 0.01 * size
            assert np.all(np.abs(rep.x - center) <= half)
            assert 0 <= rep.reached < 5 * (S - 1)
            assert np.all(rep.v[rep.reached :] == 0)


def test_fit_arrays_on_plain_2d_data_without_context():
    """Five 2-D curves into the origin (LASA-like). From an unseen start the rollout ends
    within 1 % of the workspace size of the goal (attractor) after 3x the horizon."""
    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, 80)
    xs, vs = [], []
    for _ in range(5):
        start = np.array([-1.0, 0.6]) + rng.normal(0, 0.05, 2)
        h = 10 * s**3 - 15 * s**4 + 6 * s**5
        x = (1 - h)[:, None] * start + np.c_[np.zeros_like(s), 0.3 * np.sin(np.pi * h)]
        xs.append(x)
        vs.append(np.gradient(x, s[1] - s[0], axis=0))
    pol = GMRPolicy(n_components=8).fit_arrays(np.vstack(xs), np.vstack(vs), lengths=[80] * 5)
    assert abs(pol.dt_ - 1 / 79) < 1e-3 / 79  # least-squares Δt of Δx ≈ vΔt
    rep = pol.rollout(np.array([-0.97, 0.62]), n_steps=3 * 79)
    assert rep.x.shape == (3 * 79 + 1, 2) and rep.priorities.shape == (3 * 79 + 1, 2)
    assert np.linalg.norm(rep.x[-1]) < 0.01 * np.linalg.norm([1.1, 0.9])
    assert np.all((rep.priorities >= 0) & (rep.priorities <= 1))


def test_fit_arrays_in_60_dimensions_with_context():
    """60 constraint variables + 3 context dims: shapes and finiteness of a rollout."""
    rng = np.random.default_rng(1)
    s = np.linspace(0, 1, 40)
    xs, vs, ks = [], [], []
    for d in range(6):
        k = np.r_[0.3 + 0.1 * (d % 3), np.eye(2)[d % 2]]
        goal = rng.normal(0, 0.1, 60) + k[0]
        x = np.outer(s, goal) + 0.01 * rng.normal(size=(40, 60))
        xs.append(x)
        vs.append(np.gradient(x, s, axis=0))
        ks.append(np.tile(k, (40, 1)))
    pol = GMRPolicy(n_components=4, max_iter=50).fit_arrays(
        np.vstack(xs), np.vstack(vs), np.vstack(ks), lengths=[40] * 6, dt=1 / 39
    )
    rep = pol.rollout(xs[0][0], ks[0][0])
    assert rep.x.shape == (40, 60) and np.all(np.isfinite(rep.x))
    assert np.all(np.isfinite(rep.priorities))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(x=np.full((10, 2), np.nan), v=np.zeros((10, 2))), "x"),
        (dict(x=np.zeros((10, 2)), v=np.zeros((10, 3))), "v"),
        (dict(x=np.zeros((10, 2)), v=np.zeros((10, 2)), context=np.zeros((9, 1))), "context"),
        (dict(x=np.zeros((10, 2)), v=np.zeros((10, 2)), lengths=[5, 4]), "lengths"),
        (dict(x=np.zeros((10, 2)), v=np.zeros((10, 2))), "dt"),
    ],
)
def test_fit_arrays_rejects_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=field):
        GMRPolicy(n_components=2).fit_arrays(**kwargs)


def test_rollout_rejects_bad_input(auto_policy):
    with pytest.raises(ValueError, match="x0"):
        auto_policy.rollout(np.zeros(5), {"width": 0.3, "direction": "cw"})
    with pytest.raises(ValueError, match="width"):
        auto_policy.rollout(np.zeros(6), {"width": 3.0, "direction": "cw"})
    with pytest.raises(ValueError, match="context"):
        auto_policy.rollout(np.zeros(6), None)


def test_scikit_learn_style_surface(auto_policy):
    params = auto_policy.get_params()
    assert params["n_components"] == 10 and "reg_covar" in params
    clone = sklearn.base.clone(auto_policy)
    assert clone.get_params() == params and not hasattr(clone, "mixture_")
    with pytest.raises(ValueError, match="n_widgets"):
        clone.set_params(n_widgets=3)
    with pytest.raises(RuntimeError, match="not fitted"):
        clone.rollout(np.zeros(6), {"width": 0.3, "direction": "cw"})


def test_online_stepper_equals_the_rollout(auto_policy, toy_train):
    """Driving the stepper by hand with the same Euler update reproduces rollout() exactly
    (same operations in the same order)."""
    ctx = toy_train.contexts[0]
    rep = auto_policy.rollout(toy_train.x[0, 0], ctx, n_steps=150)
    st = auto_policy.stepper(ctx)
    x = toy_train.x[0, 0].copy()
    for k in range(min(rep.reached if rep.reached >= 0 else 150, 150)):
        v, var, at_goal = st.step(x, k * st.dt)
        assert np.array_equal(v, rep.v[k]) and np.array_equal(var, rep.variance[k])
        x = x + v * st.dt
    assert np.array_equal(st.goal, rep.goal)


def _two_pairs(data):
    """The toy set as two frame pairs: the tool pose and a mirrored copy (y, rx, rz negated)."""
    import dataclasses

    flip = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    return dataclasses.replace(
        data,
        x=np.concatenate([data.x, data.x * flip], axis=2),
        v=np.concatenate([data.v, data.v * flip], axis=2),
        twists=np.concatenate([data.twists, data.twists * flip], axis=2),
        names=[*data.names, *(f"mirror-{n}" for n in data.names)],
    )


def _block(data, b):
    import dataclasses

    sl = slice(6 * b, 6 * b + 6)
    return dataclasses.replace(
        data,
        x=data.x[:, :, sl],
        v=data.v[:, :, sl],
        twists=data.twists[:, :, sl],
        names=data.names[sl],
    )


@pytest.fixture(scope="module")
def pair_setup(toy_train):
    data = _two_pairs(toy_train)
    params = dict(n_components=6, phase_input=True, reg_covar=0.3)
    pair = GMRPolicy(factorize="pair", **params).fit_set(data)
    blocks = [GMRPolicy(**params).fit_set(_block(data, b)) for b in range(2)]
    return data, pair, blocks


def test_pair_factorization_is_one_policy_per_frame_pair(pair_setup):
    """factorize="pair" equals independently fitted policies on each block of six
    variables: velocities (to 1e-12), the goal, and the reproduction (to 1e-12) until the
    first block stops at its goal (the factorized one stops when all blocks are there)."""
    data, pair, blocks = pair_setup
    kappa = data.kappa[0]
    for k in (0, 30, 60, 99):
        x, t = data.x[3, k], data.t[k]
        v = pair.velocity(x, kappa, t)
        ref = np.r_[blocks[0].velocity(x[:6], kappa, t), blocks[1].velocity(x[6:], kappa, t)]
        assert np.allclose(v, ref, rtol=0, atol=1e-12)
    rep = pair.reproduce(kappa, x0=data.x[3, 0])
    parts = [blocks[b].reproduce(kappa, x0=data.x[3, 0, 6 * b : 6 * b + 6]) for b in range(2)]
    stop = min(p.reached if p.reached >= 0 else len(p.x) for p in parts)
    assert stop > len(rep.x) // 2
    both = np.hstack([p.x for p in parts])
    assert np.allclose(rep.x[: stop + 1], both[: stop + 1], rtol=0, atol=1e-12)
    assert np.allclose(
        rep.variance[:stop], np.hstack([p.variance for p in parts])[:stop], rtol=0, atol=1e-12
    )
    assert np.allclose(rep.goal, np.r_[parts[0].goal, parts[1].goal], rtol=0, atol=1e-12)
    assert pair.n_active_ == sum(b.n_active_ for b in blocks)


def test_pair_policy_state_round_trip(pair_setup, tmp_path):
    """get_state / set_state of a factorized policy, and a model file written and read
    back, reproduce bit for bit."""
    from learning import persistence

    data, pair, _ = pair_setup
    arrays, meta = pair.get_state()
    assert len(meta["parts"]) == 2 and not any(k.startswith("mixture.") for k in arrays)
    copy = GMRPolicy(**pair.get_params()).set_state(arrays, meta)
    loaded = persistence.load(persistence.save(pair, tmp_path / "pair.npz"))
    assert loaded.factorize == "pair" and loaded.phase_input
    a = pair.reproduce(data.kappa[-1], x0=data.x[-1, 0])
    for other in (copy, loaded):
        b = other.reproduce(data.kappa[-1], x0=data.x[-1, 0])
        assert np.array_equal(a.x, b.x) and np.array_equal(a.variance, b.variance)


def test_phase_input_stepper_equals_the_direct_regression(pair_setup):
    """With phase_input the stepper's folded matrices give E[v | t, x, κ] of the conditioner
    (before the attractor blends in, inside the box, unsaturated): equal to 1e-10."""
    data, _, blocks = pair_setup
    policy = blocks[0]
    kappa = data.kappa[0]
    st = policy.stepper(kappa)
    checked = 0
    for k in range(0, 70, 7):
        x, t = data.x[0, k, :6], data.t[k]
        v, _, _ = st.step(x, t)
        ref = policy.velocity(x, kappa, t)
        if np.all(np.abs(ref) < policy.speed_limit_):
            assert np.allclose(v, ref, rtol=0, atol=1e-10)
            checked += 1
    assert checked >= 5


def test_pair_factorization_rejects_bad_layouts(toy_train):
    with pytest.raises(ValueError, match="factorize"):
        GMRPolicy(factorize="pair").fit_set(toy_train)  # a single frame pair
    with pytest.raises(ValueError, match="factorize"):
        GMRPolicy(factorize="blocks").fit_set(toy_train)
    with pytest.raises(ValueError, match="factorize"):
        GMRPolicy(factorize="pair", mode="time").fit_set(_two_pairs(toy_train))
