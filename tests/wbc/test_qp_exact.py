"""The ``qp`` solver's answers are optimal whatever the warm start, and its work is bounded.

Each scene gets 200 problems from unrelated random states, solved in sequence by
one solver (so each solve starts from the previous, unrelated answer) and compared
with a cold solve of the same problem (a fresh solver). Where proxsuite reaches a
tight tolerance (velocity and TSID scenes), the cold answers are also checked
against it, an independent library.
"""

from __future__ import annotations

import numpy as np
import pytest

import robots
from robots import hybrid
from tests.wbc_tsid.common import balance_controller
from wbc.actuation import ActuationModel, CoMTask
from wbc.problem import Level, Problem
from wbc.robot_model import RobotModel
from wbc.scenes import ActuationTSIDScene, ActuationVelocityScene, VelocityQPScene
from wbc.solvers import QPSolver
from wbc.tasks import CartesianTask, JointTask

N_PROBLEMS = 200
REL_TOL = 1e-6


def _cold(problem: Problem, backend: str = "daqp") -> np.ndarray:
    solver = QPSolver(eps_abs=1e-12, backend=backend)
    x = solver.solve(problem)
    assert not solver.info.fallback, solver.info.status
    return x


def _rel_err(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(x - ref) / max(np.linalg.norm(ref), 1e-12))


def _compare(problems, independent: int = 0) -> tuple[float, int]:
    """Worst relative error of the warm-started answers and the solver's fallbacks.

    The first ``independent`` cold answers are also compared with proxsuite's.
    """
    warm = QPSolver()
    worst = 0.0
    for k, problem in enumerate(problems):
        x = warm.solve(problem).copy()
        cold = _cold(problem)
        worst = max(worst, _rel_err(x, cold))
        if k < independent:
            worst = max(worst, _rel_err(cold, _cold(problem, "proxsuite")))
    return worst, warm.fallback_count


def _random_pose_references(rng, tasks, dt):
    for task in tasks:
        d = rng.normal(size=6)
        d[:3] *= 0.03 / np.linalg.norm(d[:3])  # 3 cm away
        d[3:] *= 0.1 / np.linalg.norm(d[3:])  # 0.1 rad away
        task.reference[:] = d / dt


def _velocity_problems(rng):
    robot = robots.load("dual_panda")
    model = RobotModel(robot)
    model.update(robot.q0)
    hands = [
        CartesianTask("left", "world", "left_hand"),
        CartesianTask("right", "world", "right_hand"),
        CartesianTask("rel", "left_hand", "right_hand"),
    ]
    posture = JointTask("posture", robot.actuated_joints, weights=1e-2)
    dt = 0.1
    scene = VelocityQPScene(model, [*hands, posture], dt=dt)
    qmin, qmax = robot.position_limits
    act = robot.actuated_q
    for _ in range(N_PROBLEMS):
        q = robot.q0.copy()
        q[act] = qmin[act] + rng.uniform(0.05, 0.95, len(act)) * (qmax[act] - qmin[act])
        model.update(q)
        _random_pose_references(rng, hands, dt)
        posture.reference[:] = rng.normal(0.0, 0.1, posture.dim)
        yield scene.build_problem()


def _tsid_problems(rng, reduced):
    robot = robots.load("g1")
    model, scene, _ = balance_controller(robot, reduced=reduced)
    act = robot.actuated_q
    for _ in range(N_PROBLEMS // 2):
        q = robot.q0.copy()
        q[act] += rng.uniform(-0.05, 0.05, len(act))
        v = rng.normal(0.0, 0.1, robot.nv)
        model.update(q, v)
        for task in scene.tasks:
            task.reference[:] = rng.normal(0.0, 1.0, task.dim)
        yield scene.build_problem()


def _actuation_problems(rng):
    robot = hybrid.load("hybrid_ankle_legs")
    kin = hybrid.ClosedLoopKinematics(robot)
    feet = ["left_foot", "right_foot"]
    vm, tm = ActuationModel(robot), ActuationModel(robot)
    com_v, com_t = CoMTask("com"), CoMTask("com")
    pelvis_v = CartesianTask("pelvis", "world", "pelvis", weights=[0, 0, 0, 1, 1, 1])
    pelvis_t = CartesianTask("pelvis", "world", "pelvis", weights=[0, 0, 0, 1, 1, 1])
    vm.update(robot.q0)
    tm.update(robot.q0)
    vscene = ActuationVelocityScene(vm, [com_v, pelvis_v], dt=0.005, contacts=feet)
    tscene = ActuationTSIDScene(tm, [com_t, pelvis_t], contacts=feet)
    for k in range(N_PROBLEMS):
        y = kin.independent_of(robot.q0) + 0.1 * rng.uniform(-1, 1, len(robot.independent_joints))
        q = kin.inverse(y, robot.q0).q
        if k % 2:
            vm.update(q)
            com_v.reference[:] = rng.normal(0.0, 0.05, 3)
            pelvis_v.reference[:] = rng.normal(0.0, 0.2, 6)
            yield vscene.build_problem()
        else:
            tm.update(q)
            com_t.reference[:] = rng.normal(0.0, 0.5, 3)
            pelvis_t.reference[:] = rng.normal(0.0, 1.0, 6)
            yield tscene.build_problem()


def test_velocity_qp_warm_starts_give_the_cold_optimum():
    worst, fallbacks = _compare(_velocity_problems(np.random.default_rng(1)), independent=20)
    assert fallbacks == 0
    assert worst < REL_TOL


@pytest.mark.parametrize("reduced", [False, True], ids=["full", "reduced"])
def test_acceleration_tsid_warm_starts_give_the_cold_optimum(reduced):
    worst, fallbacks = _compare(_tsid_problems(np.random.default_rng(2), reduced), independent=10)
    assert fallbacks == 0
    assert worst < REL_TOL


def test_actuation_scenes_warm_starts_give_the_cold_optimum():
    worst, fallbacks = _compare(_actuation_problems(np.random.default_rng(3)))
    assert fallbacks == 0
    assert worst < REL_TOL


def _weighted_problem(weight: float) -> Problem:
    rng = np.random.default_rng(4)
    n = 8
    A = rng.normal(size=(6, n))
    level = Level(0, A, rng.normal(size=6), np.full(6, weight))
    p = Problem.empty(n, [level], bounds=True)
    p.lb[:], p.ub[:] = -0.1, 0.1
    p.regularization[:] = 1e-12
    return p


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning", "ignore:invalid:RuntimeWarning")
@pytest.mark.parametrize("backend", ["daqp", "proxsuite"])
def test_huge_weights_give_a_bounded_solve_or_a_counted_fallback(backend):
    max_iter = 50
    solver = QPSolver(max_iter=max_iter, backend=backend)
    weights = np.logspace(12, 308, 12)
    for w in weights:
        before = solver.fallback_count
        x = solver.solve(_weighted_problem(float(w)))
        info = solver.info
        assert np.isfinite(x).all() and np.all(np.abs(x) <= 0.1 + 1e-9)
        # a solved QP stays within its iteration budget; anything else is a counted fallback
        assert info.iterations <= max_iter
        assert solver.fallback_count == before + info.fallback
    # w² overflows for the largest weights: those cannot be solved and must fall back
    assert solver.fallback_count >= 1


@pytest.mark.parametrize("backend", ["daqp", "proxsuite"])
def test_time_budget_overrun_falls_back_and_is_counted(backend):
    p = _weighted_problem(1.0)
    solver = QPSolver(backend=backend, time_limit=1e-9)  # spent before the QP starts
    x = solver.solve(p)
    assert solver.info.overrun and solver.info.fallback
    assert solver.overrun_count == 1 and solver.fallback_count == 1
    assert np.all(np.abs(x) <= 0.1 + 1e-12)
    solver.time_limit = None
    x = solver.solve(p)
    assert not solver.info.fallback and solver.overrun_count == 1
    assert _rel_err(x, _cold(p, "proxsuite")) < REL_TOL


def test_iteration_budget_overrun_falls_back_and_is_counted():
    p = _weighted_problem(1.0)
    full = QPSolver()
    full.solve(p)
    assert not full.info.fallback
    assert full.info.iterations > 1  # several bounds become active one by one
    solver = QPSolver(max_iter=1)
    x = solver.solve(p)
    assert solver.info.overrun and solver.overrun_count == 1 and solver.fallback_count == 1
    assert np.abs(x).max() <= 0.1 + 1e-12  # the fallback, clipped to the bounds


def test_budget_settings_are_validated():
    with pytest.raises(ValueError, match="backend"):
        QPSolver(backend="cvxopt")
    with pytest.raises(ValueError, match="time_limit"):
        QPSolver(time_limit=0.0)
    with pytest.raises(ValueError, match="time_limit"):
        QPSolver(time_limit=float("nan"))
