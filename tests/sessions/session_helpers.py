import numpy as np

from sessions import DemoArrays, frame_pairs

FRAMES = ["world", "left_hand", "right_hand"]
SCHEMA = [
    {"name": "width", "kind": "real", "unit": "m", "low": 0.3, "high": 0.5},
    {"name": "direction", "kind": "categorical", "categories": ["clockwise", "anticlockwise"]},
]


def make_arrays(n: int = 50, nq: int = 4, seed: int = 0, frames=FRAMES) -> DemoArrays:
    rng = np.random.default_rng(seed)
    pairs = frame_pairs(frames)
    return DemoArrays(
        t=np.linspace(0.0, 1.0, n),
        q=rng.normal(size=(n, nq)),
        qd=rng.normal(size=(n, nq)),
        pairs=pairs,
        poses=rng.normal(size=(n, len(pairs), 6)),
        twists=rng.normal(size=(n, len(pairs), 6)),
    )
