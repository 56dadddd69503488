"""The rerun hub: the ``rerun`` binary serving only its web viewer's files, on loopback.

``rr.serve_web_viewer`` binds every interface, so the binary is run instead with
``--bind 127.0.0.1``. The binary has no authentication, so it serves no data: given an
HTTP ``.rrd`` URL, ``--serve-web`` hosts the viewer's static page, script and wasm and
starts no gRPC relay. Jobs write their recordings to ``.rrd`` files; the viewer reads
them from the studio's token-checked ``/api/jobs/{id}/recording.rrd``
(:mod:`server.rerun_proxy`).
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


def terminate(process: subprocess.Popen, grace_s: float) -> None:
    """End ``process``: SIGTERM, then SIGKILL if it has not exited within ``grace_s`` (s)."""
    process.terminate()
    try:
        process.wait(grace_s)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(5.0)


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
    """A ``rerun --serve-web`` process bound to 127.0.0.1, hosting only the web viewer.

    Args:
        web_port: port of the web viewer; a free one when 0.
    """

    host = "127.0.0.1"

    def __init__(self, web_port: int = 0):
        self.web_port = web_port or free_port()
        self.process: subprocess.Popen | None = None
        self.error: str | None = None

    @property
    def default_recording_url(self) -> str:
        """The HTTP ``.rrd`` URL on the command line (the viewer's default source).

        Only its form matters: an HTTP URL the viewer can open itself switches the
        relay off. It names a file the web port does not have; the studio always opens
        the viewer with its own ``?url=``.
        """
        return f"http://{self.host}:{self.web_port}/recording.rrd"

    @property
    def viewer_url(self) -> str:
        """The web viewer on its own port, opening :attr:`default_recording_url`."""
        return (
            f"http://{self.host}:{self.web_port}/"
            f"?url={urllib.parse.quote(self.default_recording_url)}"
        )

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
            "--web-viewer-port",
            str(self.web_port),
            # the welcome screen fetches the examples manifest from the internet
            "--hide-welcome-screen",
            # a URI the web viewer opens itself: no gRPC relay is started
            self.default_recording_url,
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
            terminate(self.process, 3.0)
        self.process = None
