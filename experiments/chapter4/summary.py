"""``DIR/README.md`` of ``wbc-studio experiment all``: every metric next to the thesis."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["write_summary"]


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def write_summary(
    out_dir: str | Path, reports: Mapping[str, Mapping[str, Any]] | None = None
) -> Path:
    """Write ``out_dir/README.md`` with one table per experiment; return its path.

    Args:
        out_dir: the folder of ``experiment all`` (one sub-folder per experiment).
        reports: experiment name → report (``metrics``, ``checks``); default: every
            ``out_dir/*/report.json``.
    """
    out_dir = Path(out_dir)
    if reports is None:
        reports = {}
        for path in sorted(out_dir.glob("*/report.json")):
            reports[path.parent.name] = json.loads(path.read_text())
    lines = ["# Experiments", ""]
    n_checks = sum(len(r.get("checks", {})) for r in reports.values())
    n_ok = sum(sum(bool(v) for v in r.get("checks", {}).values()) for r in reports.values())
    lines += [f"{n_ok}/{n_checks} checks passed.", ""]
    lines += ["| experiment | checks | plots |", "|---|---|---|"]
    for name, rep in reports.items():
        checks = rep.get("checks", {})
        ok = sum(bool(v) for v in checks.values())
        plots = sorted(p.name for p in (out_dir / name).glob("*.png"))
        links = ", ".join(f"[{p}]({name}/{p})" for p in plots) or "–"
        lines.append(f"| {name} | {ok}/{len(checks)} | {links} |")
    for name, rep in reports.items():
        lines += ["", f"## {name}", "", "| metric | value | unit | thesis |", "|---|---|---|---|"]
        for m, v in rep.get("metrics", {}).items():
            lines.append(
                f"| {m} | {_fmt(v.get('value'))} | {v.get('unit', '')} | {_fmt(v.get('thesis'))} |"
            )
        checks = rep.get("checks", {})
        if checks:
            lines += ["", "| check | passed |", "|---|---|"]
            lines += [f"| {c} | {'yes' if ok else '**no**'} |" for c, ok in checks.items()]
        for p in sorted((out_dir / name).glob("*.png")):
            lines += ["", f"![{p.stem}]({name}/{p.name})"]
    path = out_dir / "README.md"
    out_dir.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path
