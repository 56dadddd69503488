"""The rerun hub: the ``rerun`` binary serving its web viewer and gRPC proxy on loopback.

``rr.serve_web_viewer`` binds every interface, so the binary is run instead with
``--bind 127.0.0.1``. Jobs stream their recordings to the gRPC proxy; the landing
page embeds the web viewer pointed at that proxy.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.parse
from pathlib import Path


def free_port(host: str = "127.0.0.1") -> int:
    """Return a TCP port that is free on ``host`` now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _die_with_parent() -> None:
    # Linux: the hub gets SIGTERM when the server dies, even by kill -9.
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _binary() -> str | None:
    # The `rerun` console script is a Python wrapper that runs the real binary as its
    # child; start the binary itself so that terminate() and the death signal reach it.
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        bundled = Path(spec.origin).with_name("rerun")
        if bundled.exists():
            return str(bundled)
    return shutil.which("rerun")


class RerunHub:
    """A ``rerun --serve-web`` process bound to 127.0.0.1.

    Args:
        grpc_port: port of the gRPC proxy (jobs log here); a free one when 0.
        web_port: port of the web viewer; a free one when 0.
        memory_limit: how much the proxy buffers for late viewers.
    """

    host = "127.0.0.1"

    def __init__(self, grpc_port: int = 0, web_port: int = 0, memory_limit: str = "256MB"):
        self.grpc_port = grpc_port or free_port()
        self.web_port = web_port or free_port()
        self.memory_limit = memory_limit
        self.process: subprocess.Popen | None = None
        self.error: str | None = None

    @property
    def grpc_url(self) -> str:
        """Where SDKs send recordings."""
        return f"rerun+http://{self.host}:{self.grpc_port}/proxy"

    @property
    def viewer_url(self) -> str:
        """The web viewer, connected to the proxy."""
        return f"http://{self.host}:{self.web_port}/?url={urllib.parse.quote(self.grpc_url)}"

    def start(self, timeout: float = 10.0) -> bool:
        """Start the binary and wait until the viewer port accepts; False if it cannot."""
        exe = _binary()
        if exe is None:
            self.error = "the rerun binary is not installed"
            return False
        cmd = [
            exe,
            "--serve-web",
            "--bind",
            self.host,
            "--port",
            str(self.grpc_port),
            "--web-viewer-port",
            str(self.web_port),
            "--server-memory-limit",
            self.memory_limit,
            # the welcome screen fetches the examples manifest from the internet
            "--hide-welcome-screen",
        ]
        env = dict(os.environ, RERUN_ANALYTICS="false")
        self.process = subprocess.Popen(
            cmd,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
            preexec_fn=_die_with_parent if sys.platform == "linux" else None,
        )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                self.error = f"rerun exited with code {self.process.returncode}"
                return False
            try:
                with socket.create_connection((self.host, self.web_port), timeout=0.2):
                    return True
            except OSError:
                time.sleep(0.1)
        self.error = "rerun did not open its port in time"
        self.stop()
        return False

    @property
    def running(self) -> bool:
        """Whether the process is alive."""
        return self.process is not None and self.process.poll() is None

    def stop(self) -> None:
        """Terminate the process."""
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(3.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(2.0)
        self.process = None
