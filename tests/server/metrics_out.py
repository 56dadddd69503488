"""Figures the tests measure (never asserted): written to test-output/metrics.json."""

import json
from pathlib import Path

OUT = Path(__file__).resolve().parents[2] / "test-output"


def write_metrics(name: str, values: dict) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "metrics.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data[name] = values
    path.write_text(json.dumps(data, indent=2))
