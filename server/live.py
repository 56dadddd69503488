"""The live control loop: the robot in simulation, driven at a fixed rate in its own thread.

Each cycle reads the simulated state, computes joint velocities that move the
end effectors toward their targets, integrates them into the servos' position
reference (velocity-level control on stiff joint servos, section 6.2.2) and
advances the physics. The end-effector targets come from the scene's gizmos or
from a trajectory being executed (a reproduction).

The controller here is a weighted damped-least-squares step over the stacked
world-aligned frame Jacobians with a posture term in the null space (2.6, 2.7
with one level); :class:`HandFollower` keeps it self-contained so the studio runs
before any scene of :mod:`wbc` is configured.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robots import Robot
from wbc.sim import Simulation, SimulationDiverged

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class LoopStats:
    """Counters of the live loop.

    Attributes:
        rate_hz: nominal control rate (Hz).
        measured_hz: cycles per second over the last second of wall time.
        cycles: cycles run since start.
        missed_deadlines: cycles that started more than one period late.
        last_cycle_us: compute time of the last cycle (µs).
        sim_time: simulated time (s).
        diverged: simulation divergences caught (state restored each time).
    """

    rate_hz: float
    measured_hz: float
    cycles: int
    missed_deadlines: int
    last_cycle_us: float
    sim_time: float
    diverged: int


class HandFollower:
    """Joint velocities that move task frames toward world targets, posture in the null space.

    ``q̇ = J⁺_λ K e + (I − J⁺_λ J) k_p (q₀ − q)`` with ``J⁺_λ = Jᵀ (J Jᵀ + λ² I)⁻¹``,
    ``e`` the world-aligned position error and rotation vector ``log(R_d Rᵀ)`` of each
    frame, and ``q̇`` clipped to the velocity limits.

    Args:
        robot: the catalog robot (fixed base).
        frames: task frames to follow.
        gain: task gain K (1/s).
        posture_gain: null-space posture gain k_p (1/s).
        damping: λ (m or rad).
    """

    def __init__(self, robot: Robot, frames: list[str], gain: float = 4.0,
                 posture_gain: float = 1.0, damping: float = 0.02):  # fmt: skip
        for name, value in (("gain", gain), ("posture_gain", posture_gain), ("damping", damping)):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be non-negative and finite, got {value}")
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.frames = list(frames)
        self.frame_ids = [robot.frame_id(f) for f in self.frames]
        self.gain = gain
        self.posture_gain = posture_gain
        self.damping = damping
        self.q_posture = robot.q0.copy()
        self._vlim = robot.velocity_limit
        self._J = np.zeros((6 * len(self.frames), self.model.nv))
        self._e = np.zeros(6 * len(self.frames))

    def poses(self, q: np.ndarray) -> dict[str, pin.SE3]:
        """World poses of the frames at ``q``."""
        pin.framesForwardKinematics(self.model, self.data, q)
        pairs = zip(self.frames, self.frame_ids, strict=True)
        return {f: self.data.oMf[i].copy() for f, i in pairs}

    def compute(self, q: np.ndarray, targets: dict[str, pin.SE3]) -> np.ndarray:
        """Return the actuated joint velocities (rad/s) for configuration ``q``."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J, e = self._J, self._e
        rows = []
        for k, (f, fid) in enumerate(zip(self.frames, self.frame_ids, strict=True)):
            target = targets.get(f)
            if target is None:
                continue
            m = data.oMf[fid]
            J[6 * k : 6 * k + 6] = pin.getFrameJacobian(model, data, fid, _LWA)
            e[6 * k : 6 * k + 3] = target.translation - m.translation
            e[6 * k + 3 : 6 * k + 6] = pin.log3(target.rotation @ m.rotation.T)
            rows.extend(range(6 * k, 6 * k + 6))
        posture = self.posture_gain * pin.difference(model, q, self.q_posture)
        if rows:
            Js, es = J[rows], self.gain * e[rows]
            A = Js @ Js.T + self.damping**2 * np.eye(len(rows))
            Jpinv = np.linalg.solve(A, Js).T
            qd = Jpinv @ es + posture - Jpinv @ (Js @ posture)
        else:
            qd = posture
        qd = qd[self.robot.actuated_v]
        # Scale the whole vector, not per joint, so the end-effector direction is kept.
        over = np.max(np.abs(qd) / self._vlim)
        return qd / over if over > 1.0 else qd


class LiveLoop:
    """The robot simulation, controlled at ``rate_hz`` on a thread.

    Args:
        robot: the catalog robot.
        frames: end-effector task frames the gizmos drive.
        rate_hz: control rate (Hz); physics runs at the model's 1 kHz, so
            ``1000 / rate_hz`` steps per cycle.
    """

    def __init__(self, robot: Robot, frames: list[str], rate_hz: float = 250.0):
        if not np.isfinite(rate_hz) or not 1.0 <= rate_hz <= 1000.0:
            raise ValueError(f"rate_hz must be in [1, 1000], got {rate_hz}")
        self.robot = robot
        self.sim = Simulation(robot)
        self.rate_hz = float(rate_hz)
        self.substeps = max(1, round(1.0 / (self.sim.dt * self.rate_hz)))
        self.period = self.substeps * self.sim.dt
        self.controller = HandFollower(robot, frames)
        self.frames = list(frames)
        self._lock = threading.Lock()
        self._q_ref = self.sim.joint_positions
        self._targets = self.controller.poses(self.sim.q)
        self._trajectory: tuple[float, np.ndarray, dict[str, list[pin.SE3]]] | None = None
        self._state = (self.sim.time, self.sim.q, self.sim.v)
        self._hooks: list[Callable[[float, np.ndarray, np.ndarray], None]] = []
        self._cycles = 0
        self._missed = 0
        self._diverged = 0
        self._last_us = 0.0
        self._window: list[float] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.version = 0  # increases every cycle; viewers redraw when it changes

    # -- control inputs ----------------------------------------------------------------
    def set_target(self, frame: str, pose: pin.SE3) -> None:
        """Move one end-effector target (world frame); cancels a running trajectory."""
        if frame not in self.frames:
            raise KeyError(f"frame {frame!r} is not driven; driven frames: {self.frames}")
        if not (np.all(np.isfinite(pose.translation)) and np.all(np.isfinite(pose.rotation))):
            raise ValueError(f"target of {frame!r} must be finite")
        with self._lock:
            self._trajectory = None
            self._targets[frame] = pose.copy()

    def targets(self) -> dict[str, pin.SE3]:
        """Current end-effector targets (world)."""
        with self._lock:
            return {f: p.copy() for f, p in self._targets.items()}

    def play(self, times: np.ndarray, poses: dict[str, list[pin.SE3]]) -> None:
        """Execute a trajectory: targets follow ``poses[frame][k]`` at ``times[k]`` (s from now)."""
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or times.size < 2 or np.any(np.diff(times) <= 0):
            raise ValueError("times must be increasing with at least two samples")
        for f, seq in poses.items():
            if f not in self.frames or len(seq) != times.size:
                raise ValueError(f"poses[{f!r}] must be a driven frame with {times.size} poses")
        with self._lock:
            self._trajectory = (self.sim.time, times - times[0], poses)

    @property
    def playing(self) -> bool:
        """Whether a trajectory is being executed."""
        with self._lock:
            return self._trajectory is not None

    def reset(self, q: np.ndarray | None = None) -> None:
        """Put the robot back to ``q`` (default posture) at rest, targets at its hands."""
        with self._lock:
            self.sim.reset(q)
            self._q_ref = self.sim.joint_positions
            self._targets = self.controller.poses(self.sim.q)
            self._trajectory = None
            self._state = (self.sim.time, self.sim.q, self.sim.v)

    def add_hook(self, hook: Callable[[float, np.ndarray, np.ndarray], None]) -> None:
        """Call ``hook(t, q, v)`` after every cycle on the loop thread (keep it short)."""
        with self._lock:
            self._hooks.append(hook)

    def remove_hook(self, hook) -> None:
        """Stop calling ``hook``."""
        with self._lock:
            if hook in self._hooks:
                self._hooks.remove(hook)

    def state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Latest ``(t, q, v)`` (copies)."""
        with self._lock:
            t, q, v = self._state
        return t, q.copy(), v.copy()

    def stats(self) -> LoopStats:
        """Counters of the loop."""
        with self._lock:
            now = time.monotonic()
            measured = sum(1 for w in self._window if now - w <= 1.0)
            return LoopStats(self.rate_hz, float(measured), self._cycles, self._missed,
                             self._last_us, self._state[0], self._diverged)  # fmt: skip

    # -- the loop ----------------------------------------------------------------------
    def cycle(self) -> None:
        """Run one control cycle (the thread calls this every period)."""
        start = time.perf_counter()
        with self._lock:
            q = self.sim.q
            targets = self._targets
            if self._trajectory is not None:
                t0, times, poses = self._trajectory
                k = int(np.searchsorted(times, self.sim.time - t0))
                if k >= times.size:
                    k = times.size - 1
                    self._trajectory = None
                for f, seq in poses.items():
                    targets[f] = seq[k]
            qd = self.controller.compute(q, targets)
            self._q_ref = self._q_ref + qd * self.period
            lo, hi = self.robot.position_limits
            self._q_ref = np.clip(self._q_ref, lo, hi)
            self.sim.set_position_reference(self._q_ref, qd)
            try:
                self.sim.step(self.substeps)
            except SimulationDiverged:
                self._diverged += 1
                self._q_ref = self.sim.joint_positions
            self._state = (self.sim.time, self.sim.q, self.sim.v)
            hooks = list(self._hooks)
            self._cycles += 1
            self.version += 1
        t, q, v = self._state
        for hook in hooks:
            hook(t, q, v)
        self._last_us = (time.perf_counter() - start) * 1e6

    def _run(self) -> None:
        deadline = time.monotonic()
        while not self._stop.is_set():
            self.cycle()
            now = time.monotonic()
            with self._lock:
                self._window.append(now)
                if len(self._window) > 2 * self.rate_hz:
                    del self._window[: len(self._window) - int(2 * self.rate_hz)]
            deadline += self.period
            if now > deadline + self.period:
                # More than a period late: count it and resynchronize instead of bursting.
                with self._lock:
                    self._missed += 1
                deadline = now
                continue
            self._stop.wait(max(0.0, deadline - time.monotonic()))

    def start(self) -> None:
        """Start the loop thread."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="live-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
