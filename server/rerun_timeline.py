"""Curves along a motion, logged on the rerun recording's ``time`` timeline (s).

A job logs its progress on sequence timelines (``generation``, ``fold``,
``candidate``); rerun stamps every later log with the last value of each. Profiles
along the motion (priorities, reproduced poses) are logged after a time reset, so they
sit on the ``time`` timeline only, as curves over seconds, not as one vertical line at
the last generation.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

#: the timeline of profiles along a motion (duration, s from its start)
TIME_TIMELINE = "time"
#: at most this many samples of a profile are logged (the viewer draws lines between)
MAX_SAMPLES = 50


def log_profiles(rec, times_s: np.ndarray, curves: Mapping[str, np.ndarray]) -> np.ndarray:
    """Log ``curves`` (entity path → values, one per time) on the ``time`` timeline.

    Args:
        rec: the rerun recording stream.
        times_s: sample times (s from the motion's start), shape (n,).
        curves: one array of shape (n,) per entity path.

    Returns:
        The indices of the logged samples (every one, or about :data:`MAX_SAMPLES`
        evenly spaced, the last always included).
    """
    import rerun as rr

    times_s = np.asarray(times_s, dtype=float)
    n = times_s.size
    for path, values in curves.items():
        if np.shape(values) != (n,):
            raise ValueError(f"curves[{path!r}]: expected shape ({n},), got {np.shape(values)}")
    picked = np.unique(np.r_[np.arange(0, n, max(1, n // MAX_SAMPLES)), n - 1]) if n else []
    rec.reset_time()
    for k in picked:
        rec.set_time(TIME_TIMELINE, duration=float(times_s[k]))
        for path, values in curves.items():
            rec.log(path, rr.Scalars(float(values[k])))
    rec.reset_time()
    return np.asarray(picked, dtype=int)
