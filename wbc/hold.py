"""Posture-holding simulation: the ``wbc-studio sim`` command (and the ``sim`` benchmark)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class HoldResult:
    """Summary of a posture-holding run.

    Attributes:
        robot: robot name.
        seconds: simulated time (s).
        joint_drift: largest deviation of an actuated joint from the posture (rad).
        base_drift: displacement of the root body's origin (m) for floating bases, else 0.
        base_height_change: change of the root's height (m) for floating bases, else 0.
        real_time_factor: simulated seconds per wall-clock second.
        step_us: median wall time of one physics step (µs).
    """

    robot: str
    seconds: float
    joint_drift: float
    base_drift: float
    base_height_change: float
    real_time_factor: float
    step_us: float

    def format(self) -> str:
        """Return a short human-readable summary."""
        text = (
            f"{self.robot}: held the default posture for {self.seconds:.2f} s simulated\n"
            f"  largest joint drift  {self.joint_drift * 1e3:8.3f} mrad\n"
        )
        if self.base_drift:
            text += (
                f"  base drift           {self.base_drift * 1e3:8.3f} mm "
                f"(height change {self.base_height_change * 1e3:+.3f} mm)\n"
            )
        return text + (
            f"  real-time factor     {self.real_time_factor:8.1f}x "
            f"(median physics step {self.step_us:.1f} µs)"
        )


def hold_posture(
    name: str, seconds: float, cache_dir: Path | None = None, progress: bool = False
) -> HoldResult:
    """Simulate robot ``name`` holding its default posture under the joint servos."""
    import robots
    from wbc.sim import Simulation

    if not np.isfinite(seconds) or seconds <= 0:
        raise ValueError(f"seconds must be positive, got {seconds}")
    robot = robots.load(name, cache_dir=cache_dir)
    sim = Simulation(robot)
    q0 = robot.q0.copy()
    steps = int(round(seconds / sim.dt))
    chunk = max(1, steps // 100)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", desc=f"sim {name}", leave=False)
    durations = []
    start = time.perf_counter()
    done = 0
    while done < steps:
        n = min(chunk, steps - done)
        t0 = time.perf_counter()
        sim.step(n)
        durations.append((time.perf_counter() - t0) / n)
        done += n
        if bar:
            bar.update(n)
    wall = time.perf_counter() - start
    if bar:
        bar.close()
    q = sim.q
    base = np.linalg.norm(q[:3] - q0[:3]) if robot.floating_base else 0.0
    height = float(q[2] - q0[2]) if robot.floating_base else 0.0
    drift = float(np.max(np.abs(q[robot.actuated_q] - q0[robot.actuated_q])))
    return HoldResult(
        name,
        steps * sim.dt,
        drift,
        float(base),
        height,
        steps * sim.dt / wall,
        float(np.median(durations) * 1e6),
    )
