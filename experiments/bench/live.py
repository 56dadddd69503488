"""The ``live`` benchmark: one cycle of the studio's live loop per scene and solver.

A cycle is what the loop thread runs every period (4 ms at 250 Hz): bindings,
the scene's problem, the solve, the servo references or torques, the physics up
to the next cycle and the frame poses for the viewers. The hand moves back and
forth between two targets 5 cm apart so the solver works on a moving problem.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

#: robot name -> end effectors the live loop drives
ROBOT = "dual_panda"
FRAMES = ["left_hand", "right_hand"]


def run(quick: bool = False, load: bool = False) -> dict:
    """Time ``LiveLoop.cycle`` for every scene/solver pair that fits ``dual_panda``.

    With ``load``, measure the loop's deadlines in a loaded studio instead
    (:mod:`experiments.bench.live_load`).

    Returns:
        ``{"benchmark": "live", "cases": [...]}``, one case per scene with the solver as
        ``impl``, in µs per cycle; each case also gives the hand's tracking error at the
        end (m), so a fast but failing controller shows.
    """
    if load:
        from experiments.bench.live_load import run as run_load

        return run_load(quick=quick)
    import robots
    from server.live import LIVE_SCENES, LiveLoop, LoopSettings, check_controller
    from wbc.solvers import SOLVERS

    robot = robots.load(ROBOT)
    loop = LiveLoop(robot, FRAMES, LoopSettings(rate_hz=250.0))
    n = 250 if quick else 1500
    cases = []
    for scene in LIVE_SCENES:
        for solver in SOLVERS:
            try:
                check_controller(robot, scene, solver)
            except ValueError:
                continue
            loop.reset()
            loop.set_controller(scene, solver)
            home = loop.targets()[FRAMES[0]]
            times = np.empty(n)
            goal = home
            for k in range(n):
                if k % 250 == 0:  # a new target every simulated second
                    offset = np.array([0.0, 0.05, 0.0]) * (1 if (k // 250) % 2 == 0 else 0)
                    goal = pin.SE3(home.rotation, home.translation + offset)
                    loop.set_target(FRAMES[0], goal)
                t0 = time.perf_counter()
                loop.cycle()
                times[k] = time.perf_counter() - t0
            error = float(np.linalg.norm(loop.poses()[FRAMES[0]].translation - goal.translation))
            cases.append(
                {
                    "case": f"{ROBOT} {scene}",
                    "impl": solver,
                    "median_us": float(np.median(times) * 1e6),
                    "p99_us": float(np.percentile(times, 99) * 1e6),
                    "n": n,
                    "final_error_m": error,
                }
            )
    loop.set_controller("velocity_qp", "qp")
    return {"benchmark": "live", "cases": cases}
