"""``wbc-studio bench rollouts``: rollouts per second and the wall time of a CMA-ES study.

Cases (µs):

- ``rollout/kinematic``: one 200-step *Rotate Object* rollout on ``dual_panda``
  (3 Cartesian tasks, one weighted level with the hls damping, q integrated
  exactly), amortized over a batch of 50 candidates advanced together.
- ``rollout/kinematic-single``: the same rollout on the ``wbc`` objects
  (RobotModel, CartesianTask, velocity scene, hls solver), one candidate.
- ``rollout/mujoco``: the same rollout on the MuJoCo servos (1 kHz physics).
- ``distance/coal`` and ``distance/mujoco``: one per-link distance query of
  ``panda`` (10 links) against four obstacles (sphere, box, capsule, hull).
- ``cmaes/30k-study``: CMA-ES popsize 100 on the local worker pool (2 workers),
  or on a Ray cluster with ``ray_address`` (``--ray-address``), for the 300
  generations of 5.2.3 (30,000 rollouts of 200 steps; the thesis says 90,000).
  The row names where the rollouts ran (``backend``: ``local`` or ``ray``, and
  ``workers``). Unless ``full`` is set it runs a few generations and
  extrapolates linearly; the row then says ``"extrapolated": true`` with the
  generations measured. ``single_core_s`` projects the study from the batched
  rollout's cost on one core (``rollout/kinematic`` × 30,000), the time the
  study needs per core when nothing else runs on the machine; ``single_core_cpu_s``
  the same from the rollout's CPU time (``cpu_median_us``), which a shared machine's
  load does not inflate, and ``load_average`` the machine's load when it ran.
"""

from __future__ import annotations

import os
import time

import numpy as np


def _row(case: str, impl: str, samples: list[float], **extra) -> dict:
    a = np.asarray(samples) * 1e6
    return {
        "case": case,
        "impl": impl,
        "median_us": float(np.median(a)),
        "p99_us": float(np.percentile(a, 99)),
        "n": len(a),
        **extra,
    }


def _time(fn, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def run(quick: bool = False, full: bool = False, ray_address: str | None = None) -> dict:
    """Run the benchmark.

    Args:
        quick: fewer samples and generations.
        full: run all 300 generations of the study (no extrapolation).
        ray_address: run the study's rollouts on this Ray cluster (``"local"``
            starts a local Ray instance) instead of the local worker pool.
    """
    import pinocchio as pin

    import robots
    from experiments.chapter5.scenarios import rotate_object, rotate_object_priorities
    from learning.optim import CMAES, LocalBackend, PriorityEncoding, RayBackend, f1
    from learning.optim.problems import PriorityProblem
    from learning.optim.rollouts import Rollout, WBCParameters
    from wbc.collision import Box, Capsule, ConvexHull, RobotObstacleDistance, Sphere

    cases = []
    params = WBCParameters(
        kp=dict.fromkeys(("left", "right", "keep"), 2.0),
        weight=dict.fromkeys(("left", "right", "keep"), 1.0),
        saturation=dict.fromkeys(("left", "right", "keep"), 0.5),
    )
    seeds = rotate_object_priorities()
    enc = PriorityEncoding(seeds)
    pri = enc.profiles(np.zeros((1, enc.dimension)), np.linspace(0, 1, 200))[0]
    from learning.optim.batched import BatchedKinematicRollout

    batch = 50  # what each of 2 workers gets from a population of 100
    bk = BatchedKinematicRollout(rotate_object())
    W = np.repeat(pri[None], batch, axis=0)
    bk.run(params, W[:2])
    per, per_cpu = [], []
    for _ in range(2 if quick else 5):
        t, c = time.perf_counter(), time.thread_time()
        bk.run(params, W)
        per.append((time.perf_counter() - t) / batch)
        per_cpu.append((time.thread_time() - c) / batch)
    # CPU time of this thread: what a rollout costs whatever else shares the cores
    cpu_us = float(np.median(per_cpu)) * 1e6
    cases.append(_row("rollout/kinematic", "wbc-studio", per, batch=batch, cpu_median_us=cpu_us))
    kin = Rollout(rotate_object())
    kin.run(params, pri)
    single = _time(lambda: kin.run(params, pri), 5 if quick else 20)
    cases.append(_row("rollout/kinematic-single", "wbc-studio", single))
    mj = Rollout(rotate_object(integrator="mujoco"))
    cases.append(
        _row("rollout/mujoco", "wbc-studio", _time(lambda: mj.run(params, pri), 2 if quick else 8))
    )

    panda = robots.load("panda")
    rng = np.random.default_rng(0)
    for backend in ("coal", "mujoco"):
        rod = RobotObstacleDistance(
            panda.model, panda.collision_model, backend=backend, mj_spec=panda.mj_spec
        )
        rod.set_obstacle("ball", Sphere(0.08), pin.SE3(np.eye(3), np.array([0.5, 0.2, 0.5])))
        rod.set_obstacle(
            "box", Box((0.05, 0.1, 0.3)), pin.SE3(np.eye(3), np.array([0.3, -0.4, 0.3]))
        )
        rod.set_obstacle("bar", Capsule(0.03, 0.3), pin.SE3(np.eye(3), np.array([-0.3, -0.3, 0.4])))
        rod.set_obstacle("hull", ConvexHull(rng.normal(size=(200, 3)) * 0.05 + [0, 0.5, 0.4]))
        rod.compute(panda.q0)
        samples = _time(lambda rod=rod: rod.compute(panda.q0), 200 if quick else 2000)
        cases.append(_row("distance/panda-10-links-4-obstacles", backend, samples))

    generations = 300 if full else (1 if quick else 3)
    problem = PriorityProblem(rotate_object(), enc, f1(), params)
    started_ray = False
    if ray_address:
        import ray

        started_ray = not ray.is_initialized()
        backend = RayBackend(ray_address)
        backend_name, workers = "ray", backend.n_actors
    else:
        workers = min(2, os.cpu_count() or 1)
        backend, backend_name = LocalBackend(workers), "local"
    with backend:
        backend.evaluate(problem, np.zeros((workers, enc.dimension)))  # start the workers
        t = time.perf_counter()
        res = CMAES(popsize=100, max_generations=generations, seed=0).minimize(
            problem, np.zeros(enc.dimension), backend
        )
        wall = time.perf_counter() - t
    if started_ray:
        ray.shutdown()
    total = wall * 300 / generations
    cases.append(
        _row(
            "cmaes/30k-study",
            "wbc-studio",
            [total],
            extrapolated=not full,
            generations_measured=generations,
            rollouts_measured=res.rollouts,
            backend=backend_name,
            workers=workers,
            best_cost=float(res.best_cost),
            single_core_s=float(np.median(per)) * 30_000,
            single_core_cpu_s=cpu_us * 1e-6 * 30_000,
            load_average=list(os.getloadavg()),
        )
    )
    return {
        "benchmark": "rollouts",
        "cases": cases,
        "note": "cmaes/30k-study: 100 x 300 = 30,000 rollouts (the thesis says 90,000)",
    }
