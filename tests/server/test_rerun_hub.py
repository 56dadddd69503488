import os
import signal
import socket
import subprocess
import sys
import time

from server.rerun_hub import RerunHub


def _listening(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.5):
            return True
    except OSError:
        return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0): look at its state
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(")")[-1].split()[0] != "Z"


def test_hub_binds_loopback_and_stops():
    hub = RerunHub()
    assert hub.start(), hub.error
    try:
        assert _listening(hub.web_port) and _listening(hub.grpc_port)
        with open(f"/proc/{hub.process.pid}/cmdline") as f:
            args = f.read().split("\0")
        assert args[args.index("--bind") + 1] == "127.0.0.1"
        assert hub.viewer_url.startswith(f"http://127.0.0.1:{hub.web_port}/?url=rerun%2Bhttp")
    finally:
        pid = hub.process.pid
        hub.stop()
    assert not _alive(pid) and not _listening(hub.web_port)


def test_hub_dies_with_a_killed_server():
    code = (
        "from server.rerun_hub import RerunHub; h = RerunHub(); assert h.start(); "
        "print(h.process.pid, flush=True); import time; time.sleep(120)"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    pid = int(parent.stdout.readline())
    assert _alive(pid)
    parent.send_signal(signal.SIGKILL)
    parent.wait(10)
    deadline = time.monotonic() + 10
    while _alive(pid):
        assert time.monotonic() < deadline, "the hub outlived its server"
        time.sleep(0.1)
