"""Shared helpers of the server tests."""

import json

import numpy as np

from server.jobs import JobKind

FRAMES = ["world", "left_hand", "right_hand"]
SCHEMA = [
    {"name": "width", "kind": "real", "unit": "m", "low": 0.3, "high": 0.5},
    {"name": "direction", "kind": "categorical", "categories": ["clockwise", "anticlockwise"]},
]
TEST_KINDS = {
    "count": JobKind("job_bodies:count"),
    "forever": JobKind("job_bodies:forever"),
    "deaf": JobKind("job_bodies:deaf"),
    "boom": JobKind("job_bodies:boom"),
    "logs": JobKind("job_bodies:logs"),
}


def demo_json(n=30, nq=18, seed=0, pairs=3, root="world"):
    rng = np.random.default_rng(seed)
    names = [f"{root}~left_hand", f"{root}~right_hand", "left_hand~right_hand"][:pairs]
    return {
        "t": np.linspace(0, 1, n).tolist(),
        "q": rng.normal(size=(n, nq)).tolist(),
        "qd": rng.normal(size=(n, nq)).tolist(),
        "pairs": names,
        "poses": rng.normal(size=(n, len(names), 6)).tolist(),
        "twists": rng.normal(size=(n, len(names), 6)).tolist(),
    }


def sse_events(client, path, timeout=60.0):
    """Read server-sent events until the stream ends; return the job objects."""
    jobs = []
    with client.stream("GET", path, timeout=timeout) as r:
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        event = None
        for line in r.iter_lines():
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: ") and event == "job":
                jobs.append(json.loads(line[6:]))
    return jobs
