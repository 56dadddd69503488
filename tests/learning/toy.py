"""Generated demonstrations: a 6-D relative-pose family driven by a real and a categorical context.

One frame pair ``(base, tool)``; the tool moves from a varied start to a goal that
depends linearly on the object width ``width`` (m) and on the direction
``direction ∈ {cw, ccw}``, with a lateral bump whose amplitude depends on both,
while it turns about z by an angle proportional to the width (sign from the
direction). Each demonstration adds a smooth random deviation (a few mm / mrad)
and white sensor noise (0.2 mm / 1 mrad).
"""

from __future__ import annotations

import numpy as np

from learning.context import ContextSchema, ContextVariable
from learning.demonstration import Demonstration

SCHEMA = ContextSchema(
    (
        ContextVariable("width", "real", "m", (0.2, 0.6)),
        ContextVariable("direction", "categorical", categories=("cw", "ccw")),
    )
)
START = np.array([0.45, 0.0, 0.35, 0.0, 0.0, 0.0])


def min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def mean_shape(s: np.ndarray, width: float, direction: str, start: np.ndarray) -> np.ndarray:
    """Noise-free pose trajectory (S, 6) from ``start`` for one context."""
    sgn = 1.0 if direction == "cw" else -1.0
    goal = np.array(
        [0.2 + 0.8 * width, 0.15 * sgn, 0.15 + 0.5 * width, 0.0, 0.0, sgn * np.pi / 2 * width / 0.4]
    )
    h = min_jerk(s)[:, None]
    x = start + h * (goal - start)
    bump = np.sin(np.pi * s)
    x[:, 1] += sgn * (0.05 + 0.2 * width) * bump
    x[:, 3] += 0.3 * width * bump
    return x


def make_demo(
    width: float,
    direction: str,
    rng: np.random.Generator,
    n: int = 150,
    duration: float = 3.0,
    start_spread: float = 0.03,
) -> Demonstration:
    s = np.linspace(0.0, 1.0, n)
    start = START + np.r_[rng.normal(0, start_spread, 3), rng.normal(0, 0.05, 3)]
    x = mean_shape(s, width, direction, start)
    for j in range(6):
        amp = 0.004 if j < 3 else 0.01
        x[:, j] += (
            amp * rng.normal() * np.sin(np.pi * s) * np.sin(2 * np.pi * rng.uniform(0.5, 1.5) * s)
        )
    x[:, :3] += rng.normal(0, 2e-4, (n, 3))
    x[:, 3:] += rng.normal(0, 1e-3, (n, 3))
    t = np.linspace(0.0, duration, n)
    xd = np.gradient(x, t, axis=0)
    return Demonstration(
        t=t,
        q=x.copy(),
        v=xd.copy(),
        frames=["base", "tool"],
        poses=x,
        twists=xd,
        context={"width": width, "direction": direction},
        label=f"{direction}-{width:.2f}",
    )


def make_set(widths, directions=("cw", "ccw"), per_context: int = 10, seed: int = 0, **kw):
    rng = np.random.default_rng(seed)
    return [
        make_demo(w, d, rng, **kw) for w in widths for d in directions for _ in range(per_context)
    ]
