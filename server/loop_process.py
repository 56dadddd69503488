"""The live control loop in its own process, so no web traffic can stall it.

A spawn-context child process runs :class:`server.live.LiveLoop` at its rate. After
every cycle it publishes a snapshot into shared memory (``multiprocessing.shared_memory``)
under a sequence lock: the writer makes the sequence number odd, writes, and makes it
even again; a reader copies the block and retries while the number was odd or changed.
Viewers and the API read those snapshots (state, poses, targets, loop counters)
without a message. Every cycle's ``(t, q, v)`` also goes into a ring in the same
block, which the server drains in order and hands to the loop hooks, so a recording
gets every sample, as on the thread.

Changes (targets, trajectories, tasks, controller, obstacle, reset) are messages on
a pipe. The loop's own thread answers them between two cycles, while it waits for
the next deadline, after publishing the snapshot that shows them: no lock and no
second thread compete with the cycle.

Each side watches the other through a heartbeat in the block. A child that dies is
restarted from the last snapshot (configuration, controller, obstacle, task
settings; the robot at rest where it was, time going on), and a child that stops
publishing is shown as stalled and, past ``kill_after_s``, restarted. The child
counts the server's stalls and exits when the server goes away.
"""

from __future__ import annotations

import itertools
import logging
import multiprocessing as mp
import os
import select
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing import shared_memory

import numpy as np
import pinocchio as pin

from robots import Robot
from sessions import InvalidInput, NotFound
from wbc.spec import SpecError

from .live import FALL_HEIGHT_FRACTION, LoopBase, LoopSettings, LoopStats

log = logging.getLogger("wbc_studio")
_CTX = mp.get_context("spawn")

#: cycles the sample ring holds (seconds of loop time at 250 Hz: RING / 250)
RING = 4096
#: header counters (uint64): sequence, version, cycles, missed, diverged, fallbacks,
#: samples written to the ring, web stalls seen by the child, solves over budget
_SEQ, _VERSION, _CYCLES, _MISSED, _DIVERGED, _FALLBACKS, _HEAD, _WEB_STALLS, _OVERRUNS = range(9)
_N_COUNTERS = 9
#: counters a restarted child starts again from 0 (the server adds up the earlier ones)
_PER_CHILD = [_CYCLES, _MISSED, _DIVERGED, _FALLBACKS, _OVERRUNS]
#: header scalars (float64): sim time, last cycle (µs), measured rate (Hz), loop heartbeat,
#: server heartbeat, playing, torque mode, obstacle present, obstacle xyz, the loop
#: residual and the mapping residual of a hybrid robot (m; NaN: none)
_T, _LAST_US, _HZ, _BEAT, _WEB_BEAT, _PLAYING, _TORQUE, _HAS_OBST = range(8)
_OBST = slice(8, 11)
_LOOP_RES, _MAP_RES = 11, 12
_N_SCALARS = 13


class LoopUnavailable(RuntimeError):
    """The loop process does not answer (it crashed or stalls); it is being restarted."""


@dataclass(frozen=True)
class _Layout:
    """Where each part of a snapshot lies in the shared block (float64 offsets)."""

    nq: int
    nv: int
    n_frames: int

    @property
    def state(self) -> int:  # q, v
        return _N_SCALARS

    @property
    def poses(self) -> int:  # per frame: rotation (9, row-major), translation (3)
        return self.state + self.nq + self.nv

    @property
    def targets(self) -> int:
        return self.poses + 12 * self.n_frames

    @property
    def snapshot_end(self) -> int:
        return self.targets + 12 * self.n_frames

    @property
    def sample(self) -> int:  # one ring entry: t, q, v
        return 1 + self.nq + self.nv

    @property
    def ring(self) -> int:
        return self.snapshot_end

    @property
    def floats(self) -> int:
        return self.ring + RING * self.sample

    @property
    def nbytes(self) -> int:
        return 8 * (_N_COUNTERS + self.floats)


class _Block:
    """Typed views of the shared block."""

    def __init__(self, shm: shared_memory.SharedMemory, layout: _Layout):
        self.shm = shm
        self.layout = layout
        self.counters = np.ndarray((_N_COUNTERS,), np.uint64, shm.buf, 0)
        self.floats = np.ndarray((layout.floats,), np.float64, shm.buf, 8 * _N_COUNTERS)
        self.ring = self.floats[layout.ring :].reshape(RING, layout.sample)

    def release(self) -> None:
        """Drop the views (the block can then be closed)."""
        self.counters = self.floats = self.ring = None


def _put_se3(out: np.ndarray, m: pin.SE3) -> None:
    out[:9] = m.rotation.reshape(9)
    out[9:12] = m.translation


def _get_se3(row: np.ndarray) -> pin.SE3:
    return pin.SE3(row[:9].reshape(3, 3).copy(), row[9:12].copy())


def _residual(x: float) -> float | None:
    return None if np.isnan(x) else float(x)


def _to_h(m: pin.SE3) -> np.ndarray:
    return m.homogeneous.copy()


def _from_h(h: np.ndarray) -> pin.SE3:
    h = np.asarray(h, dtype=float)
    return pin.SE3(h[:3, :3].copy(), h[:3, 3].copy())


#: real-time priority of the loop's thread (``SCHED_FIFO``, 1–99): above every ordinary
#: task (web side, jobs, the rest of the machine), below the kernel's own real-time threads
RT_PRIORITY = 10
#: the last part of the wait for a deadline, spun instead of slept (s)
SPIN_S = 150e-6


def raise_priority() -> str:
    """Put the calling thread before the web side and the jobs, as far as it is allowed.

    First ``SCHED_FIFO`` at :data:`RT_PRIORITY` (it preempts every ordinary task as its
    deadline comes and is not preempted by them while it computes), else a nice value
    of -5 (a larger share of the CPU), else nothing (the jobs still run at nice 10).

    Returns:
        ``"fifo"``, ``"nice"`` or ``"default"``: what the thread got.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
        return "fifo"
    except (AttributeError, OSError):  # not Linux, or no CAP_SYS_NICE / RT budget
        pass
    try:
        os.nice(-5)
        return "nice"
    except OSError:
        return "default"


# -- the child ---------------------------------------------------------------------------
class _Publisher:
    """The child's side of the block: one snapshot after every cycle and every command."""

    def __init__(self, loop, block: _Block, frames, time_offset: float, head: int):
        self.loop = loop
        self.block = block
        self.frames = frames
        self.time_offset = time_offset
        self._lock = threading.Lock()
        self._web_stalled = False
        block.counters[_HEAD] = head

    def on_cycle(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """The loop's hook: a ring sample and a snapshot."""
        self.publish(sample=(t, q, v))

    def publish(self, sample=None) -> None:
        """Write the snapshot (and ``sample`` into the ring) under the sequence lock."""
        loop, b, lay = self.loop, self.block, self.block.layout
        t, q, v = loop.state()
        poses, targets, stats = loop.poses(), loop.targets(), loop.stats()
        obstacle, playing = loop.obstacle, loop.playing
        with self._lock:
            c, f = b.counters, b.floats
            if sample is not None:
                head = int(c[_HEAD])
                row = b.ring[head % RING]
                row[0] = sample[0] + self.time_offset
                row[1 : 1 + lay.nq] = sample[1]
                row[1 + lay.nq :] = sample[2]
            c[_SEQ] += 1  # odd: a write is under way
            if sample is not None:
                c[_HEAD] = head + 1
            c[_VERSION] = loop.version
            c[_CYCLES] = stats.cycles
            c[_MISSED] = stats.missed_deadlines
            c[_DIVERGED] = stats.diverged
            c[_FALLBACKS] = stats.fallbacks
            c[_OVERRUNS] = stats.overruns
            f[_LOOP_RES] = np.nan if stats.loop_residual is None else stats.loop_residual
            f[_MAP_RES] = np.nan if stats.mapping_residual is None else stats.mapping_residual
            f[_T] = t + self.time_offset
            f[_LAST_US] = stats.last_cycle_us
            f[_HZ] = stats.measured_hz
            now = time.monotonic()
            f[_BEAT] = now
            f[_PLAYING] = float(playing)
            f[_TORQUE] = float(loop.torque_mode)
            f[_HAS_OBST] = float(obstacle is not None)
            if obstacle is not None:
                f[_OBST] = obstacle
            f[lay.state : lay.state + lay.nq] = q
            f[lay.state + lay.nq : lay.poses] = v
            for k, name in enumerate(self.frames):
                _put_se3(f[lay.poses + 12 * k : lay.poses + 12 * k + 12], poses[name])
                _put_se3(f[lay.targets + 12 * k : lay.targets + 12 * k + 12], targets[name])
            c[_SEQ] += 1  # even: consistent again
            # the server's heartbeat: count each time it stops beating for over a second
            stalled = now - f[_WEB_BEAT] > 1.0
            if stalled and not self._web_stalled:
                c[_WEB_STALLS] += 1
            self._web_stalled = stalled


def _describe(loop) -> dict:
    return {
        "spec": loop.spec,
        "scene": loop.scene_name,
        "solver": loop.solver_name,
        "controller": loop.controller_name,
        "torque_mode": loop.torque_mode,
    }


def _command(loop, name: str, args: tuple):
    """Run one command on the child's loop; return what the server needs back."""
    if name == "set_target":
        frame, h = args
        loop.set_target(frame, _from_h(h))
    elif name == "play":
        times, targets, weights = args
        loop.play(times, {k: [_from_h(h) for h in v] for k, v in targets.items()}, weights)
    elif name == "set_controller":
        loop.set_controller(*args)
        return _describe(loop)
    elif name == "set_spec":
        loop.set_spec(args[0])
        return _describe(loop)
    elif name == "set_task":
        return loop.set_task(*args)
    elif name == "describe_tasks":
        return loop.describe_tasks()
    elif name == "task_weights":
        return loop.task_weights()
    elif name == "set_obstacle":
        loop.set_obstacle(args[0])
    elif name == "reset":
        loop.reset(*args)
    elif name == "timing":
        return loop.timing()
    elif name == "crash":  # the tests' way to kill the loop where it runs, as a crash would
        os.kill(os.getpid(), signal.SIGKILL)
    elif name == "stall":  # likewise: hold the loop for ``args[0]`` seconds
        time.sleep(args[0])
    else:
        raise InvalidInput("command", f"unknown loop command {name!r}")
    return None


def _error_reply(exc: BaseException) -> tuple:
    if isinstance(exc, SpecError):
        return ("spec", exc.field, exc.reason)
    if isinstance(exc, InvalidInput):
        return ("invalid", exc.field, exc.reason)
    if isinstance(exc, NotFound):
        return ("notfound", str(exc))
    if isinstance(exc, KeyError):
        return ("key", str(exc.args[0]) if exc.args else "")
    if isinstance(exc, ValueError):
        return ("value", str(exc))
    return ("error", f"{type(exc).__name__}: {exc}")


def _child_main(robot_name, frames, settings, shm_name, layout, conn, init) -> None:
    import robots
    from server.live import LiveLoop

    shm = shared_memory.SharedMemory(name=shm_name)  # the server owns and unlinks it
    block = _Block(shm, layout)
    loop = LiveLoop(robots.load(robot_name), frames, settings)
    if init["spec"] is not None:
        loop.set_spec(init["spec"])
    for name, (weights, activation) in init["tasks"].items():
        loop.set_task(name, weights, activation)
    if init["obstacle"] is not None:
        loop.set_obstacle(np.asarray(init["obstacle"]))
    if init["q"] is not None:
        loop.reset(np.asarray(init["q"]))
    for frame, h in init["targets"].items():
        loop.set_target(frame, _from_h(h))
    pub = _Publisher(loop, block, frames, init["time_offset"], init["head"])
    block.floats[_WEB_BEAT] = time.monotonic()
    pub.publish()
    loop.add_hook(pub.on_cycle)
    conn.send(
        (
            "ready",
            {
                **_describe(loop),
                "world_tasks": dict(loop.world_tasks),
                "tasks": list(loop.tasks),
                "root_pose": _to_h(loop.root_pose),
                "period": loop.period,
            },
        )
    )

    fd = conn.fileno()

    def serve(seconds: float) -> None:
        # Between two cycles: answer commands until the next deadline. select() waits to
        # the microsecond (Connection.poll rounds its timeout up to whole milliseconds);
        # the last SPIN_S are spun, as a sleeping thread wakes up late by about that much.
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            try:
                if not select.select([fd], [], [], max(0.0, left - SPIN_S))[0]:
                    if left > SPIN_S:
                        continue
                    while time.monotonic() < end:
                        pass
                    return
                rid, name, args = conn.recv()
            except (EOFError, OSError, ValueError):  # the server is gone: so is its loop
                loop.stop()
                return
            try:
                out = ("ok", _command(loop, name, args))
                pub.publish()
            except Exception as exc:  # every error goes back to the caller
                out = _error_reply(exc)
            conn.send((rid, *out))  # late: still every pending command, then the cycle

    loop.scheduling = raise_priority()
    try:
        loop.run(wait=serve)
    finally:
        block.release()
        shm.close()


# -- the server's side -------------------------------------------------------------------
@dataclass
class _Settings:
    """What the server changed, replayed into a restarted child."""

    spec: object | None = None
    obstacle: np.ndarray | None = None
    tasks: dict[str, tuple] = field(default_factory=dict)


class ProcessLoop(LoopBase):
    """The live loop in a child process, with the interface of :class:`server.live.LiveLoop`.

    Args:
        robot, frames, settings: as :class:`server.live.LoopBase` (the child loads the
            same robot by name; a loop that has not published for ``stall_s`` is shown
            as stalled, one stalled for ``kill_after_s`` is restarted, a command waits
            ``answer_s`` for the child's answer).
    """

    impl = "process"

    def __init__(self, robot: Robot, frames: list[str], settings: LoopSettings | None = None):
        super().__init__(robot, frames, settings)
        self.kill_after_s = self.settings.kill_after_s
        self.answer_s = self.settings.answer_s
        self.layout = _Layout(robot.model.nq, robot.model.nv, len(self.frames))
        self._shm = shared_memory.SharedMemory(create=True, size=self.layout.nbytes)
        self._block = _Block(self._shm, self.layout)
        self._block.counters[:] = 0
        self._block.floats[:] = 0.0
        self._block.floats[[_LOOP_RES, _MAP_RES]] = np.nan
        self._settings = _Settings()
        self._rpc_lock = threading.Lock()
        self._ids = itertools.count()
        self._hooks: list[Callable] = []
        self._hooks_lock = threading.Lock()
        self._drain_lock = threading.Lock()
        self._read = 0  # ring samples handed to the hooks
        self.samples_lost = 0
        self.restarts = 0
        self.stall_kills = 0
        self._before = np.zeros(len(_PER_CHILD))  # the counters of earlier children
        self._stop = threading.Event()
        self._process = None
        self._conn = None
        self._info: dict = {}
        self._watch: threading.Thread | None = None
        self._pump: threading.Thread | None = None
        self._spawn(self._first_init())

    # -- the child's life --------------------------------------------------------------
    def _first_init(self) -> dict:
        return {
            "spec": None,
            "tasks": {},
            "obstacle": None,
            "q": None,
            "targets": {},
            "time_offset": 0.0,
            "head": 0,
        }

    def _restart_init(self) -> dict:
        t, q, _ = self.state()
        s = self._settings
        return {
            "spec": s.spec,
            "tasks": dict(s.tasks),
            "obstacle": s.obstacle,
            "q": q,
            "targets": {f: _to_h(m) for f, m in self.targets().items()},
            "time_offset": t,  # the new simulation's first cycle ends one period later
            "head": int(self._block.counters[_HEAD]),
        }

    def _spawn(self, init: dict) -> None:
        parent, child = _CTX.Pipe()
        self._block.floats[_WEB_BEAT] = time.monotonic()
        process = _CTX.Process(
            target=_child_main,
            args=(
                self.robot.name,
                self.frames,
                self.settings,
                self._shm.name,
                self.layout,
                child,
                init,
            ),
            name=f"live-loop-{self.robot.name}",
            daemon=True,
        )
        process.start()
        child.close()
        if not parent.poll(120.0):
            process.terminate()
            raise LoopUnavailable("the loop process did not start within 120 s")
        try:
            tag, info = parent.recv()
        except (EOFError, OSError):
            raise LoopUnavailable(
                f"the loop process ended at start (exit code {process.exitcode})"
            ) from None
        self._info = info
        self._conn, self._process = parent, process
        self.world_tasks = dict(info["world_tasks"])
        self.tasks = tuple(info["tasks"])
        self.period = info["period"]
        self._world_M_root = _from_h(info["root_pose"])

    def _respawn(self, why: str) -> None:
        with self._rpc_lock:
            if self._stop.is_set():  # stopping: nothing to restart
                return
            log.error("the loop process %s; restarting it", why)
            old = self._process
            if old is not None and old.is_alive():
                old.kill()
            if old is not None:
                old.join(2.0)
            if self._conn is not None:
                self._conn.close()
            c = self._block.counters
            if int(c[_SEQ]) % 2:  # it died inside a write: take what is there
                c[_SEQ] += 1
            counts = c[_PER_CHILD].astype(float)
            init = self._restart_init()
            c[_PER_CHILD] = 0
            self._before += counts
            self._spawn(init)
            self.restarts += 1

    def _watchdog(self) -> None:
        while not self._stop.wait(0.1):
            self._block.floats[_WEB_BEAT] = time.monotonic()
            process = self._process
            try:
                if process is not None and not process.is_alive():
                    self._respawn(f"ended (exit code {process.exitcode})")
                elif self.heartbeat_age_s > self.kill_after_s:
                    self.stall_kills += 1
                    self._respawn(f"stalled for over {self.kill_after_s:.0f} s")
            except Exception:  # keep watching; the next round tries again
                log.exception("restarting the loop process failed")

    def _drain(self) -> None:
        while not self._stop.wait(0.02):
            self.drain()

    def drain(self) -> None:
        """Hand every sample published so far to the hooks, in order (any thread)."""
        lay = self.layout
        with self._drain_lock:
            head = int(self._block.counters[_HEAD])
            if head - self._read > RING - 16:  # the writer lapped us: those samples are gone
                self.samples_lost += head - self._read - (RING - 16)
                self._read = head - (RING - 16)
            rows = [self._block.ring[k % RING].copy() for k in range(self._read, head)]
            self._read = head
            with self._hooks_lock:
                hooks = list(self._hooks)
            for row in rows:
                t, q, v = float(row[0]), row[1 : 1 + lay.nq], row[1 + lay.nq :]
                for hook in hooks:
                    hook(t, q, v)

    # -- commands ----------------------------------------------------------------------
    def _call(self, name: str, *args):
        if not self._rpc_lock.acquire(timeout=self.answer_s):
            raise LoopUnavailable("the control loop process is restarting")
        try:
            conn = self._conn
            if conn is None:
                raise LoopUnavailable("the control loop is stopped")
            rid = next(self._ids)
            try:
                conn.send((rid, name, args))
                deadline = time.monotonic() + self.answer_s
                while True:
                    left = deadline - time.monotonic()
                    if left <= 0 or not conn.poll(left):
                        raise LoopUnavailable(f"the control loop did not answer {name!r}")
                    reply = conn.recv()
                    if reply[0] == rid:
                        break  # earlier replies belong to calls that gave up waiting
            except (EOFError, OSError, BrokenPipeError):
                raise LoopUnavailable("the control loop process is restarting") from None
        finally:
            self._rpc_lock.release()
        kind = reply[1]
        if kind == "ok":
            return reply[2]
        if kind == "spec":
            raise SpecError(reply[2], reply[3])
        if kind == "invalid":
            raise InvalidInput(reply[2], reply[3])
        if kind == "notfound":
            raise NotFound(reply[2])
        if kind == "key":
            raise KeyError(reply[2])
        if kind == "value":
            raise ValueError(reply[2])
        raise RuntimeError(reply[2])

    def set_target(self, frame: str, pose: pin.SE3) -> None:
        """Move one end effector's target (world frame); stops a running trajectory."""
        if frame not in self.frames:
            raise KeyError(f"frame {frame!r} is not driven; driven frames: {self.frames}")
        self._call("set_target", frame, _to_h(pose))

    def play(self, times, targets: dict[str, list[pin.SE3]], weights=None) -> None:
        """Execute a trajectory (see :meth:`server.live.LiveLoop.play`)."""
        packed = {k: np.stack([_to_h(m) for m in v]) for k, v in targets.items()}
        weights = None if weights is None else {k: np.asarray(w) for k, w in weights.items()}
        self._call("play", np.asarray(times, dtype=float), packed, weights)

    def set_controller(self, scene: str | None = None, solver: str | None = None) -> None:
        """Switch the scene and/or solver between two cycles (see ``LiveLoop``)."""
        self._info.update(self._call("set_controller", scene, solver))
        self._settings.spec = self._info["spec"]

    def set_spec(self, spec) -> None:
        """Replace the controller by a :class:`wbc.spec.ControllerSpec` between two cycles."""
        self._info.update(self._call("set_spec", spec))
        self._settings.spec = self._info["spec"]

    @property
    def spec(self):
        """The live controller's :class:`wbc.spec.ControllerSpec`."""
        return self._info["spec"]

    def set_task(self, name: str, weights=None, activation: float | None = None) -> dict:
        """Change a task's weights and/or activation (see ``LiveLoop.set_task``)."""
        w = None if weights is None else np.asarray(weights, dtype=float)
        out = self._call("set_task", name, w, activation)
        old_w, old_a = self._settings.tasks.get(name, (None, None))
        self._settings.tasks[name] = (
            old_w if w is None else w,
            old_a if activation is None else activation,
        )
        return out

    def describe_tasks(self) -> list[dict]:
        """Configuration of every task of the scene."""
        return self._call("describe_tasks")

    def task_weights(self) -> dict[str, list[float]]:
        """Current weights of the Cartesian tasks."""
        return self._call("task_weights")

    def set_obstacle(self, position: np.ndarray | None) -> None:
        """Put the spherical obstacle at ``position`` (world, m), or remove it (None)."""
        p = None if position is None else np.asarray(position, dtype=float)
        if p is not None and (p.shape != (3,) or not np.isfinite(p).all()):
            raise InvalidInput("position", "needs three finite numbers")
        self._call("set_obstacle", p)
        self._settings.obstacle = p

    def reset(self, q: np.ndarray | None = None) -> None:
        """Put the robot back to ``q`` (default posture) at rest, targets at its hands."""
        self._call("reset", q)

    def timing(self) -> dict:
        """Recent cycles' start lateness and compute time (see ``LiveLoop.timing``)."""
        return self._call("timing")

    def crash(self) -> None:
        """End the child process at once, as a crash would (the watchdog restarts it)."""
        with self._rpc_lock:
            self._conn.send((next(self._ids), "crash", ()))

    def stall(self, seconds: float) -> None:
        """Hold the child's loop for ``seconds``, as a stall would (tests)."""
        with self._rpc_lock:
            self._conn.send((next(self._ids), "stall", (seconds,)))

    # -- snapshots ---------------------------------------------------------------------
    def _snapshot(self, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Consistent copies of the counters, the scalars and ``floats[lo:hi]``."""
        c, f = self._block.counters, self._block.floats
        while True:
            s1 = int(c[_SEQ])
            if s1 % 2 == 0:
                counters, scalars, part = c.copy(), f[:_N_SCALARS].copy(), f[lo:hi].copy()
                if int(c[_SEQ]) == s1:
                    return counters, scalars, part
            time.sleep(0)

    def state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Latest ``(t, q, v)`` (copies)."""
        lay = self.layout
        _, s, part = self._snapshot(lay.state, lay.poses)
        return float(s[_T]), part[: lay.nq], part[lay.nq :]

    def _frames_at(self, start: int) -> dict[str, pin.SE3]:
        _, _, part = self._snapshot(start, start + 12 * len(self.frames))
        return {f: _get_se3(part[12 * k : 12 * k + 12]) for k, f in enumerate(self.frames)}

    def poses(self) -> dict[str, pin.SE3]:
        """World poses of the driven frames after the last cycle."""
        return self._frames_at(self.layout.poses)

    def targets(self) -> dict[str, pin.SE3]:
        """Current end-effector targets (world)."""
        return self._frames_at(self.layout.targets)

    @property
    def version(self) -> int:
        """Increases every cycle; viewers redraw when it changes."""
        return int(self._block.counters[_VERSION])

    @property
    def playing(self) -> bool:
        """Whether a trajectory is being executed."""
        return bool(self._snapshot(0, 0)[1][_PLAYING])

    @property
    def torque_mode(self) -> bool:
        """Whether the scene is on acceleration level (the simulation takes torques)."""
        return bool(self._snapshot(0, 0)[1][_TORQUE])

    @property
    def obstacle(self) -> np.ndarray | None:
        """World position of the obstacle (m), None when there is none."""
        _, s, _ = self._snapshot(0, 0)
        return s[_OBST].copy() if s[_HAS_OBST] else None

    @property
    def scene_name(self) -> str:
        """The live scene."""
        return self._info["scene"]

    @property
    def solver_name(self) -> str:
        """The live solver."""
        return self._info["solver"]

    @property
    def controller_name(self) -> str:
        """Scene and solver classes of the loop."""
        return self._info["controller"]

    @property
    def root_pose(self) -> pin.SE3:
        """World pose of the root frame of the end-effector tasks."""
        return self._world_M_root.copy()

    @property
    def heartbeat_age_s(self) -> float:
        """Seconds since the child last published."""
        return max(0.0, time.monotonic() - float(self._block.floats[_BEAT]))

    @property
    def alive(self) -> bool:
        """Whether the child process runs."""
        return self._process is not None and self._process.is_alive()

    @property
    def running(self) -> bool:
        """Whether the loop was started (and not stopped)."""
        return self._watch is not None

    def stats(self) -> LoopStats:
        """Counters of the loop, over every child since the first."""
        c, s, _ = self._snapshot(0, 0)
        b = self._before
        age = self.heartbeat_age_s
        return LoopStats(
            self.rate_hz,
            float(s[_HZ]),
            int(b[0] + c[_CYCLES]),
            int(b[1] + c[_MISSED]),
            float(s[_LAST_US]),
            float(s[_T]),
            int(b[2] + c[_DIVERGED]),
            int(b[3] + c[_FALLBACKS]),
            overruns=int(b[4] + c[_OVERRUNS]),
            impl=self.impl,
            alive=self.alive,
            stalled=age > self.stall_s,
            heartbeat_age_s=age,
            restarts=self.restarts,
            web_stalls=int(c[_WEB_STALLS]),
            samples_lost=self.samples_lost,
            loop_residual=_residual(s[_LOOP_RES]),
            mapping_residual=_residual(s[_MAP_RES]),
            **self._fall_state(),
        )

    def _fall_state(self) -> dict:
        # a floating base below FALL_HEIGHT_FRACTION of its default height has fallen
        if not self.robot.floating_base:
            return {}
        height = float(self.state()[1][2])
        return {
            "fallen": height < FALL_HEIGHT_FRACTION * float(self.robot.q0[2]),
            "base_height": height,
        }

    # -- hooks and lifecycle -----------------------------------------------------------
    def add_hook(self, hook: Callable[[float, np.ndarray, np.ndarray], None]) -> None:
        """Call ``hook(t, q, v)`` for every cycle from now, in order, on the drain thread."""
        if self._watch is not None:
            self.drain()  # what was published before belongs to the hooks already there
        with self._hooks_lock:
            self._hooks.append(hook)

    def remove_hook(self, hook) -> None:
        """Stop calling ``hook``, after handing it every sample published until now."""
        if self._watch is not None:
            self.drain()
        with self._hooks_lock:
            if hook in self._hooks:
                self._hooks.remove(hook)

    def start(self) -> None:
        """Start watching the child and handing its samples to the hooks."""
        if self._watch is not None:
            return
        self._stop.clear()
        self._read = int(self._block.counters[_HEAD])
        self._watch = threading.Thread(target=self._watchdog, name="loop-watchdog", daemon=True)
        self._pump = threading.Thread(target=self._drain, name="loop-samples", daemon=True)
        self._watch.start()
        self._pump.start()

    def stop(self) -> None:
        """End the child process and free the shared block."""
        self._stop.set()
        for t in (self._watch, self._pump):
            if t is not None:
                t.join(2.0)
        self._watch = self._pump = None
        with self._rpc_lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None
            if self._process is not None:
                self._process.join(2.0)
                if self._process.is_alive():
                    self._process.kill()
                    self._process.join(1.0)
        if self._block.counters is not None:
            self._block.release()
            self._shm.close()
            self._shm.unlink()
