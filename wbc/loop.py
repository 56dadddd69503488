"""The control loop: controllers + scene + solver on the MuJoCo simulation.

Every control period (default 500 Hz) the loop reads ``q``, ``q̇`` from the
simulation, updates the robot model once, runs the bindings (controllers →
task references and weights), builds the scene's problem, solves it and applies
the solution; then it advances the physics (default 1 kHz) to the next period.
A velocity scene's ``q̇`` is integrated into the joint position reference of the
servos (section 6.2.2), clamped to the joint limits, with ``q̇`` as velocity
feed-forward.

The loop never stops on bad data: a target with NaN/inf or the wrong shape sent
while it runs is rejected (the task keeps its last valid target), a non-finite
controller output keeps the task's last reference, a non-finite solution holds
the robot; each of these is appended to :attr:`ControlLoop.events`.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .bindings import Binding
from .scenes.base import Scene
from .sim import Simulation
from .solvers.base import Solver

__all__ = ["ControlLoop", "Loop", "LoopEvent"]


@dataclass(frozen=True)
class LoopEvent:
    """Something the loop handled instead of failing.

    Attributes:
        time: simulated time (s).
        task: task name, or ``""`` for the whole loop.
        kind: ``"rejected_target"``, ``"nonfinite_output"`` or ``"nonfinite_solution"``.
        message: what happened.
    """

    time: float
    task: str
    kind: str
    message: str


class Loop(ABC):
    """What every control loop shares: rate, bindings, events, setpoints and running.

    Args:
        sim: the simulation (its robot must be the scene model's robot).
        scene: the scene (owns the robot model and the tasks).
        solver: the solver.
        bindings: controller bindings, at most one per task.
        rate: control rate (Hz); the physics rate must be an integer multiple.

    Raises:
        ValueError: bad rate, a binding for a task that is not in the scene, two
            bindings for one task.
    """

    def __init__(
        self,
        sim: Simulation,
        scene: Scene,
        solver: Solver,
        bindings: Sequence[Binding] = (),
        rate: float = 500.0,
    ):
        if not np.isfinite(rate) or rate <= 0:
            raise ValueError(f"rate must be positive, got {rate!r}")
        substeps = 1.0 / (rate * sim.dt)
        if abs(substeps - round(substeps)) > 1e-6 or round(substeps) < 1:
            raise ValueError(
                f"rate {rate} Hz does not divide the physics rate {1.0 / sim.dt:.1f} Hz"
            )
        self._check_scene(sim, scene)
        self.sim, self.scene, self.solver = sim, scene, solver
        self.model = scene.model
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        self.substeps = int(round(substeps))
        self.bindings: dict[str, Binding] = {}
        for b in bindings:
            name = b.task.name
            if scene.task(name) is not b.task:
                raise ValueError(f"binding for task {name!r}: the task is not the scene's task")
            if name in self.bindings:
                raise ValueError(f"two bindings for task {name!r}")
            self.bindings[name] = b
        self._binding_list = list(self.bindings.values())
        robot = self.model.robot
        self._act_q = np.asarray(robot.actuated_q, dtype=int)
        self._act_v = np.asarray(robot.actuated_v, dtype=int)
        self._qmin, self._qmax = robot.position_limits
        #: events handled by the loop (most recent last, at most 1000)
        self.events: deque[LoopEvent] = deque(maxlen=1000)
        self.solution = np.zeros(scene.n)
        self.solve_time = 0.0
        self.cycle_time = 0.0
        self.cycles = 0
        self.reset_reference()

    @abstractmethod
    def _check_scene(self, sim: Simulation, scene: Scene) -> None:
        """Raise ``ValueError`` for a scene (or robot) this loop cannot run."""

    @abstractmethod
    def reset_reference(self) -> None:
        """Restart the references from the simulation's current state."""

    @abstractmethod
    def step(self) -> np.ndarray:
        """One control cycle plus the physics steps up to the next one."""

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self.sim.time

    @property
    def fallback_count(self) -> int:
        """Cycles in which the solver used its fallback."""
        return self.solver.fallback_count

    def set_target(self, task: str, **target) -> bool:
        """Send a setpoint to the binding of ``task`` (keywords as its ``set_target``).

        Never raises for bad values while running: the target is rejected, the task
        keeps its last valid target and an event is recorded.

        Returns:
            Whether the target was accepted.

        Raises:
            KeyError: ``task`` has no binding (a configuration error).
        """
        return self._deliver(task, lambda binding: binding.set_target(**target))

    def set_reference(self, task: str, reference) -> bool:
        """Send a typed setpoint to the binding of ``task``.

        ``reference`` is the binding's ``reference_type`` (e.g.
        :class:`~wbc.bindings.PoseReference`). Never raises for bad values while running
        (see :meth:`set_target`).

        Returns:
            Whether the reference was accepted.

        Raises:
            KeyError: ``task`` has no binding (a configuration error).
        """
        return self._deliver(task, lambda binding: binding.set_reference(reference))

    def _deliver(self, task: str, send) -> bool:
        # One place for both setpoint forms: a bad value is an event, never an exception.
        binding = self.bindings.get(task)
        if binding is None:
            bound = ", ".join(self.bindings)
            raise KeyError(f"no controller bound to task {task!r}; bound: {bound}")
        try:
            send(binding)
        except (ValueError, TypeError) as err:
            self.events.append(LoopEvent(self.sim.time, task, "rejected_target", str(err)))
            return False
        return True

    def _update_bindings(self, level: str) -> None:
        """Run every binding on the updated model (task references and weights)."""
        model, sim = self.model, self.sim
        for b in self._binding_list:
            if not b.update(model, level):
                self.events.append(
                    LoopEvent(
                        sim.time,
                        b.task.name,
                        "nonfinite_output",
                        "controller output not finite; last reference kept",
                    )
                )

    def _solve_or_hold(self) -> np.ndarray:
        """Run the bindings and solve the scene's problem (timed in ``solve_time``).

        A non-finite solution is an event and holds the robot (zeros). The solution is
        kept in :attr:`solution` and returned.
        """
        self._update_bindings(self.scene.level)
        t1 = time.perf_counter()
        x = self.solver.solve(self.scene.build_problem())
        self.solve_time = time.perf_counter() - t1
        if not np.isfinite(x).all():
            self.events.append(
                LoopEvent(self.sim.time, "", "nonfinite_solution", "solution not finite; holding")
            )
            x = np.zeros_like(x)
        self.solution[:] = x
        return x

    def run(self, duration: float, callback: Callable[[Loop], None] | None = None) -> None:
        """Run for ``duration`` seconds of simulated time.

        Args:
            duration: simulated seconds (rounded to whole control periods).
            callback: called before every cycle with the loop (set targets here).
        """
        n = int(round(duration * self.rate))
        for _ in range(n):
            if callback is not None:
                callback(self)
            self.step()


class ControlLoop(Loop):
    """Run a velocity scene and a solver on a :class:`~wbc.sim.Simulation` at a fixed rate.

    Arguments as :class:`Loop`.

    Raises:
        ValueError: as :class:`Loop`, and a scene level the loop cannot apply.
    """

    def _check_scene(self, sim: Simulation, scene: Scene) -> None:
        if scene.level != "velocity":
            raise ValueError(f"scene level {scene.level!r} is not supported by ControlLoop")

    # -- state ---------------------------------------------------------------------
    def reset_reference(self) -> None:
        """Restart integration from the simulation's current configuration."""
        self.q_ref = self.sim.q.copy()
        self.solution[:] = 0.0

    @property
    def fallback_count(self) -> int:
        """Cycles in which the solver used its least-squares fallback."""
        return self.solver.fallback_count

    @property
    def task_errors(self) -> dict[str, np.ndarray]:
        """Controller error of each bound task in the last cycle (copies)."""
        return {name: b.error.copy() for name, b in self.bindings.items()}

    @property
    def task_residuals(self) -> dict[str, np.ndarray]:
        """``J q̇ − v_d`` of every task for the last solution."""
        return self.scene.task_residuals(self.solution)

    # -- running ---------------------------------------------------------------------
    def step(self) -> np.ndarray:
        """One control cycle plus the physics steps up to the next one; returns q̇."""
        t0 = time.perf_counter()
        sim, model = self.sim, self.model
        q = sim.q
        model.update(q, sim.v)
        qd = self._solve_or_hold()[: model.nv]
        self.q_ref = pin.integrate(model.model, self.q_ref, qd * self.dt)
        q_act = np.clip(self.q_ref[self._act_q], self._qmin, self._qmax)
        self.q_ref[self._act_q] = q_act
        sim.set_position_reference(q_act, qd[self._act_v])
        self.cycle_time = time.perf_counter() - t0
        sim.step(self.substeps)
        self.cycles += 1
        return qd
