"""A real ``wbc-studio serve`` process for the crash tests."""

import subprocess
import sys
import time
from pathlib import Path

import httpx

from server.rerun_hub import free_port
from server.security import CLIENT_HEADER

ROOT = Path(__file__).resolve().parents[2]
PAGE = {CLIENT_HEADER: "1"}  # what the studio page sends with state changes


def start_server(data_dir: Path, port: int, *extra: str, log=None) -> subprocess.Popen:
    """Start ``wbc-studio serve`` on ``port`` and wait until ``/api/health`` answers.

    The server runs in its own session (process group), so a ``kill -9`` of its pid
    hits the server alone: what survives it is what the server failed to take along.
    """
    exe = str(Path(sys.executable).with_name("wbc-studio"))
    cmd = [exe, "serve", "--port", str(port), "--viser-port", str(free_port())]
    cmd += ["--data-dir", str(data_dir), *extra]
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=log or subprocess.DEVNULL,
        stderr=subprocess.STDOUT if log else subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 240
    while True:
        assert proc.poll() is None, "the server exited"
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        assert time.monotonic() < deadline, "the server did not come up"
        time.sleep(0.3)


def client(port: int) -> httpx.Client:
    """An API client that sends what the page sends."""
    return httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60, headers=PAGE)
