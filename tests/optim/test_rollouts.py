"""Rollouts on the real WBC: avoidance closed loop, free-space equality, optimizers on reduced
problems, MuJoCo vs kinematic, local vs serial backends on rollouts."""

import numpy as np
import pytest

from experiments.chapter5.scenarios import (
    MANUAL_PARAMETERS,
    dual_arm_step,
    panda_circle,
    rotate_object,
    rotate_object_priorities,
)
from learning.optim import CMAES, GAFitness, GeneticAlgorithm, LocalBackend, PriorityEncoding, f2
from learning.optim.problems import ParameterProblem, PriorityProblem
from learning.optim.rollouts import Rollout, RolloutConfig, WBCParameters

FIRM = WBCParameters({"hand": 1.5}, {"hand": 1.0}, {"hand": 0.5}, 1.0, 0.2, 0.5)
THREE = WBCParameters(
    kp=dict.fromkeys(("left", "right", "keep"), 2.0),
    weight=dict.fromkeys(("left", "right", "keep"), 1.0),
    saturation=dict.fromkeys(("left", "right", "keep"), 0.5),
)


@pytest.fixture(scope="module")
def panda():
    import robots

    return robots.load("panda")


def _sigmoid(d, d0):
    return 1.0 / (1.0 + np.exp(6.0 * (1.0 - 2.0 * (d0 - d) / d0)))


def test_wbc_field_on_closest_points_is_5_1_to_5_3_and_pushes_out_when_penetrating(panda):
    import pinocchio as pin

    from wbc.collision import RobotObstacleDistance, Sphere
    from wbc.controllers import RadialPotentialField

    # (5.1)-(5.3) on given closest points: v = k_p S(d) (p - p0)/d, w = (d0 - d)/d0
    f = RadialPotentialField(3.0, 0.4, max_output=10.0)
    p, p0 = np.array([0.3, 0.1, 0.5]), np.array([0.2, 0.1, 0.5])
    v = f.compute_closest(p, p0, 0.1)
    assert np.max(np.abs(v - [3.0 * _sigmoid(0.1, 0.4), 0, 0, 0, 0, 0])) < 1e-15
    assert abs(f.activation - 0.75) < 1e-15
    sat = RadialPotentialField(3.0, 0.4, max_output=0.5)
    q = np.array([0.3, 0.2, 0.6])
    v = sat.compute_closest(q, p0, np.linalg.norm(q - p0))
    assert abs(np.max(np.abs(v[:3])) - 0.5) < 1e-15  # saturated, direction kept
    assert np.max(np.abs(v[:3] / np.linalg.norm(v[:3]) - (q - p0) / np.linalg.norm(q - p0))) < 1e-15
    assert np.all(f.compute_closest(p, p0, 0.4) == 0.0) and f.activation == 0.0
    # On a real query: a ball under the hand, first apart, then penetrating. The
    # push must point from the ball's centre towards the hand in both cases.
    rod = RobotObstacleDistance(panda.model, panda.collision_model, links=["panda_hand"])
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, panda.q0)
    hand = data.oMf[panda.model.getFrameId("panda_hand")].translation
    for offset, penetrating in ((0.12, False), (0.06, True)):
        centre = hand - np.array([0.0, 0.0, offset])
        rod.set_obstacle("ball", Sphere(0.05), pin.SE3(np.eye(3), centre))
        r = rod.compute(panda.q0)[0]
        assert (r.distance < 0.0) == penetrating
        v = f.compute_closest(r.point_robot, r.point_obstacle, r.distance)[:3]
        out = (hand - centre) / np.linalg.norm(hand - centre)
        assert v @ out > 0.99 * np.linalg.norm(v), offset
        assert abs(np.linalg.norm(v) - 3.0 * _sigmoid(r.distance, 0.4)) < 1e-12
        assert f.activation == min(1.0, (0.4 - r.distance) / 0.4)


def test_avoidance_keeps_margin_and_free_space_is_undisturbed():
    cfg = panda_circle(steps=120)
    with_obstacle = Rollout(cfg).run(FIRM)
    blind = Rollout(RolloutConfig(cfg.robot, cfg.tasks, dt=cfg.dt, obstacles=cfg.obstacles))
    assert blind.run(FIRM).distance.min() < -0.02  # the ball is on the path
    assert with_obstacle.distance[0] > 0.08  # and not next to the arm at the start
    assert with_obstacle.distance.min() > 0.05
    # the thesis's gains (k_p^A 0.05, d0 0.5) keep out of it too
    thesis = WBCParameters({"hand": 1.5}, {"hand": 1.0}, {"hand": 0.5}, 0.05, 0.5, 0.5)
    assert Rollout(cfg).run(thesis).distance.min() > 0.01
    far = Rollout(panda_circle(steps=120, obstacle=np.array([4.0, 4.0, 4.0]))).run(FIRM)
    free = Rollout(RolloutConfig(cfg.robot, cfg.tasks, dt=cfg.dt)).run(FIRM)
    assert np.max(np.abs(far.errors["hand"] - free.errors["hand"])) < 1e-12
    assert np.max(np.linalg.norm(free.errors["hand"][:, :3], axis=1)) < 2e-3


def test_mujoco_obstacles_are_physical_and_distances_match_mj_geomdistance():
    import mujoco

    from wbc.collision import obstacle_geom_name

    cfg = panda_circle(steps=120)
    blind = dict(dt=cfg.dt, obstacles=cfg.obstacles, avoid_links=())
    kin = Rollout(RolloutConfig(cfg.robot, cfg.tasks, **blind)).run(FIRM)
    ro = Rollout(RolloutConfig(cfg.robot, cfg.tasks, integrator="mujoco", **blind))
    mj = ro.run(FIRM)
    assert not mj.diverged
    # Without avoidance the kinematic hand passes 5.5 cm into the ball; the simulated
    # one is stopped at its surface by contact (measured 4.6 mm: MuJoCo's soft contact
    # against the stiff position servos pushing on).
    assert kin.distance.min() < -0.04
    assert -0.01 < mj.distance.min() < 1e-3
    # The WBC's distances (coal, pinocchio kinematics) against mj_geomDistance on the
    # simulator's own model (the ball is its mocap body) at every traced state.
    m = ro.sim.model
    d = mujoco.MjData(m)
    ball = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, obstacle_geom_name("ball"))
    link_geoms = [
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "col_" + go.name)
        for go in ro.robot.collision_model.geometryObjects
        if go.parentJoint != 0
    ]
    assert min(link_geoms) >= 0 and ball >= 0
    fromto = np.zeros(6)
    worst = 0.0
    for k in range(mj.n_samples):
        d.qpos[:] = mj.q[k]
        d.mocap_pos[0] = cfg.obstacles[0].position(k)
        mujoco.mj_kinematics(m, d)
        dist = min(mujoco.mj_geomDistance(m, d, g, ball, 10.0, fromto) for g in link_geoms)
        worst = max(worst, abs(dist - mj.distance[k]))
    assert worst < 1e-5
    # with avoidance on, the simulated hand keeps its margin as the kinematic one does
    guarded = Rollout(
        RolloutConfig(
            cfg.robot,
            cfg.tasks,
            dt=cfg.dt,
            obstacles=cfg.obstacles,
            avoid_links=cfg.avoid_links,
            integrator="mujoco",
        )
    ).run(FIRM)
    assert guarded.distance.min() > 0.05


def test_mujoco_obstacle_moves_every_cycle():
    import mujoco

    cfg = dual_arm_step(steps=40, moving=True, integrator="mujoco")
    ro = Rollout(cfg)
    seen = []
    step = ro.sim.step

    def record(n=1):
        seen.append(ro.sim.data.mocap_pos[0].copy())
        step(n)

    ro.sim.step = record
    tr = ro.run(MANUAL_PARAMETERS)
    assert not tr.diverged and len(seen) == 40
    path = np.array([cfg.obstacles[0].position(k) for k in range(40)])
    assert np.max(np.abs(np.array(seen) - path)) == 0.0
    body = mujoco.mj_name2id(ro.sim.model, mujoco.mjtObj.mjOBJ_BODY, "obstacle_human")
    assert ro.sim.model.body_mocapid[body] == 0
    assert np.allclose(ro.sim.data.xpos[body], path[-1], atol=1e-12)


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


@pytest.mark.slow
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


@pytest.mark.slow
def test_ga_improves_dual_arm_fitness_over_manual():
    from experiments.chapter5.optimization import GA_LOWER, GA_UPPER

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

    from learning.optim.batched import BatchedKinematicRollout
    from wbc.so3 import log3

    rng = np.random.default_rng(4)
    Rs = np.array([pin.exp3(rng.normal(size=3) * a) for a in (1e-9, 1e-5, 1e-2, 1.0, 3.1)])
    assert np.max(np.abs(log3(Rs) - np.array([pin.log3(R) for R in Rs]))) < 1e-12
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
