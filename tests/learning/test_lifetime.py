"""Worker pools die with the process that started them, even by ``kill -9`` (issue 16)."""

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# The parent: the learning-curves experiment's pool over cells that block for minutes.
PARENT = """
import sys
sys.path.insert(0, {root!r})
from experiments.chapter4 import learning_curves
from tests.learning import test_lifetime as t
learning_curves._cell = t.block
learning_curves._run_cells([{{"train": t.Size(5)}}, {{"train": t.Size(3)}}], 2)
"""


@dataclass
class Size:
    """What the cell ordering reads of a training set."""

    n_demos: int


def block(**cell) -> int:
    """A cell that computes for longer than the test waits."""
    time.sleep(300)
    return os.getpid()


def _children() -> dict[int, tuple[int, str]]:
    """pid -> (parent pid, command line) of every process."""
    out = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
                cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            out[int(entry)] = (int(stat[stat.rindex(")") + 2 :].split()[1]), cmd)
    return out


def _descendants(pid: int) -> dict[int, str]:
    procs = _children()
    found, frontier = {}, [pid]
    while frontier:
        p = frontier.pop()
        for child, (parent, cmd) in procs.items():
            if parent == p and child not in found:
                found[child] = cmd
                frontier.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_experiment_pool_workers_die_with_a_killed_parent():
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    parent = subprocess.Popen([sys.executable, "-c", PARENT.format(root=str(ROOT))], env=env)
    family: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 120
        while True:
            assert parent.poll() is None, "the experiment's parent exited"
            family = _descendants(parent.pid)
            workers = [p for p, cmd in family.items() if "spawn_main" in cmd]
            if len(workers) >= 2:
                break
            assert time.monotonic() < deadline, f"no two pool workers: {family}"
            time.sleep(0.2)
        time.sleep(1.0)  # the workers have taken their cells
        parent.kill()
        parent.wait(30)
        deadline = time.monotonic() + 10
        while any(_alive(p) for p in family) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert [p for p in family if _alive(p)] == []  # workers and resource tracker gone
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait(30)
        for p, cmd in family.items():  # what survived a failed check, not a reused pid
            if _alive(p) and _children().get(p, (0, ""))[1] == cmd:
                os.kill(p, signal.SIGKILL)
