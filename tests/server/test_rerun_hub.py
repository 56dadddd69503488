import os
import signal
import socket
import subprocess
import sys
import time

import httpx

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


def _listening_ports(pid: int) -> set[tuple[str, int]]:
    """(address, port) of every TCP socket the process listens on (from /proc)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    found = set()
    for table in ("tcp", "tcp6"):
        with open(f"/proc/{pid}/net/{table}") as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:  # 0A: LISTEN
                    addr, port = cols[1].split(":")
                    found.add((addr, int(port, 16)))
    return found


def test_hub_binds_loopback_serves_only_the_viewer_and_stops():
    hub = RerunHub()
    assert hub.start(), hub.error
    try:
        # one socket, the web viewer's, on 127.0.0.1 (0100007F): no gRPC relay
        assert _listening_ports(hub.process.pid) == {("0100007F", hub.web_port)}
        assert not _listening(9876)  # rerun's default gRPC port
        with open(f"/proc/{hub.process.pid}/cmdline") as f:
            args = f.read().split("\0")
        assert args[args.index("--bind") + 1] == "127.0.0.1"
        assert hub.default_recording_url in args
        web = f"http://127.0.0.1:{hub.web_port}/"
        page = httpx.get(web, timeout=10)
        assert page.status_code == 200 and "re_viewer" in page.text
        # the viewer's port has no recording to give: no message proxy, no .rrd
        grpc = httpx.post(
            web + "rerun.sdk_comms.v1alpha1.MessageProxyService/ReadMessages",
            headers={"content-type": "application/grpc-web+proto"},
            content=b"\0\0\0\0\0",
            timeout=10,
        )
        assert grpc.status_code != 200 and b"RRF" not in grpc.content
        rrd = httpx.get(hub.default_recording_url, timeout=10)
        assert rrd.status_code == 404 and b"RRF" not in rrd.content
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
