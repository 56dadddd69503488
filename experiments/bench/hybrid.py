"""Benchmark ``hybrid``: WBC cycle of hybrid vs serial models (``wbc-studio bench hybrid``).

One row per (robot/scene, model): the complete cycle of thesis fig. 6.13 — closing the
loops from the actuator positions (hybrid only), model update, scene update and QP
solve — with the QP sizes of table 6.4 as extra fields.
"""

from __future__ import annotations

from experiments.chapter6.hybrid import cost_table

__all__ = ["run"]


def run(quick: bool = False) -> dict:
    """Return ``{"benchmark": "hybrid", "cases": [...]}`` in the docs/DESIGN.md format."""
    cases = []
    for row in cost_table(60 if quick else 1000):
        scene = "actuation_velocity" if row["wbc"] == "(6.1)" else "actuation_tsid"
        cases.append(
            {
                "case": f"{row['robot']}/{scene}",
                "impl": f"wbc-studio/{row['model']}",
                "median_us": row["median_us"],
                "p99_us": row["p99_us"],
                "n": row["n"],
                "N_n": row["N_n"],
                "N_m": row["N_m"],
                "N_p": row["N_p"],
                "N_q": row["N_q"],
                "N_c": row["N_c"],
            }
        )
    by_case: dict[str, dict[str, float]] = {}
    for c in cases:
        by_case.setdefault(c["case"], {})[c["impl"]] = c["median_us"]
    ratios = {k: v["wbc-studio/hybrid"] / v["wbc-studio/serial"] for k, v in by_case.items()}
    return {"benchmark": "hybrid", "cases": cases, "hybrid_over_serial": ratios}
