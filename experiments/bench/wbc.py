"""``wbc-studio bench wbc``: one WBC cycle of wbc-studio against pink and mink.

The same problems run in one process through the three libraries:

* ``panda/1-task``: the hand pose (6-D) plus a posture task, joint position and
  velocity limits;
* ``dual_panda/3-tasks``: left hand, right hand, right hand relative to the left
  (all 6-D) plus posture, position and velocity limits;
* ``dual_panda/3-tasks-random``: the same problem from unrelated random
  configurations (joints uniform within 5-95 % of their range), every target
  3 cm and 0.1 rad away from where its frame is, ``dt`` = 0.1 s. Each library
  solves them in sequence, so each solve starts from the previous, unrelated
  answer as a warm start would. ``max_rel_err_to_cold`` is the largest relative
  difference of an answer from a cold solve of the same problem (a fresh
  wbc-studio solver), computed outside the timer. A peer backend that gives up
  on one of the problems is left out (``failed_backends``).

Hand targets of the tracking cases move on a 5 cm circle (the relative target
stays fixed). A cycle is what a controller does every period: set the
targets, update the model from the configuration, build the problem, solve it
and integrate ``q ← q ⊕ q̇ dt`` (kinematically, no physics). wbc-studio runs the
``velocity_qp`` scene with the ``qp`` solver (daqp); pink and mink run with each
QP backend that ``qpsolvers`` offers, and the fastest one is reported (field
``backend``). mink uses its own MuJoCo model, ``robot.mj_model``, and gets its
targets as mink ``SE3`` (converted outside the timed part).
``tracking_error_m`` is the mean position error of the first task over the
timed cycles (computed outside the timer): the three libraries really solve
the problem, with their own gains.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

DT = 0.002
RADIUS = 0.05
PERIOD = 2.0  # s per circle
POSTURE_WEIGHT = 1e-2
# pink's and mink's task gain 1 removes the whole error in one period: K_p = 1/dt
GAIN = 1.0 / DT

CASES = {
    "panda/1-task": ("panda", [("hand", "world", "hand")]),
    "dual_panda/3-tasks": (
        "dual_panda",
        [
            ("left", "world", "left_hand"),
            ("right", "world", "right_hand"),
            ("rel", "left_hand", "right_hand"),
        ],
    ),
}


def _targets(start: dict[str, pin.SE3], moving: set[str], n: int) -> list[dict[str, pin.SE3]]:
    """Per cycle, the target of every task: moving ones on a 5 cm circle in y-z."""
    out = []
    for k in range(n):
        phase = 2 * np.pi * k * DT / PERIOD
        offset = RADIUS * np.array([0.0, np.cos(phase) - 1.0, np.sin(phase)])
        step = {}
        for name, M in start.items():
            T = pin.SE3(M)
            if name in moving:
                T.translation = M.translation + offset
            step[name] = T
        out.append(step)
    return out


#: random-problem cases: case -> (tracking case it shares tasks with, period dt in s)
RANDOM_CASES = {"dual_panda/3-tasks-random": ("dual_panda/3-tasks", 0.1)}
RANDOM_DISTANCE = (0.03, 0.1)  # m, rad: how far each target is from its frame


class _Ours:
    impl = "wbc-studio"

    def __init__(self, robot, tasks, dt: float = DT):
        from wbc.composition import build
        from wbc.spec import ControllerSpec

        self.robot = robot
        self.q = robot.q0.copy()
        self.dt = dt
        pose = {"type": "pose", "velocity": {"kp": 1.0 / dt}}
        spec = ControllerSpec.from_dict(
            {
                "robot": robot.name,
                "rate_hz": 1.0 / dt,
                "tasks": [
                    {
                        "name": name,
                        "type": "cartesian",
                        "root": root,
                        "tip": tip,
                        "controller": pose,
                    }
                    for name, root, tip in tasks
                ]
                + [
                    {
                        "name": "posture",
                        "type": "joint",
                        "joints": "actuated",
                        "weights": POSTURE_WEIGHT,
                        "controller": {
                            "type": "joint",
                            "target": "default",
                            "velocity": {"kp": 1.0 / dt},
                        },
                    }
                ],
                "scene": {"type": "velocity_qp"},
                "solver": {"type": "qp"},
            }
        )
        wbc = build(spec, robot)
        self.model, self.scene, self.solver = wbc.model, wbc.scene, wbc.solver
        self.model.update(self.q)
        self.bindings = list(wbc.bindings.values())
        self.by_name = wbc.bindings
        self.start = {name: self.model.relative_pose(root, tip) for name, root, tip in tasks}
        self.backend = self.solver.backend

    def cycle(self, targets: dict[str, pin.SE3]) -> None:
        for name, T in targets.items():
            self.by_name[name].set_target(pose=T)
        model = self.model
        model.update(self.q)
        for b in self.bindings:
            b.update(model)
        x = self.solver.solve(self.scene.build_problem())
        self.q = pin.integrate(model.model, self.q, x * DT)

    def solve_at(self, q: np.ndarray, targets: dict[str, pin.SE3]) -> np.ndarray:
        """The joint velocity for configuration ``q`` and these targets (no integration)."""
        for name, T in targets.items():
            self.by_name[name].set_target(pose=T)
        model = self.model
        model.update(q)
        for b in self.bindings:
            b.update(model)
        return self.solver.solve(self.scene.build_problem())

    def cold_at(self, q: np.ndarray, targets: dict[str, pin.SE3]) -> np.ndarray:
        """:meth:`solve_at` by a fresh solver (no warm start)."""
        from wbc.solvers import QPSolver

        warm, self.solver = self.solver, QPSolver()
        try:
            return self.solve_at(q, targets).copy()
        finally:
            self.solver = warm

    def fallbacks(self) -> int:
        return self.solver.fallback_count

    def position_error(self, targets) -> float:
        name, T = next(iter(targets.items()))
        task = self.by_name[name].task
        self.model.update(self.q)  # the integrated q (pink and mink update on integration)
        return float(
            np.linalg.norm(
                self.model.relative_pose(task.root, task.tip).translation - T.translation
            )
        )


class _Pink:
    impl = "pink"

    def __init__(self, robot, tasks, backend, dt: float = DT):
        from learning.optional import require

        pink = require("pink")
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask, RelativeFrameTask

        self.pink = pink
        self.backend = backend
        self.dt = dt
        model = robot.model
        self.cfg = pink.Configuration(model, model.createData(), robot.q0.copy())
        self.tasks = {}
        for name, root, tip in tasks:
            tip_f = robot.frames[tip]
            if root == "world":
                t = FrameTask(tip_f, position_cost=1.0, orientation_cost=1.0)
            else:
                t = RelativeFrameTask(
                    tip_f, robot.frames[root], position_cost=1.0, orientation_cost=1.0
                )
            t.set_target_from_configuration(self.cfg)
            self.tasks[name] = t
        self.frames = {name: (robot.frames[root], robot.frames[tip]) for name, root, tip in tasks}
        posture = PostureTask(cost=POSTURE_WEIGHT)
        posture.set_target(robot.q0)
        self.all_tasks = [*self.tasks.values(), posture]
        self.limits = [ConfigurationLimit(model), VelocityLimit(model)]

    def position_error(self, targets) -> float:
        name, T = next(iter(targets.items()))
        root, tip = self.frames[name]
        M = (
            self.cfg.get_transform(tip, root)
            if root != "universe"
            else (self.cfg.get_transform_frame_to_world(tip))
        )
        return float(np.linalg.norm(M.translation - T.translation))

    def cycle(self, targets):
        for name, T in targets.items():
            self.tasks[name].set_target(T)
        v = self.pink.solve_ik(
            self.cfg, self.all_tasks, DT, solver=self.backend, limits=self.limits
        )
        self.cfg.integrate_inplace(v, DT)

    def solve_at(self, q, targets):
        self.cfg.update(q)
        for name, T in targets.items():
            self.tasks[name].set_target(T)
        return self.pink.solve_ik(
            self.cfg, self.all_tasks, self.dt, solver=self.backend, limits=self.limits
        )


class _Mink:
    impl = "mink"

    def __init__(self, robot, tasks, backend, dt: float = DT):
        from learning.optional import require

        mink = require("mink")
        self.mink = mink
        self.backend = backend
        self.dt = dt
        self.robot = robot
        mj = robot.mj_model
        self.cfg = mink.Configuration(mj)
        self.cfg.update(robot.q_to_mj(robot.q0))
        self.tasks = {}
        for name, root, tip in tasks:
            tip_f = robot.frames[tip]
            if root == "world":
                t = mink.FrameTask(tip_f, "site", position_cost=1.0, orientation_cost=1.0)
            else:
                t = mink.RelativeFrameTask(
                    tip_f,
                    "site",
                    robot.frames[root],
                    "site",
                    position_cost=1.0,
                    orientation_cost=1.0,
                )
            t.set_target_from_configuration(self.cfg)
            self.tasks[name] = t
        self.frames = {name: (robot.frames[root], robot.frames[tip]) for name, root, tip in tasks}
        posture = mink.PostureTask(mj, cost=POSTURE_WEIGHT)
        posture.set_target_from_configuration(self.cfg)
        self.all_tasks = [*self.tasks.values(), posture]
        vmax = {
            j: float(v) for j, v in zip(robot.actuated_joints, robot.velocity_limit, strict=True)
        }
        self.limits = [mink.ConfigurationLimit(mj), mink.VelocityLimit(mj, vmax)]

    def prepare(self, targets):
        # mink users hold mink SE3 targets: convert outside the timed cycle
        SE3 = self.mink.SE3
        return [{k: SE3.from_matrix(T.homogeneous) for k, T in step.items()} for step in targets]

    def position_error(self, targets) -> float:
        name, T = next(iter(targets.items()))
        root, tip = self.frames[name]
        M = self.cfg.get_transform_frame_to_world(tip, "site")
        if root != "universe":
            M = self.cfg.get_transform_frame_to_world(root, "site").inverse() @ M
        return float(np.linalg.norm(M.translation() - T.translation()))

    def cycle(self, targets):
        for name, T in targets.items():
            self.tasks[name].set_target(T)
        v = self.mink.solve_ik(self.cfg, self.all_tasks, DT, self.backend, limits=self.limits)
        self.cfg.integrate_inplace(v, DT)

    def prepare_random(self, problems):
        SE3 = self.mink.SE3
        return [
            (self.robot.q_to_mj(q), {k: SE3.from_matrix(T.homogeneous) for k, T in tg.items()})
            for q, tg in problems
        ]

    def solve_at(self, q, targets):
        self.cfg.update(q)
        for name, T in targets.items():
            self.tasks[name].set_target(T)
        return self.mink.solve_ik(
            self.cfg, self.all_tasks, self.dt, self.backend, limits=self.limits
        )


def _time(impl, targets, warmup: int) -> tuple[np.ndarray, float]:
    """Per-cycle wall times (µs) and the mean position error of the first task (m)."""
    if hasattr(impl, "prepare"):
        targets = impl.prepare(targets)
    for k in range(warmup):
        impl.cycle(targets[k])
    out = np.empty(len(targets) - warmup)
    err = np.empty(len(targets) - warmup)
    perf = time.perf_counter_ns
    for k in range(warmup, len(targets)):
        tk = targets[k]
        t0 = perf()
        impl.cycle(tk)
        out[k - warmup] = (perf() - t0) * 1e-3
        err[k - warmup] = impl.position_error(tk)  # outside the timed part
    return out, float(err.mean())


def _random_problems(robot, tasks, n: int, seed: int = 0):
    """``n`` pairs (configuration, targets): random joints, targets 3 cm / 0.1 rad away."""
    from wbc.robot_model import RobotModel

    rng = np.random.default_rng(seed)
    model = RobotModel(robot)
    qmin, qmax = robot.position_limits
    act = np.asarray(robot.actuated_q)
    dist, angle = RANDOM_DISTANCE
    out = []
    for _ in range(n):
        q = robot.q0.copy()
        q[act] = qmin[act] + rng.uniform(0.05, 0.95, len(act)) * (qmax[act] - qmin[act])
        model.update(q)
        targets = {}
        for name, root, tip in tasks:
            M = model.relative_pose(root, tip)
            d, a = rng.normal(size=3), rng.normal(size=3)
            T = pin.SE3(
                M.rotation @ pin.exp3(angle * a / np.linalg.norm(a)),
                M.translation + dist * d / np.linalg.norm(d),
            )
            targets[name] = T
        out.append((q, targets))
    return out


def _time_random(impl, problems) -> np.ndarray:
    """Per-solve wall times (µs) over ``problems`` solved in sequence."""
    if hasattr(impl, "prepare_random"):
        problems = impl.prepare_random(problems)
    for q, tg in problems[:5]:
        impl.solve_at(q, tg)
    out = np.empty(len(problems))
    perf = time.perf_counter_ns
    for k, (q, tg) in enumerate(problems):
        t0 = perf()
        impl.solve_at(q, tg)
        out[k] = (perf() - t0) * 1e-3
    return out


def _random_rows(case: str, robot, tasks, dt: float, n: int, backends) -> list[dict]:
    problems = _random_problems(robot, tasks, n)
    ours = _Ours(robot, tasks, dt)
    samples = _time_random(ours, problems)
    fallbacks = ours.fallbacks()
    # exactness, outside the timer: the warm-started answers against cold solves
    check = _Ours(robot, tasks, dt)
    worst = 0.0
    for q, tg in problems:
        warm = check.solve_at(q, tg).copy()
        cold = check.cold_at(q, tg)
        worst = max(worst, float(np.linalg.norm(warm - cold) / max(np.linalg.norm(cold), 1e-12)))
    rows = [
        _row(
            case,
            ours.impl,
            samples,
            backend=ours.solver.backend,
            fallbacks=fallbacks,
            max_rel_err_to_cold=worst,
        )
    ]
    for cls in (_Pink, _Mink):
        best, failed = None, []
        for backend in backends:
            try:
                s = _time_random(cls(robot, tasks, backend, dt), problems)
            except Exception as exc:  # noqa: BLE001 - a backend that gives up on a problem
                failed.append(f"{backend}: {type(exc).__name__}")
                continue
            if best is None or np.median(s) < np.median(best[1]):
                best = (backend, s)
        if best is not None:
            rows.append(_row(case, cls.impl, best[1], backend=best[0], failed_backends=failed))
    return rows


def _row(case: str, impl: str, samples: np.ndarray, **extra) -> dict:
    return {
        "case": case,
        "impl": impl,
        "median_us": float(np.median(samples)),
        "p99_us": float(np.percentile(samples, 99)),
        "n": int(samples.size),
        **extra,
    }


def run(quick: bool = False) -> dict:
    """Run the arm cases through wbc-studio, pink and mink, and the g1 TSID cases.

    Returns:
        The docs/DESIGN.md object; pink and mink have no TSID, so the ``g1/tsid-*`` rows
        are wbc-studio only (full and reduced form).
    """
    import robots
    from learning.optional import require

    qpsolvers = require("qpsolvers")
    require("pink")
    require("mink")

    n, warmup = (300, 50) if quick else (3000, 300)
    backends = [
        b for b in ("daqp", "proxqp", "quadprog", "osqp") if b in qpsolvers.available_solvers
    ]
    cases = []
    for case, (robot_name, tasks) in CASES.items():
        robot = robots.load(robot_name)
        ours = _Ours(robot, tasks)
        moving = {name for name, root, _ in tasks if root == "world"}
        targets = _targets(ours.start, moving, n + warmup)
        samples, err = _time(ours, targets, warmup)
        cases.append(
            _row(
                case,
                ours.impl,
                samples,
                backend=ours.backend,
                fallbacks=ours.fallbacks(),
                tracking_error_m=err,
            )
        )
        for cls in (_Pink, _Mink):
            best = None
            for backend in backends:
                s, e = _time(cls(robot, tasks, backend), targets, warmup)
                if best is None or np.median(s) < np.median(best[1]):
                    best = (backend, s, e)
            cases.append(_row(case, cls.impl, best[1], backend=best[0], tracking_error_m=best[2]))
    for case, (tracking, dt) in RANDOM_CASES.items():
        robot_name, tasks = CASES[tracking]
        cases += _random_rows(case, robots.load(robot_name), tasks, dt, n // 3, backends)
    from experiments.bench import tsid

    cases += tsid.cases(quick)  # humanoid acceleration_tsid rows (issue 4), no peer runs it
    ours_median = {r["case"]: r["median_us"] for r in cases if r["impl"] == "wbc-studio"}
    for r in cases:
        r["ratio_to_wbc_studio"] = r["median_us"] / ours_median[r["case"]]
    return {
        "benchmark": "wbc",
        "cases": cases,
        "backends": backends,
        "budget_us": {
            "panda/1-task": 50.0,
            "dual_panda/3-tasks": 120.0,
            "g1/tsid-full": 1.5 * tsid.TSID_CPP_US,
            "g1/tsid-reduced": 1.2 * tsid.TSID_CPP_US,
        },
        "budget_ratio_to_peers": {"dual_panda/3-tasks": 3.0, "dual_panda/3-tasks-random": 2.0},
        "tsid_cpp_us": tsid.TSID_CPP_US,
    }
