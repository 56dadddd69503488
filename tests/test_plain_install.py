"""``pip install .`` without extras, into a fresh venv, runs ``wbc-studio serve``.

The runtime dependencies of pyproject.toml must be complete: the installed studio
(not this source tree) starts and answers ``/api/health``, and the optional peers
(pink, mink, ray) are not there, so nothing the server needs hides in an extra.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from server.rerun_hub import free_port

ROOT = Path(__file__).resolve().parents[1]
#: bounds of the two slow steps (s): the install (wheel cache warm) and the start
INSTALL_S, START_S = 900, 180


def _source_copy(dest: Path) -> Path:
    """Copy the files git would ship (tracked or new, not ignored) to ``dest``."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=ROOT,
        check=True,
        capture_output=True,
    ).stdout.decode()
    for rel in filter(None, listed.split("\0")):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


@pytest.mark.slow
@pytest.mark.timeout(INSTALL_S + START_S + 120)
def test_plain_install_serves_health(tmp_path):
    src = _source_copy(tmp_path / "src")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    install = [str(py), "-m", "pip", "install", "-q", "-c", str(src / "constraints.txt"), str(src)]
    subprocess.run(install, check=True, timeout=INSTALL_S, cwd=tmp_path)
    probe = (
        "import importlib.util as u; print([m for m in ('pink', 'mink', 'ray') if u.find_spec(m)])"
    )
    extras = subprocess.run([str(py), "-c", probe], check=True, capture_output=True, text=True)
    assert extras.stdout.strip() == "[]"

    port = free_port()
    cmd = [str(venv / "bin" / "wbc-studio"), "serve", "--port", str(port)]
    cmd += ["--viser-port", str(free_port()), "--data-dir", str(tmp_path / "data")]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    env.pop("PYTHONPATH", None)
    log = (tmp_path / "serve.log").open("w")
    # cwd outside the source tree: the installed package is what runs
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT, env=env)
    try:
        deadline = time.monotonic() + START_S
        health = None
        while health is None:
            assert proc.poll() is None, (tmp_path / "serve.log").read_text()[-3000:]
            assert time.monotonic() < deadline, "the installed studio did not answer in time"
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=1) as r:
                    health = json.loads(r.read())
            except OSError:
                time.sleep(0.5)
        assert health["status"] == "ok"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()
