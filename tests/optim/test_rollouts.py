"""Rollouts on the real WBC: avoidance closed loop, free-space equality, optimizers on reduced
problems, MuJoCo vs kinematic, local vs serial backends on rollouts."""

import numpy as np
import pytest

from learning.optim import CMAES, GAFitness, GeneticAlgorithm, LocalBackend, PriorityEncoding, f2
from learning.optim.problems import ParameterProblem, PriorityProblem
from learning.optim.rollouts import Rollout, RolloutConfig, WBCParameters, radial_field
from learning.optim.scenarios import (
    MANUAL_PARAMETERS,
    dual_arm_step,
    panda_circle,
    rotate_object,
    rotate_object_priorities,
)

FIRM = WBCParameters({"hand": 1.5}, {"hand": 1.0}, {"hand": 0.5}, 1.0, 0.2, 0.5)
THREE = WBCParameters(
    kp=dict.fromkeys(("left", "right", "keep"), 2.0),
    weight=dict.fromkeys(("left", "right", "keep"), 1.0),
    saturation=dict.fromkeys(("left", "right", "keep"), 0.5),
)


def test_radial_field_matches_5_1_to_5_3():
    p, p0 = np.array([0.3, 0.1, 0.5]), np.array([0.2, 0.1, 0.5])
    v, w = radial_field(p, p0, 0.1, kp=3.0, d0=0.4, v_max=10.0)
    s = 1.0 / (1.0 + np.exp(6.0 * (1.0 - 2.0 * (0.4 - 0.1) / 0.4)))
    assert np.allclose(v, [3.0 * s, 0.0, 0.0], atol=1e-15)
    assert abs(w - 0.75) < 1e-15
    q = np.array([0.3, 0.2, 0.6])
    v, w = radial_field(q, p0, 0.1, kp=3.0, d0=0.4, v_max=0.5)
    assert abs(np.max(np.abs(v)) - min(0.5, 3.0 * s / np.sqrt(3))) < 1e-15
    assert np.allclose(v / np.linalg.norm(v), (q - p0) / np.linalg.norm(q - p0))
    v, w = radial_field(p, p0, 0.5, kp=3.0, d0=0.4, v_max=0.5)
    assert np.all(v == 0.0) and w == 0.0


def test_avoidance_keeps_margin_and_free_space_is_undisturbed():
    with_obstacle = Rollout(panda_circle(steps=120)).run(FIRM)
    no_avoid = Rollout(panda_circle(steps=120)).run(
        WBCParameters({"hand": 1.5}, {"hand": 1.0}, {"hand": 0.5}, 0.0, 0.2, 0.5)
    )
    assert with_obstacle.distance.min() > 0.01
    assert no_avoid.distance.min() < 0.0  # the obstacle is on the path
    far = Rollout(panda_circle(steps=120, obstacle=np.array([4.0, 4.0, 4.0]))).run(FIRM)
    cfg = panda_circle(steps=120)
    free = Rollout(RolloutConfig(cfg.robot, cfg.tasks, dt=cfg.dt)).run(FIRM)
    assert np.max(np.abs(far.errors["hand"] - free.errors["hand"])) < 1e-12
    assert np.max(np.linalg.norm(free.errors["hand"][:, :3], axis=1)) < 2e-3


def test_kinematic_and_mujoco_rollouts_agree():
    pri = None
    kin = Rollout(rotate_object(steps=60)).run(THREE, pri)
    mj = Rollout(rotate_object(steps=60, integrator="mujoco")).run(THREE, pri)
    assert not mj.diverged and mj.n_samples == kin.n_samples
    for name in ("left", "right", "keep"):
        e_k = np.linalg.norm(kin.errors[name][:, :3], axis=1)
        e_m = np.linalg.norm(mj.errors[name][:, :3], axis=1)
        assert np.max(np.abs(e_k - e_m)) < 5e-3, name
    # the kinematic trace integrates its own velocities exactly
    assert np.max(np.abs(np.diff(kin.q, axis=0) - kin.qd[:-1] * kin.dt)) < 1e-12


def test_cmaes_improves_rotate_object_and_backends_agree():
    steps = 40
    seeds = rotate_object_priorities(steps=steps, n_basis=4)
    enc = PriorityEncoding(seeds)
    problem = PriorityProblem(rotate_object(steps=steps), enc, f2(), THREE)
    z0 = np.zeros(enc.dimension)
    initial = problem.evaluate(z0[None])[0]
    kw = dict(sigma0=1.0, popsize=8, max_generations=4, seed=2)
    serial = CMAES(**kw).minimize(problem, z0)
    assert serial.best_cost < initial
    with LocalBackend(2) as backend:
        local = CMAES(**kw).minimize(problem, z0, backend)
    assert np.array_equal(local.best_x, serial.best_x)
    assert local.best_cost == serial.best_cost


def test_ga_improves_dual_arm_fitness_over_manual():
    from learning.optim.experiments import GA_LOWER, GA_UPPER

    problem = ParameterProblem(dual_arm_step(steps=60), GAFitness())
    manual = -problem.evaluate(MANUAL_PARAMETERS.to_vector()[None])[0]
    ga = GeneticAlgorithm(GA_LOWER, GA_UPPER, population=8, generations=2, seed=5)
    res = ga.maximize(problem, initial=MANUAL_PARAMETERS.to_vector()[None])
    assert -res.best_cost > manual
    assert -res.best_cost == pytest.approx(-problem.evaluate(res.best_x[None])[0], abs=1e-12)


def test_bad_rollout_input():
    with pytest.raises(ValueError, match="integrator"):
        rotate_object(steps=10, integrator="bullet")
    ro = Rollout(rotate_object(steps=10))
    with pytest.raises(ValueError, match="priorities"):
        ro.run(THREE, np.zeros((2, 10)))
    with pytest.raises(KeyError, match="kp"):
        ro.run(WBCParameters({"left": 1.0}, THREE.weight, THREE.saturation))
    with pytest.raises(ValueError, match="9 parameters"):
        WBCParameters.from_vector(np.zeros(3))


def test_batched_rollout_equals_the_wbc_rollout():
    import pinocchio as pin

    from learning.optim.batched import BatchedKinematicRollout, batch_log3

    rng = np.random.default_rng(4)
    Rs = np.array([pin.exp3(rng.normal(size=3) * a) for a in (1e-9, 1e-5, 1e-2, 1.0, 3.1)])
    assert np.max(np.abs(batch_log3(Rs) - np.array([pin.log3(R) for R in Rs]))) < 1e-12
    steps = 50
    cfg = rotate_object(steps=steps)
    enc = PriorityEncoding(rotate_object_priorities(steps=steps, n_basis=5))
    W = enc.profiles(rng.normal(size=(4, enc.dimension)), np.linspace(0, 1, steps))
    W[1, 2, 20:] = 0.0  # keep switched off: 12 active rows < 14 dofs (singular Gram matrix)
    W[2, :, :10] = 0.0  # everything off: q̇ = 0
    batched = BatchedKinematicRollout(cfg).run(THREE, W)
    single = Rollout(cfg)
    for n in range(4):
        ref = single.run(THREE, W[n])
        assert np.max(np.abs(ref.q - batched[n].q)) < 1e-9
        assert np.max(np.abs(ref.qd - batched[n].qd)) < 1e-9
        for name in ("left", "right", "keep"):
            assert np.max(np.abs(ref.errors[name] - batched[n].errors[name])) < 1e-9
            assert np.max(np.abs(ref.velocities[name] - batched[n].velocities[name])) < 1e-9
    assert np.all(batched[2].qd[:10] == 0.0)
    # one task only: fewer rows (6) than dofs (7) on panda
    circle = panda_circle(steps=30)
    cfg1 = RolloutConfig(circle.robot, circle.tasks, dt=circle.dt)
    p1 = WBCParameters({"hand": 1.5}, {"hand": 1.0}, {"hand": 0.5})
    w1 = np.full((1, 1, 30), 0.7)
    b1 = BatchedKinematicRollout(cfg1).run(p1, w1)[0]
    r1 = Rollout(cfg1).run(p1, w1[0])
    assert np.max(np.abs(b1.q - r1.q)) < 1e-9
    with pytest.raises(ValueError, match="obstacles"):
        BatchedKinematicRollout(circle)
