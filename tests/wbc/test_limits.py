"""Physical bounds on task weights, controller gains, positions and quaternions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from wbc.controllers import CartesianPositionController, JointPositionController
from wbc.limits import (
    MAX_GAIN,
    MAX_WEIGHT,
    WORKSPACE_RADIUS,
    check_position,
    check_unit_quaternion,
)
from wbc.problem import Level, Problem
from wbc.solvers import QPSolver
from wbc.tasks import CartesianTask, JointTask


@pytest.mark.parametrize("weights", [1e12, [1, 1, 1, 1, 1, 1e12], MAX_WEIGHT * 1.01, -1.0, np.nan])
def test_task_weights_outside_bounds_are_refused_naming_the_field(weights):
    with pytest.raises(ValueError, match="^weights"):
        CartesianTask("hand", "world", "hand", weights=weights)
    task = JointTask("posture", ["a", "b", "c", "d", "e", "f"])
    with pytest.raises(ValueError, match="^weights"):
        task.weights = weights
    assert task.weights.tolist() == [1.0] * 6  # nothing changed


def test_task_weights_at_the_bound_are_kept():
    task = CartesianTask("hand", "world", "hand", weights=MAX_WEIGHT)
    task.weights = [0, MAX_WEIGHT, 0, 0, 0, 1]
    assert task.weights.tolist() == [0, MAX_WEIGHT, 0, 0, 0, 1]


@pytest.mark.parametrize("field", ["kp", "kd"])
def test_gains_above_the_bound_are_refused(field):
    with pytest.raises(ValueError, match=f"^{field} must be at most"):
        CartesianPositionController(**{field: 1.5 * MAX_GAIN})
    with pytest.raises(ValueError, match=f"^{field}"):
        JointPositionController(3, **{field: [1.0, 1e300, 1.0]})
    assert CartesianPositionController(kp=MAX_GAIN).kp.tolist() == [MAX_GAIN] * 6


def test_positions_and_quaternions():
    assert check_position("position", [1, -2, 3]).tolist() == [1, -2, 3]
    for bad in ([1e308, 0, 0], [0, 0, WORKSPACE_RADIUS + 1], [0, np.inf, 0], [1, 2]):
        with pytest.raises(ValueError, match="^position: "):
            check_position("position", bad)
    q = check_unit_quaternion("wxyz", [1.001, 0, 0, 0])
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15) and q[0] == pytest.approx(1.0)
    for bad in ([1e308] * 4, [0, 0, 0, 0], [2, 0, 0, 0], [0.5, 0.5, 0, 0], [np.nan, 0, 0, 1]):
        with pytest.raises(ValueError, match="^wxyz: "):
            check_unit_quaternion("wxyz", bad)


@pytest.mark.parametrize("seed", range(4))
def test_qp_reaches_the_optimum_at_the_largest_accepted_weight(seed):
    # The most ill-conditioned cost the bounds accept: tasks at MAX_WEIGHT beside a
    # posture at 1e-3, with joint bounds. The solver must not need its fallback (nor
    # run into its iteration limit) and must match a bounded least-squares reference.
    rng = np.random.default_rng(seed)
    n = 18
    A, b = rng.normal(size=(24, n)), rng.normal(size=24)
    w = np.r_[np.full(18, MAX_WEIGHT), np.full(6, 1e-3)]
    p = Problem.empty(n, [Level(0, A, b, w)], bounds=True)
    p.lb[:], p.ub[:] = -0.5, 0.5
    solver = QPSolver()
    x = solver.solve(p)
    assert not solver.info.fallback and solver.fallback_count == 0
    assert solver.info.iterations < 100
    ref = lsq_linear(w[:, None] * A, w * b, bounds=(-0.5, 0.5), tol=1e-14).x
    assert np.abs(x - ref).max() < 1e-6
