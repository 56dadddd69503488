"""The ``wbc`` benchmark runs all three libraries on the same problems (format only: no timing)."""

from __future__ import annotations

import numpy as np

from experiments.bench import get


def test_bench_wbc_quick_reports_every_case_and_impl():
    result = get("wbc")(quick=True)
    assert result["benchmark"] == "wbc"
    rows = {(r["case"], r["impl"]): r for r in result["cases"]}
    cases = ("panda/1-task", "dual_panda/3-tasks")
    humanoid = {("g1/tsid-full", "wbc-studio"), ("g1/tsid-reduced", "wbc-studio")}
    random = "dual_panda/3-tasks-random"
    impls = ("wbc-studio", "pink", "mink")
    assert set(rows) == {(c, i) for c in (*cases, random) for i in impls} | humanoid
    for i in impls:
        r = rows[(random, i)]
        assert r["n"] == 100 and 0 < r["median_us"] <= r["p99_us"]
    # unrelated problems in sequence: every warm-started answer is the cold optimum
    assert rows[(random, "wbc-studio")]["max_rel_err_to_cold"] < 1e-6
    assert rows[(random, "wbc-studio")]["fallbacks"] == 0
    for key in humanoid:
        assert rows[key]["n"] == 300 and 0 < rows[key]["median_us"] <= rows[key]["p99_us"]
        assert rows[key]["fallbacks"] == 0
    for r in (rows[(c, i)] for c in cases for i in ("wbc-studio", "pink", "mink")):
        assert r["n"] == 300 and 0 < r["median_us"] <= r["p99_us"]
        assert np.isfinite(r["ratio_to_wbc_studio"])
        assert r["backend"] in result["backends"] or r["impl"] == "wbc-studio"
    assert all(rows[(c, "wbc-studio")]["fallbacks"] == 0 for c in cases)
    # the three libraries solve the same problem: same tracking error of the moving hand
    for c in cases:
        errors = [rows[(c, i)]["tracking_error_m"] for i in ("wbc-studio", "pink", "mink")]
        assert max(errors) < 1e-3
        assert max(errors) < 1.05 * min(errors), errors
