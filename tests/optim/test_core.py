"""Costs (5.12–5.16), GA fitness (5.4–5.6), RBF priorities (5.10, 5.11), optimizers, backends."""

import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from scipy.optimize import rosen

from learning.optim import (
    CMAES,
    FunctionProblem,
    GAFitness,
    GeneticAlgorithm,
    GoalError,
    KineticEnergy,
    LocalBackend,
    MaxJerk,
    PriorityEncoding,
    RBFPriority,
    RolloutTrace,
    SerialBackend,
    TrackingError,
    WeightedSum,
    f1,
    f2,
    f3,
    f4,
    position_measures,
    regularizer,
)
from learning.optim.base import load_checkpoint
from learning.optim.costs import joint_jerk


def _trace(T=101, dt=0.01, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(T) * dt
    q = np.stack([np.sin(2 * t), t**3, np.cos(t)], axis=1)
    qd = np.stack([2 * np.cos(2 * t), 3 * t**2, -np.sin(t)], axis=1)
    errors = {n: rng.normal(size=(T, 6)) * 0.01 for n in ("keep", "left", "right")}
    vel = {n: rng.normal(size=(T, 6)) for n in ("left", "right")}
    return RolloutTrace(dt, q, qd, errors, velocities=vel)


def test_costs_match_their_definitions():
    tr = _trace()
    e = tr.errors["keep"]
    assert abs(TrackingError("keep")(tr) - np.mean(np.linalg.norm(e, axis=1))) < 1e-15
    assert abs(GoalError("left")(tr) - np.linalg.norm(tr.errors["left"][-1])) < 1e-15
    v = np.hstack([tr.velocities["left"], tr.velocities["right"]])
    assert abs(KineticEnergy()(tr) - np.mean(np.sum(v**2, axis=1))) < 1e-12
    # q2 = t^3 has jerk 6 exactly; the other joints: 8 sin(2t) and sin(t) (central differences)
    t = tr.time
    jerk = np.stack([-8 * np.cos(2 * t), 6 * np.ones_like(t), np.sin(t)], axis=1)[1:-1]
    assert abs(MaxJerk()(tr) - np.max(np.linalg.norm(jerk, axis=1))) < 1e-3
    # from rest: q̇ = 0 before the trace, so the first two samples carry the start-up jump
    qd = tr.qd
    start = np.stack([qd[0], qd[1] - 2 * qd[0]]) / tr.dt**2
    rest = joint_jerk(tr, from_rest=True)
    assert np.array_equal(rest[:2], start)
    assert np.max(np.abs(rest[2:] - joint_jerk(tr))) < 1e-9
    assert MaxJerk(from_rest=True)(tr) == pytest.approx(
        np.max(np.linalg.norm(rest, axis=1)), rel=1e-15
    )
    assert MaxJerk(from_rest=True)(tr) >= np.linalg.norm(qd[0]) / tr.dt**2
    tk, gl, ke, mj = (
        c(tr) for c in (TrackingError("keep"), GoalError("left"), KineticEnergy(), MaxJerk())
    )
    assert abs(f1()(tr) - (tk + ke) / 2) < 1e-12
    assert abs(f2()(tr) - (tk + gl) / 2) < 1e-12
    assert abs(f3()(tr) - (tk + gl + ke) / 3) < 1e-12
    assert abs(f4()(tr) - (tk + gl + mj) / 3) < 1e-12
    custom = WeightedSum((TrackingError("left", position_only=True), MaxJerk()), (2.0, 0.5))
    expected = 2 * np.mean(np.linalg.norm(tr.errors["left"][:, :3], axis=1)) + 0.5 * mj
    assert abs(custom(tr) - expected) < 1e-12
    tr.diverged = True
    assert f2()(tr) == np.inf


def test_bad_cost_input():
    tr = _trace()
    with pytest.raises(KeyError, match="nope"):
        TrackingError("nope")(tr)
    with pytest.raises(ValueError, match="weights"):
        WeightedSum((MaxJerk(),), (1.0, 2.0))
    with pytest.raises(ValueError, match="errors"):
        RolloutTrace(0.01, tr.q, tr.qd, {"x": np.zeros((3, 6))})
    with pytest.raises(ValueError, match="dt"):
        RolloutTrace(-1.0, tr.q, tr.qd, {})


def test_table_5_1_arithmetic_of_the_regularized_fitness():
    # (5.6)/(5.8) with the per-task fitness of table 5.1 give its global fitness.
    alpha = {"L": 0.2, "K": 0.3, "A": 0.5}
    for fl, fk, fa, f in ((0.956, 0.600, 0.611, 0.347), (0.618, 0.600, 0.615, 0.314)):
        lam = regularizer(np.array([fl, fk, fa]))
        total = lam * (alpha["L"] * fl + alpha["K"] * fk + alpha["A"] * fa)
        assert abs(total - f) < 1e-3
    assert regularizer(np.array([1.0, 1.0])) == 1.0
    assert regularizer(np.array([0.0, 1.0])) == 0.0


def _step_trace(overshoot_gain=0.0, tau=0.2, T=301, dt=0.01, d_min=0.3):
    t = np.arange(T) * dt
    # error of a first-order step (0.1 m) plus optional ringing
    e = 0.1 * np.exp(-t / tau) * (1 - overshoot_gain) + overshoot_gain * 0.1 * np.exp(
        -t / (4 * tau)
    ) * np.cos(12 * t)
    err = np.zeros((T, 6))
    err[:, 0] = e
    n = np.zeros((T, 2))
    return RolloutTrace(dt, n, n, {"left": err, "keep": err * 0.1}, distance=np.full(T, d_min))


def test_position_measures_and_fitness():
    tr = _step_trace()
    m = position_measures(tr, "left", band=0.01)
    t_expected = -0.2 * np.log(0.01 / 0.1)  # e(t) = band
    assert abs(m.settling_time - t_expected) < 0.011
    assert m.steady_state_error < 1e-7
    assert m.overshoot < 0.0105  # monotone convergence: only the band itself
    ringing = position_measures(_step_trace(overshoot_gain=0.8), "left", band=0.01)
    assert ringing.overshoot > 0.05 and ringing.settling_time > m.settling_time
    fit = GAFitness()
    good, bad = fit.parts(_step_trace()), fit.parts(_step_trace(overshoot_gain=0.8, d_min=0.01))
    assert good.fitness > bad.fitness
    assert set(good.task_fitness) == {"left", "keep", "avoid"}
    lam = regularizer(np.array(list(good.task_fitness.values())))
    total = (
        0.2 * good.task_fitness["left"]
        + 0.3 * good.task_fitness["keep"]
        + 0.5 * good.task_fitness["avoid"]
    )
    assert abs(good.fitness - lam * total) < 1e-12
    no_lam = GAFitness(use_regularizer=False).parts(_step_trace())
    assert no_lam.regularizer == 1.0 and abs(no_lam.fitness - total) < 1e-12


def test_rbf_priority_is_a_normalized_mixture():
    p = RBFPriority(np.array([0.2, 0.9, 0.4]), np.array([0.0, 0.5, 1.0]), np.array([0.2, 0.1, 0.3]))
    t = np.linspace(0, 1, 57)
    psi = np.exp(-0.5 * ((t[:, None] - p.mu) / p.sigma) ** 2)
    expected = (psi * p.alpha).sum(1) / psi.sum(1)
    assert np.max(np.abs(p(t) - expected)) < 1e-14
    # constant alpha gives that constant everywhere (partition of unity), even far away
    c = RBFPriority.uniform(10, 0.7)
    assert np.max(np.abs(c(np.linspace(-5, 5, 11)) - 0.7)) < 1e-14
    # fitting a profile from demonstrations
    target = 0.2 + 0.6 / (1 + np.exp(-12 * (t - 0.5)))
    fitted = RBFPriority.fit(t, target, 10)
    assert np.max(np.abs(fitted(t) - target)) < 0.03
    assert np.all((fitted.alpha >= 0) & (fitted.alpha <= 1))


def test_priority_encoding_decodes_and_batches():
    seeds = {"left": RBFPriority.uniform(10, 0.3), "keep": RBFPriority.uniform(10, 0.8)}
    enc = PriorityEncoding(seeds)
    assert enc.dimension == 60
    t = np.linspace(0, 1, 50)
    z0 = np.zeros(60)
    assert np.allclose(enc.decode(z0)["keep"](t), 0.8)
    Z = np.random.default_rng(0).normal(size=(5, 60))
    batch = enc.profiles(Z, t)
    for n in range(5):
        dec = enc.decode(Z[n])
        assert np.max(np.abs(batch[n, 0] - dec["left"](t))) < 1e-12
        assert np.max(np.abs(batch[n, 1] - dec["keep"](t))) < 1e-12
    assert batch.min() >= 0 and batch.max() <= 1
    with pytest.raises(ValueError, match="z must have shape"):
        enc.decode(np.zeros(3))


def test_cmaes_improves_and_respects_budgets():
    problem = FunctionProblem(rosen, 4)
    x0 = np.full(4, -1.0)
    history = []
    res = CMAES(
        sigma0=0.5, popsize=12, max_generations=60, seed=3, callback=history.append
    ).minimize(problem, x0)
    assert res.best_cost < 0.05 * rosen(x0)
    assert len(history) == 60 and res.rollouts == 720 and res.stopped == "generations"
    assert all(a.best >= b.best for a, b in zip(history, history[1:], strict=False))
    res = CMAES(popsize=10, max_rollouts=55, seed=3).minimize(problem, x0)
    assert res.rollouts == 50 and res.stopped == "rollouts"
    # the first generation always runs: a result needs a candidate
    res = CMAES(popsize=10, max_rollouts=5, seed=3).minimize(problem, x0)
    assert res.rollouts == 10 and res.stopped == "rollouts" and np.isfinite(res.best_cost)
    assert res.best_cost == problem.evaluate(res.best_x[None])[0]
    res = CMAES(popsize=10, max_generations=10**6, max_seconds=0.2).minimize(problem, x0)
    assert res.stopped == "seconds" and res.history[-1].seconds >= 0.2
    with pytest.raises(ValueError, match="popsize"):
        CMAES(popsize=1)


def test_ga_improves_fitness_in_bounds():
    lower, upper = np.full(3, -2.0), np.full(3, 2.0)
    problem = FunctionProblem(rosen, 3)
    ga = GeneticAlgorithm(lower, upper, population=30, generations=25, seed=1)
    res = ga.maximize(problem)  # maximizing −rosen, i.e. rosen is the cost
    assert res.history[-1].best < 0.2 * res.history[0].best
    assert np.all(ga.population_ >= lower) and np.all(ga.population_ <= upper)
    assert res.rollouts == 30 * 26
    with pytest.raises(ValueError, match="population"):
        GeneticAlgorithm(lower, upper, population=2)


KILL_SCRIPT = textwrap.dedent("""
    import sys, time, numpy as np
    from scipy.optimize import rosen
    from learning.optim import CMAES, FunctionProblem
    def slow(rec):
        time.sleep(0.15)
    CMAES(sigma0=0.5, popsize=8, max_generations=40, seed=7, checkpoint=sys.argv[1],
          callback=slow).minimize(FunctionProblem(rosen, 5), np.full(5, 0.5))
""")


def test_cmaes_resumes_after_kill(tmp_path):
    ckpt = tmp_path / "run.ckpt"
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(ckpt)], cwd=os.getcwd())
    try:
        for _ in range(600):
            state = load_checkpoint(ckpt) if ckpt.exists() else None
            if (state is not None and len(state["history"]) >= 3) or proc.poll() is not None:
                break
            time.sleep(0.05)
    finally:
        proc.kill()
        proc.wait()
    done = len(load_checkpoint(ckpt)["history"])
    assert 3 <= done < 40
    resumed = CMAES(sigma0=0.5, popsize=8, max_generations=40, seed=7, checkpoint=ckpt).minimize(
        FunctionProblem(rosen, 5), np.full(5, 0.5)
    )
    assert resumed.resumed_from == done
    assert [r.generation for r in resumed.history] == list(range(40))
    fresh = CMAES(sigma0=0.5, popsize=8, max_generations=40, seed=7).minimize(
        FunctionProblem(rosen, 5), np.full(5, 0.5)
    )
    # the interrupted-and-resumed run is the uninterrupted run
    assert resumed.best_cost == fresh.best_cost
    assert np.array_equal(resumed.best_x, fresh.best_x)


def test_local_processes_and_ray_agree_with_serial():
    import ray

    problem = FunctionProblem(rosen, 4)
    kw = dict(sigma0=0.5, popsize=6, max_generations=4, seed=11)
    x0 = np.full(4, 0.3)
    serial = CMAES(**kw).minimize(problem, x0, SerialBackend())
    with LocalBackend(n_workers=2) as local:
        loc = CMAES(**kw).minimize(problem, x0, local)
    from learning.optim import RayBackend

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        with RayBackend(n_actors=2) as rb:
            on_ray = CMAES(**kw).minimize(problem, x0, rb)
    finally:
        ray.shutdown()
    assert np.array_equal(serial.best_x, loc.best_x)
    assert np.array_equal(serial.best_x, on_ray.best_x)
    assert [r.best for r in serial.history] == [r.best for r in on_ray.history]


def test_ga_resumes_from_checkpoint(tmp_path):
    lower, upper = np.full(3, -2.0), np.full(3, 2.0)
    problem = FunctionProblem(rosen, 3)
    kw = dict(population=10, seed=4)
    ckpt = tmp_path / "ga.ckpt"
    first = GeneticAlgorithm(lower, upper, generations=4, checkpoint=ckpt, **kw).maximize(problem)
    assert first.resumed_from is None and len(first.history) == 5
    resumed = GeneticAlgorithm(lower, upper, generations=9, checkpoint=ckpt, **kw).maximize(problem)
    fresh = GeneticAlgorithm(lower, upper, generations=9, **kw).maximize(problem)
    assert resumed.resumed_from == 5
    assert [r.best for r in resumed.history] == [r.best for r in fresh.history]
    assert np.array_equal(resumed.best_x, fresh.best_x)
