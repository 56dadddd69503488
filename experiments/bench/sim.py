"""Benchmark ``sim``: one physics step of each catalog robot holding its posture."""

from __future__ import annotations

from wbc.hold import hold_posture

__all__ = ["run"]


def run(quick: bool = False) -> dict:
    """Benchmark one physics step of each catalog robot holding its posture."""
    import robots

    cases = []
    for name in robots.names():
        r = hold_posture(name, 0.2 if quick else 1.0)
        cases.append(
            {
                "case": f"{name}/physics-step",
                "impl": "wbc-studio",
                "median_us": r.step_us,
                "p99_us": r.step_us,
                "n": int(r.seconds * 1000),
                "real_time_factor": r.real_time_factor,
            }
        )
    return {"benchmark": "sim", "cases": cases}
