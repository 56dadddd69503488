"""``wbc-studio bench tsid``: one cycle of the humanoid TSID controller on ``g1``.

The problem of docs/DESIGN.md's humanoid budget: ``g1`` on the ``acceleration_tsid``
scene with two 6-D foot contacts (friction pyramid, CoP, torsion; contact
feedback gains as in the balance tests), a CoM task,
torso orientation, both hands (positions), a posture task over all actuated
joints and joint torque limits, solved by the proxsuite ``qp`` solver. Cases
``g1/tsid-full`` (decision variables q̈, τ, f) and ``g1/tsid-reduced`` (q̈, f).

A cycle is what the torque loop does every period: set the CoM target (a ±4 cm
sideways sway), update the robot model from ``(q, q̇)``, run the controllers,
build the problem and solve it. The state evolves kinematically by integrating
the solution (``q̇ ← q̇ + q̈ Δt``, ``q ← q ⊕ q̇ Δt``), without physics.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

#: the stack-of-tasks TSID library (C++, eiquadprog) on this problem, per cycle (µs):
#: the reference of DESIGN.md's humanoid budget (``ratio_to_tsid_cpp`` in the rows)
TSID_CPP_US = 190.0
DT = 0.001
SWAY = 0.04  # m
PERIOD = 2.0  # s


def build(robot, reduced: bool):
    """Model, scene, bindings and solver of the benchmarked humanoid controller."""
    from wbc.composition import build as build_controller
    from wbc.spec import ControllerSpec

    leg = [any(k in j for k in ("hip", "knee", "ankle")) for j in robot.actuated_joints]

    def acc(kind: str, kp: float) -> dict:
        return {"type": kind, "acceleration": {"kp": kp}}

    hands = [
        {
            "name": f"{side}_hand",
            "type": "cartesian",
            "root": "world",
            "tip": f"{side}_hand",
            "weights": [1, 1, 1, 0, 0, 0],
            "controller": acc("pose", 50.0),
        }
        for side in ("left", "right")
    ]
    spec = ControllerSpec.from_dict(
        {
            "robot": robot.name,
            "rate_hz": 1.0 / DT,
            "tasks": [
                {"name": "com", "type": "com", "weights": 10.0, "controller": acc("com", 100.0)},
                {
                    "name": "torso",
                    "type": "cartesian",
                    "root": "world",
                    "tip": "torso",
                    "weights": [0, 0, 0, 5, 5, 5],
                    "controller": acc("pose", 100.0),
                },
                *hands,
                {
                    "name": "posture",
                    "type": "joint",
                    "joints": "actuated",
                    "weights": np.where(leg, 0.01, 0.5).tolist(),
                    "controller": acc("joint", 50.0),
                },
            ],
            "contacts": ["left_foot", "right_foot"],
            "scene": {
                "type": "acceleration_tsid",
                "settings": {"reduced": reduced, "contact_gains": [400.0, 40.0]},
            },
            "solver": {"type": "qp", "settings": {"eps_abs": 1e-6}},
        }
    )
    wbc = build_controller(spec, robot)
    return wbc.model, wbc.scene, list(wbc.bindings.values()), wbc.solver


def _time(robot, reduced: bool, n: int, warmup: int) -> tuple[np.ndarray, int, str]:
    model, scene, bindings, solver = build(robot, reduced)
    com_binding = bindings[0]
    c0 = com_binding.target.copy()
    q, v = robot.q0.copy(), np.zeros(robot.nv)
    w = 2 * np.pi / PERIOD
    perf = time.perf_counter_ns
    samples = np.empty(n)
    for k in range(warmup + n):
        t = k * DT
        target = c0 + np.array([0.0, SWAY * np.sin(w * t), 0.0])
        vel = np.array([0.0, SWAY * w * np.cos(w * t), 0.0])
        t0 = perf()
        com_binding.set_target(position=target, velocity=vel)
        model.update(q, v)
        for b in bindings:
            b.update(model, "acceleration")
        x = solver.solve(scene.build_problem())
        t1 = perf()
        if k >= warmup:
            samples[k - warmup] = (t1 - t0) / 1e3
        v = v + x[: robot.nv] * DT
        q = pin.integrate(robot.model, q, v * DT)
    return samples, solver.fallback_count, solver.backend


def cases(quick: bool = False) -> list[dict]:
    """Rows ``g1/tsid-full`` and ``g1/tsid-reduced`` (µs per cycle)."""
    from threadpoolctl import threadpool_limits

    import robots

    robot = robots.load("g1")
    n = 300 if quick else 2000
    rows = []
    for case, reduced in (("g1/tsid-full", False), ("g1/tsid-reduced", True)):
        # a control loop is single-threaded; threaded BLAS on these sizes only adds jitter
        with threadpool_limits(limits=1, user_api="blas"):
            samples, fallbacks, backend = _time(robot, reduced, n, warmup=50)
        rows.append(
            {
                "case": case,
                "impl": "wbc-studio",
                "median_us": float(np.median(samples)),
                "p99_us": float(np.percentile(samples, 99)),
                "n": int(n),
                "fallbacks": int(fallbacks),
                "backend": backend,
                "ratio_to_tsid_cpp": float(np.median(samples)) / TSID_CPP_US,
            }
        )
    return rows


def run(quick: bool = False) -> dict:
    """The ``tsid`` benchmark object (docs/DESIGN.md "Machine-readable output")."""
    return {"benchmark": "tsid", "cases": cases(quick)}
