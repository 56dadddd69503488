"""``wbc-studio bench gmr``: DP-GMM fit and GMR reproduction steps against ``gmr``.

Model: 18 constraint variables (3 frame pairs) + 4 context dimensions, a
GMRPolicy fitted on generated demonstrations with K = 10 and K = 50 components
(pruning off, so all K stay). Cases:

- ``step-K10`` / ``step-K50``: one reproduction step of Algorithm 1 with
  priorities (velocity from p(v | x, κ), pose variances from p(x | v, κ)).
  ``gmr``: the same two conditionings with ``gmr.GMM.condition`` on the same
  mixture, plus the collapse (4.9).
- ``200-steps-K50``: a 200-step reproduction (``GMRPolicy.rollout`` vs a loop of
  ``gmr`` steps).
- ``fit-K50``: fitting (ours: variational DP-GMM via scikit-learn; ``gmr``:
  ``GMM.from_samples``, plain EM) on the same data.

Both sides use the priority weights of Algorithm 1 (responsibilities of
p(x | v̂, κ)). Extra fields: ``max_abs_diff`` between the two implementations'
step outputs (velocity and variances), ``cpu_median_us`` (process CPU time of
the 200-step rollout, which a loaded machine inflates less than wall time),
``median_us_state_weights`` for the
default ``priority_weights="state"`` (one soft-max less), ``k_active``.
"""

from __future__ import annotations

import time

import numpy as np

M, C = 18, 4


def _data(n_demos: int = 16, n_samples: int = 100, seed: int = 0):
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n_samples)
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    xs, vs, ks = [], [], []
    for d in range(n_demos):
        kappa = np.r_[rng.uniform(0.3, 0.5), np.eye(3)[d % 3]]
        start = rng.normal(0.0, 0.05, M)
        goal = np.linspace(-0.3, 0.3, M) * (1.0 + kappa[0]) + 0.1 * kappa[1:].repeat(6)
        x = start + h[:, None] * (goal - start) + 0.05 * np.sin(np.pi * s)[:, None] * kappa[0]
        x += 0.002 * rng.normal(size=x.shape)
        xs.append(x)
        vs.append(np.gradient(x, s, axis=0))
        ks.append(np.tile(kappa, (n_samples, 1)))
    return np.vstack(xs), np.vstack(vs), np.vstack(ks), [n_samples] * n_demos


def _time(fn, n: int, warmup: int = 3) -> tuple[float, float]:
    for _ in range(warmup):
        fn()
    samples = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn()
        samples[i] = (time.perf_counter_ns() - t0) / 1e3
    return float(np.median(samples)), float(np.percentile(samples, 99))


def _cpu_time(fn, n: int) -> float:
    """Return the median process CPU time (µs) of ``fn``.

    On a shared machine the wall time of a long call also counts the time other
    processes held the cores.
    """
    samples = np.empty(n)
    for i in range(n):
        t0 = time.process_time_ns()
        fn()
        samples[i] = (time.process_time_ns() - t0) / 1e3
    return float(np.median(samples))


def _gmr_step(gmm, lay, zx, zk, sv, mv, sx):
    """Algorithm 1 step with ``gmr``: E[v | x, κ], then the collapsed p(x | v, κ)."""
    in_v = np.r_[lay["x"], lay["kappa"]]
    cond = gmm.condition(in_v, np.r_[zx, zk])
    vz = cond.priors @ cond.means
    in_x = np.r_[lay["v"], lay["kappa"]]
    cond2 = gmm.condition(in_x, np.r_[vz, zk])
    mu = cond2.priors @ cond2.means
    var = cond2.priors @ (np.diagonal(cond2.covariances, axis1=1, axis2=2) + cond2.means**2)
    return vz * sv + mv, (var - mu * mu) * sx * sx


def _row(case, impl, med, p99, n, **extra):
    return {"case": case, "impl": impl, "median_us": med, "p99_us": p99, "n": n, **extra}


def _bench_k(k: int, data, quick: bool) -> list[dict]:
    from sklearn.base import clone

    from learning.models.gmr_policy import GMRPolicy
    from learning.optional import require

    GMM = require("gmr").GMM

    x, v, kappa, lengths = data
    rows = []
    n_step = 50 if quick else 2000
    n_gmr = 5 if quick else 40
    # Velocity weights reproduce Algorithm 1 literally, so both sides do the same work.
    pol = GMRPolicy(
        n_components=k,
        prune_threshold=0.0,
        weight_concentration_prior=1.0,
        priority_weights="velocity",
        max_iter=100,
        random_state=0,
    )
    t0 = time.perf_counter()
    pol.fit_arrays(x, v, kappa, lengths=lengths, dt=1.0 / 99)
    fit_us = (time.perf_counter() - t0) * 1e6
    lay = pol.layout_
    mix = pol.mixture_
    gmm = GMM(
        n_components=mix.n_components,
        priors=mix.weights,
        means=mix.means,
        covariances=mix.covariances,
    )
    ctx = kappa[0]
    st = pol.stepper(ctx)
    x0 = x[0]
    zx = (x0 - pol.mean_[lay["x"]]) / pol.scale_[lay["x"]]
    zk = (ctx - pol.mean_[lay["kappa"]]) / pol.scale_[lay["kappa"]]
    sv, mv, sx = pol.scale_[lay["v"]], pol.mean_[lay["v"]], pol.scale_[lay["x"]]
    ours = st.step(x0, 0.0)
    theirs = _gmr_step(gmm, lay, zx, zk, sv, mv, sx)
    diff = max(float(np.abs(ours[0] - theirs[0]).max()), float(np.abs(ours[1] - theirs[1]).max()))
    med, p99 = _time(lambda: st.step(x0, 0.0), n_step)
    # The default priority weights reuse the state's responsibilities (one soft-max less).
    pol.priority_weights = "state"
    stepper_state = pol.stepper(ctx)
    pol.priority_weights = "velocity"
    med_state, _ = _time(lambda: stepper_state.step(x0, 0.0), n_step)
    rows.append(
        _row(
            f"step-K{k}",
            "wbc-studio",
            med,
            p99,
            n_step,
            k_active=mix.n_components,
            max_abs_diff=diff,
            median_us_state_weights=med_state,
        )
    )
    med, p99 = _time(lambda: _gmr_step(gmm, lay, zx, zk, sv, mv, sx), n_gmr, warmup=1)
    rows.append(_row(f"step-K{k}", "gmr", med, p99, n_gmr, k_active=mix.n_components))
    if k != 50:
        return rows
    n_roll = 5 if quick else 100
    med, p99 = _time(lambda: pol.rollout(x0, ctx, n_steps=200), n_roll)
    cpu = _cpu_time(lambda: pol.rollout(x0, ctx, n_steps=200), n_roll)
    pol.priority_weights = "state"
    med_state, _ = _time(lambda: pol.rollout(x0, ctx, n_steps=200), n_roll)
    pol.priority_weights = "velocity"
    rows.append(
        _row(
            "200-steps-K50",
            "wbc-studio",
            med,
            p99,
            n_roll,
            median_us_state_weights=med_state,
            cpu_median_us=cpu,
        )
    )

    def gmr_rollout():
        xx = x0.copy()
        for _ in range(200):
            zxx = (xx - pol.mean_[lay["x"]]) / pol.scale_[lay["x"]]
            vv, _ = _gmr_step(gmm, lay, zxx, zk, sv, mv, sx)
            xx = xx + vv * pol.dt_

    n_gr = 1 if quick else 3
    med, p99 = _time(gmr_rollout, n_gr, warmup=0)
    rows.append(_row("200-steps-K50", "gmr", med, p99, n_gr))
    n_fit = 1 if quick else 3
    fits = [fit_us]
    for seed in range(1, n_fit):
        p = clone(pol).set_params(random_state=seed)
        t0 = time.perf_counter()
        p.fit_arrays(x, v, kappa, lengths=lengths, dt=1.0 / 99)
        fits.append((time.perf_counter() - t0) * 1e6)
    rows.append(
        _row(
            "fit-K50",
            "wbc-studio",
            float(np.median(fits)),
            float(max(fits)),
            n_fit,
            model="DP-GMM (variational, scikit-learn, <= 100 iterations)",
        )
    )
    joint = (np.hstack([v, x, kappa]) - pol.mean_) / pol.scale_
    # gmr's EM on these 1600 x 40 samples with K = 50 runs ~1 s per iteration, so it is
    # timed over 10 iterations; the row also gives the time per iteration.
    n_iter = 3 if quick else 10
    t0 = time.perf_counter()
    GMM(n_components=50, random_state=0).from_samples(joint, n_iter=n_iter)
    g = (time.perf_counter() - t0) * 1e6
    rows.append(
        _row(
            "fit-K50",
            "gmr",
            g,
            g,
            1,
            model=f"GMM (EM, {n_iter} iterations)",
            per_iteration_us=g / n_iter,
        )
    )
    return rows


def run(quick: bool = False) -> dict:
    """Run the benchmark; return the docs/DESIGN.md machine-readable object."""
    data = _data()
    rows = []
    for k in (10, 50):
        rows.extend(_bench_k(k, data, quick))
    return {
        "benchmark": "gmr",
        "cases": rows,
        "data": {"n_samples": len(data[0]), "dims": 2 * M + C, "constraints": M, "context": C},
        "budget": {"step_us": 50, "200_steps_us": 10000},
    }
