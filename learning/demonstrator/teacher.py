"""The virtual teacher's hand: timing, hesitations and smooth noise of a human demonstration.

A person guiding a robot does not move like a planner. Three effects are
modelled, each drawn from a seeded ``numpy.random.Generator``:

* **timing**: the nominal duration is scaled by a factor drawn uniformly in
  ``[1 − timing, 1 + timing]`` (±20 % by default);
* **hesitations**: with probability ``hesitation_prob`` the progress slows to a
  stop for 0.15–0.4 s at a random phase and then resumes (a smooth dip of the
  progress rate, so the commanded path stays C¹);
* **hand-like noise**: a sum of a few low-frequency sinusoids (0.3–1.5 Hz, the
  band of human arm tremor-free drift) per translational and rotational axis,
  scaled by ``sin(π s)`` so that start and goal are met exactly.

The progress along the path follows the minimum-jerk profile
``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` (bell-shaped hand velocity, Flash & Hogan 1985).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

__all__ = ["HandProfile", "Teacher", "minimum_jerk"]


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Return the minimum-jerk progress ``10τ³ − 15τ⁴ + 6τ⁵`` for ``τ`` clipped to [0, 1]."""
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    return tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))


@dataclass(frozen=True)
class HandProfile:
    """One drawn realization of the teacher's timing and noise.

    Attributes:
        t: command times (s), shape (n,), starting at 0.
        phase: path progress ``s ∈ [0, 1]`` at each time, non-decreasing.
        noise: pose perturbation per time, shape (n, 6): translation (m) and
            rotation vector (rad), zero at ``s = 0`` and ``s = 1``.
        duration: motion time including hesitations (s).
        hesitation: ``(start time (s), length (s))`` or ``None``.
    """

    t: np.ndarray
    phase: np.ndarray
    noise: np.ndarray
    duration: float
    hesitation: tuple[float, float] | None

    def perturb(self, k: int, pose: pin.SE3) -> pin.SE3:
        """Return ``pose`` moved by the noise of sample ``k`` (world-frame offset)."""
        n = self.noise[k]
        return pin.SE3(pin.exp3(n[3:]) @ pose.rotation, pose.translation + n[:3])


class Teacher:
    """Draws :class:`HandProfile` realizations.

    Args:
        timing: relative spread of the duration (0.2 → ±20 %).
        hesitation_prob: probability of one hesitation per demonstration.
        noise_position: amplitude of the positional noise (m).
        noise_rotation: amplitude of the rotational noise (rad).

    Raises:
        ValueError: a parameter outside its range (named).
    """

    def __init__(
        self,
        timing: float = 0.2,
        hesitation_prob: float = 0.3,
        noise_position: float = 0.004,
        noise_rotation: float = 0.02,
    ):
        if not 0.0 <= timing < 1.0:
            raise ValueError(f"timing must lie in [0, 1), got {timing}")
        if not 0.0 <= hesitation_prob <= 1.0:
            raise ValueError(f"hesitation_prob must lie in [0, 1], got {hesitation_prob}")
        if noise_position < 0 or noise_rotation < 0:
            raise ValueError("noise_position and noise_rotation must be >= 0")
        self.timing = float(timing)
        self.hesitation_prob = float(hesitation_prob)
        self.noise_position = float(noise_position)
        self.noise_rotation = float(noise_rotation)

    def draw(self, nominal_duration: float, dt: float, rng: np.random.Generator) -> HandProfile:
        """Return a realization for a motion of ``nominal_duration`` seconds sampled at ``dt``."""
        if not nominal_duration > 0 or not dt > 0:
            raise ValueError("nominal_duration and dt must be positive")
        scale = rng.uniform(1.0 - self.timing, 1.0 + self.timing)
        motion = nominal_duration * scale
        hes = None
        if rng.random() < self.hesitation_prob:
            hes = (float(rng.uniform(0.2, 0.7) * motion), float(rng.uniform(0.15, 0.4)))
        # Progress rate 1/motion, dipping smoothly to 0 over a hesitation window of
        # length 2L centred on the hesitation (the area lost equals L, so the motion
        # lasts about L longer).
        total = motion + (hes[1] if hes else 0.0) + 4 * dt
        t = np.arange(0.0, total + dt, dt)
        rate = np.full_like(t, 1.0 / motion)
        if hes is not None:
            t0, length = hes
            u = (t - t0) / length
            window = np.where(np.abs(u) < 1.0, np.cos(0.5 * np.pi * u) ** 2, 0.0)
            rate *= 1.0 - window
        tau = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])
        phase = minimum_jerk(tau)
        end = int(np.searchsorted(tau, 1.0)) + 1
        t, phase = t[:end], phase[:end]
        phase[-1] = 1.0
        noise = np.zeros((len(t), 6))
        envelope = np.sin(np.pi * phase)
        for axis in range(6):
            amp = self.noise_position if axis < 3 else self.noise_rotation
            for _ in range(3):
                f = rng.uniform(0.3, 1.5)
                a = amp * rng.uniform(0.3, 1.0) / np.sqrt(3.0)
                noise[:, axis] += a * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
        noise *= envelope[:, None]
        return HandProfile(t, phase, noise, float(t[-1]), hes)
