"""The ``wbc-studio`` command line: catalog, simulation summary, benchmark and experiment runs."""

from __future__ import annotations

import json
import sys

import pytest

from server.cli import format_cases, main


def test_robots_lists_the_catalog(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for line in ("panda: 9 actuated dof", "dual_panda: 18 actuated dof", "g1: 29 actuated dof"):
        assert line in out


def test_sim_prints_drift_and_real_time_factor(capsys):
    assert main(["sim", "panda", "--seconds", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "0.20 s simulated" in out and "real-time factor" in out
    drift_mrad = float(out.split("largest joint drift")[1].split("mrad")[0])
    assert drift_mrad < 1.0  # stiff servos with gravity compensation hold the posture


def test_unknown_names_exit_2_with_the_known_ones(capsys):
    assert main(["bench", "nope"]) == 2
    assert "known:" in capsys.readouterr().err
    assert main(["experiment", "nope", "--out", "/tmp/unused"]) == 2
    assert "groups: all, chapter4" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["sim"])  # the robot argument is required


def test_bench_json_format_and_table(capsys):
    assert main(["bench", "sim", "--quick", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["benchmark"] == "sim"
    rows = {r["case"]: r for r in result["cases"]}
    assert {"panda/physics-step", "dual_panda/physics-step", "g1/physics-step"} <= set(rows)
    for r in rows.values():
        assert r["impl"] == "wbc-studio" and r["median_us"] > 0 and r["n"] > 0
    table = format_cases(result)
    assert table.splitlines()[0].split()[:2] == ["case", "impl"]


def test_experiment_group_writes_reports_and_summary(tmp_path, capsys):
    rc = main(["experiment", "chapter6", "--out", str(tmp_path), "--quick"])
    out = capsys.readouterr().out
    names = ("hybrid-squat", "hybrid-elbow", "hybrid-cost")
    for name in names:
        report = json.loads((tmp_path / name / "report.json").read_text())
        assert report["experiment"] == name and report["checks"] and report["metrics"]
        assert report["seconds"] > 0
        assert f"{name}: " in out
    assert rc == (
        0
        if all(
            all(json.loads((tmp_path / n / "report.json").read_text())["checks"].values())
            for n in names
        )
        else 1
    )
    summary = (tmp_path / "README.md").read_text()
    assert all(f"## {name}" in summary for name in names)


def test_a_flag_a_command_cannot_use_is_refused(tmp_path, capsys):
    # accepted and silently ignored would mislead: e.g. a "Ray" run that ran locally
    assert main(["bench", "sim", "--ray-address", "local"]) == 2
    assert "does not take --ray-address" in capsys.readouterr().err
    assert main(["bench", "wbc", "--full"]) == 2
    assert "does not take --full" in capsys.readouterr().err
    assert main(["experiment", "size", "--out", str(tmp_path), "--ray-address", "auto"]) == 2
    assert "'size' does not take --ray-address" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # refused before anything ran


@pytest.mark.parametrize(
    ("argv", "blocked", "extra"),
    [(["bench", "wbc", "--quick"], "pink", "bench"), (["bench", "gmr", "--quick"], "gmr", "bench")],
)
def test_a_missing_optional_package_names_its_extra(monkeypatch, capsys, argv, blocked, extra):
    # None in sys.modules makes ``import`` raise ImportError, as if it were not installed
    monkeypatch.setitem(sys.modules, blocked, None)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"pip install 'wbc-studio[{extra}]'" in err and blocked in err


def test_the_ray_backend_names_the_ray_extra(monkeypatch):
    from learning.optim import RayBackend
    from learning.optional import MissingExtra

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(MissingExtra, match=r"wbc-studio\[ray\]"):
        RayBackend()
