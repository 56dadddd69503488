"""The studio: store, live robot, recording, jobs and viewers behind one object.

The REST API and the viser scene both call this object, so everything the page
does the API does too. It is created and started in the FastAPI lifespan.
"""

from __future__ import annotations

import logging
import threading
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

import robots
import sessions
from sessions import InvalidInput, NotFound, SessionStore
from wbc.solvers import SOLVERS

from .config import StudioConfig
from .jobs import JobKind, JobRunner
from .learn import ModelCache, reproduce, validate_model_file
from .live import LIVE_SCENES, LiveLoop, check_controller
from .recording import Recording
from .rerun_hub import RerunHub

log = logging.getLogger("wbc_studio")

DEFAULT_ROBOT = "dual_panda"
#: end effectors the scene's gizmos drive, per robot
DRIVEN_FRAMES = {
    "panda": ["hand"],
    "dual_panda": ["left_hand", "right_hand"],
    "g1": ["left_hand", "right_hand"],
}


def example_archives() -> list[Path]:
    """The example session archives shipped with the package."""
    folder = resources.files("sessions") / "examples"
    if not folder.is_dir():
        return []
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".wbcs"))


#: how far (m, rad) the live relative poses may be from a reproduction's start for
#: Algorithm 1 to run from the live robot (the spread of demonstrated starts)
START_TOLERANCE = (0.05, 0.2)
#: joint speed of the approach to a reproduction's start (rad/s)
APPROACH_SPEED = 0.5
#: samples of the approach path
APPROACH_SAMPLES = 25
#: time from the end of the approach to the reproduction's first sample (s)
APPROACH_GAP = 0.5


def _pair_distances(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Largest position (m) and rotation (rad) distance over the pairs of two pose vectors."""
    dp, dr = 0.0, 0.0
    for a, b in zip(np.reshape(x, (-1, 6)), np.reshape(y, (-1, 6)), strict=True):
        dp = max(dp, float(np.linalg.norm(a[:3] - b[:3])))
        dr = max(dr, float(np.linalg.norm(pin.log3(pin.exp3(a[3:]).T @ pin.exp3(b[3:])))))
    return dp, dr


def near_start(x_live: np.ndarray, x_start: np.ndarray) -> bool:
    """Whether every pair's live pose lies within :data:`START_TOLERANCE` of the start."""
    dp, dr = _pair_distances(x_live, x_start)
    return dp <= START_TOLERANCE[0] and dr <= START_TOLERANCE[1]


def example_robot(archive: bytes) -> str | None:
    """The robot of a shipped example archive (its manifest), None when unreadable."""
    import io
    import json
    import zipfile

    try:
        with zipfile.ZipFile(io.BytesIO(archive)) as zf:
            return json.loads(zf.read("manifest.json"))["session"]["robot"]
    except (zipfile.BadZipFile, KeyError, ValueError, TypeError):
        return None


class Studio:
    """Everything a running studio holds.

    Args:
        config: server configuration.
        job_kinds: job kinds (name -> :class:`JobKind`); the studio's own by default.
    """

    def __init__(self, config: StudioConfig, job_kinds: dict[str, JobKind] | None = None):
        self.config = config
        self.store = SessionStore(config.data_dir)
        self._robots: dict[str, robots.Robot] = {}
        self._lock = threading.RLock()
        if config.seed_examples:
            self._seed_examples(config.robot)
        listed = self.store.list_sessions()
        self.active_session_id: str | None = listed[0].id if listed else None
        robot_name = config.robot or (listed[0].robot if listed else DEFAULT_ROBOT)
        if not self.known_robot(robot_name):
            raise InvalidInput("robot", f"unknown robot {robot_name!r}; known: {robots.names()}")
        if config.robot is not None:
            match = [s for s in listed if s.robot == config.robot]
            self.active_session_id = match[0].id if match else None
        active = self.active_session()
        self.loop = self._make_loop(robot_name, self._root_for(active))
        self.recording: Recording | None = None
        self.hub = RerunHub() if config.rerun else None
        if job_kinds is None:
            from .tasks import JOB_KINDS

            job_kinds = JOB_KINDS
        self.jobs = JobRunner(self.store, job_kinds, max_parallel=config.max_jobs, rerun_url=None)
        self.models = ModelCache(self.store)
        self.last_reproduction: dict | None = None
        self.scene = None
        self.viser_server = None
        self.controller_client: str | None = None

    def _seed_examples(self, robot: str | None) -> None:
        # An empty store gets every shipped example; a store without a session of the
        # robot asked for (``serve --robot g1``) gets that robot's examples, so the studio
        # always opens on a working session.
        from .examples import ensure_example_model

        present = {s.robot for s in self.store.list_sessions()}
        if present and (robot is None or robot in present):
            return
        for path in example_archives():
            data = path.read_bytes()
            if present and example_robot(data) != robot:
                continue
            info = sessions.import_session(
                self.store, data, known_robots=self.known_robot, validate_model=validate_model_file
            )
            ensure_example_model(self.store, info.id)

    # -- robots ------------------------------------------------------------------------
    @staticmethod
    def known_robot(name: str) -> bool:
        """Whether ``name`` is in the catalog."""
        return name in robots.names()

    def robot(self, name: str) -> robots.Robot:
        """Load (once) and return a catalog robot."""
        with self._lock:
            if name not in self._robots:
                if not self.known_robot(name):
                    raise NotFound(f"no robot {name!r}; known: {', '.join(robots.names())}")
                self._robots[name] = robots.load(name)
            return self._robots[name]

    def _make_loop(self, robot_name: str, root: str = "world") -> LiveLoop:
        robot = self.robot(robot_name)
        frames = DRIVEN_FRAMES.get(robot_name, [f for f in robot.frames if f != "world"][:2])
        return LiveLoop(robot, frames, rate_hz=self.config.loop_hz, root=root)

    def _root_for(self, session: sessions.SessionInfo | None) -> str:
        # The session's first task frame roots the end-effector tasks when it is fixed
        # (world, base), so reproductions map onto live tasks pair by pair.
        if session is None:
            return "world"
        first = session.task_frames[0]
        driven = DRIVEN_FRAMES.get(session.robot, [])
        return first if first in ("world", "base") and first not in driven else "world"

    @property
    def robot_name(self) -> str:
        """Robot of the live loop."""
        return self.loop.robot.name

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Start the loop, the rerun hub and the viser scene."""
        self.loop.start()
        if self.hub is not None:
            if self.hub.start():
                self.jobs.rerun_url = self.hub.grpc_url
            else:
                log.warning("rerun hub not started: %s", self.hub.error)
        if self.config.viser:
            import viser

            from web.scene import TeachingScene

            # viser has no access control of its own, so it listens on loopback only;
            # non-loopback binds reach it through server.viser_proxy.
            self.viser_server = viser.ViserServer(
                host="127.0.0.1", port=self.config.viser_port, verbose=False
            )
            self.scene = TeachingScene(self.viser_server, self)
            self.scene.start()

    def stop(self) -> None:
        """Stop everything started by :meth:`start` and close the store.

        Every step runs even if an earlier one fails, so no process (job, rerun hub)
        outlives the server.
        """
        steps = []
        if self.recording is not None:
            steps.append(self.cancel_recording)
        if self.scene is not None:
            steps.append(self.scene.stop)
        if self.viser_server is not None:
            steps.append(self.viser_server.stop)
        steps += [self.jobs.shutdown, self.loop.stop]
        if self.hub is not None:
            steps.append(self.hub.stop)
        steps.append(self.store.close)
        for step in steps:
            try:
                step()
            except Exception:  # keep shutting down; the log says what failed
                log.exception("shutdown step %s failed", getattr(step, "__qualname__", step))

    # -- sessions ----------------------------------------------------------------------
    def activate(self, session_id: str) -> sessions.SessionInfo:
        """Show ``session_id`` in the scene (switching the live robot if needed)."""
        session = self.store.get_session(session_id)
        with self._lock:
            if self.recording is not None:
                raise InvalidInput("session_id", "stop the recording before switching sessions")
            root = self._root_for(session)
            if session.robot != self.robot_name or root != self.loop.root:
                running = self.loop._thread is not None
                self.loop.stop()
                choice = (self.loop.scene_name, self.loop.solver_name)
                self.loop = self._make_loop(session.robot, root)
                try:  # keep the chosen scene and solver when they fit the new robot
                    self.loop.set_controller(*choice)
                except ValueError:
                    log.info(
                        "controller %s + %s does not fit %s; using the default",
                        *choice,
                        session.robot,
                    )
                if running:
                    self.loop.start()
            self.active_session_id = session_id
        if self.scene is not None:
            self.scene.session_changed()
        return session

    def active_session(self) -> sessions.SessionInfo | None:
        """The session the scene shows."""
        if self.active_session_id is None:
            return None
        try:
            return self.store.get_session(self.active_session_id)
        except NotFound:
            self.active_session_id = None
            return None

    def notify(self) -> None:
        """Tell the scene that stored data changed (demonstrations, models, jobs)."""
        if self.scene is not None:
            self.scene.data_changed()

    # -- recording ---------------------------------------------------------------------
    def start_recording(self, session_id: str, context: dict, label: str = "") -> Recording:
        """Start recording a demonstration of the live robot for ``session_id``."""
        session = self.store.get_session(session_id)
        context = session.schema.validate(context)
        if session.robot != self.robot_name:
            raise InvalidInput(
                "session_id",
                f"session robot {session.robot!r} is not the live robot {self.robot_name!r}; "
                "activate the session first",
            )
        with self._lock:
            if self.recording is not None:
                raise InvalidInput("recording", "a recording is already running")
            rec = Recording(self.loop, session, context, label)
            rec.start()
            self.recording = rec
        self.notify()
        return rec

    def set_recording_context(self, context: dict) -> Recording:
        """Change the context of the running recording."""
        with self._lock:
            if self.recording is None:
                raise InvalidInput("recording", "no recording is running")
            self.recording.context = self.recording.session.schema.validate(context)
            return self.recording

    def stop_recording(self, label: str | None = None) -> sessions.DemoInfo:
        """Stop the recording and store the demonstration."""
        with self._lock:
            if self.recording is None:
                raise InvalidInput("recording", "no recording is running")
            rec, self.recording = self.recording, None
        arrays = rec.stop()
        info = self.store.add_demonstration(
            rec.session.id,
            arrays,
            rec.context,
            rec.label if label is None else label,
            source="recorded",
        )
        self.notify()
        return info

    def cancel_recording(self) -> None:
        """Stop the recording without storing anything."""
        with self._lock:
            rec, self.recording = self.recording, None
        if rec is not None:
            rec.cancel()
        self.notify()

    # -- controller --------------------------------------------------------------------
    def set_target(self, frame: str, position, wxyz=None) -> None:
        """Move an end-effector target (world, m; quaternion w, x, y, z)."""
        p = np.asarray(position, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InvalidInput("position", "needs three finite numbers")
        targets = self.loop.targets()
        if frame not in targets:
            raise InvalidInput("frame", f"{frame!r} is not driven; driven: {list(targets)}")
        if wxyz is None:
            rot = targets[frame].rotation
        else:
            w = np.asarray(wxyz, dtype=float)
            if w.shape != (4,) or not np.all(np.isfinite(w)) or np.linalg.norm(w) < 1e-9:
                raise InvalidInput("wxyz", "needs a finite non-zero quaternion (w, x, y, z)")
            w = w / np.linalg.norm(w)
            rot = pin.Quaternion(w[0], w[1], w[2], w[3]).toRotationMatrix()
        self.loop.set_target(frame, pin.SE3(rot, p))
        if self.scene is not None:
            self.scene.target_moved(frame)

    def set_controller(self, scene: str | None = None, solver: str | None = None) -> None:
        """Switch the live loop's scene and/or solver (see :meth:`LiveLoop.set_controller`).

        Raises:
            InvalidInput: the combination does not fit the live robot (field ``scene`` or
                ``solver``, with the reason).
        """
        try:
            self.loop.set_controller(scene, solver)
        except ValueError as exc:
            field, _, reason = str(exc).partition(": ")
            raise InvalidInput(field, reason) from None
        if self.scene is not None:
            self.scene.controller_changed()

    def controller_choices(self) -> list[dict]:
        """Every live scene with every solver: ``available`` and the ``reason`` if not."""
        out = []
        for scene in LIVE_SCENES:
            for solver in SOLVERS:
                try:
                    check_controller(self.loop.robot, scene, solver)
                    out.append({"scene": scene, "solver": solver, "available": True})
                except ValueError as exc:
                    out.append(
                        {
                            "scene": scene,
                            "solver": solver,
                            "available": False,
                            "reason": str(exc).partition(": ")[2],
                        }
                    )
        return out

    # -- reproduction ------------------------------------------------------------------
    def reproduce(
        self,
        session_id: str,
        model_id: str,
        context: dict,
        execute: bool = False,
        from_robot: bool = True,
        store: bool = True,
    ) -> dict:
        """Reproduce a model for a context; optionally execute it on the live robot.

        Args:
            session_id: the session.
            model_id: a fitted model of the session.
            context: context values (need not have been demonstrated).
            execute: play the predicted task targets, weighted by the predicted
                priorities, on the live robot.
            from_robot: start from the live robot's relative poses (Algorithm 1 from
                the current state) instead of the predicted start; needs the session's
                robot to be live.
            store: keep the reproduction in the session.

        Returns:
            The prediction (see :func:`server.learn.reproduce`), plus ``id`` when stored.
        """
        session = self.store.get_session(session_id)
        live = session.robot == self.robot_name
        if execute and not live:
            raise InvalidInput(
                "execute",
                f"the live robot is {self.robot_name!r}, the session's is "
                f"{session.robot!r}; activate the session first",
            )
        if execute and self.loop.torque_mode:
            raise InvalidInput(
                "execute",
                f"reproductions run on velocity-level scenes (velocity, velocity_qp); "
                f"the live scene is {self.loop.scene_name!r}",
            )
        x_live = None
        if live and (from_robot or execute):
            from learning.recorder import RelativeKinematics

            _, q, v = self.loop.state()
            x_live = RelativeKinematics(self.loop.robot, session.task_frames).compute(q, v).poses
        # Algorithm 1 runs from the live robot only when it stands where the demonstrations
        # start: elsewhere the autonomous system is outside its data, every frame pair drifts
        # on its own and the pairs' targets contradict each other. Then the reproduction
        # starts at the predicted start and the execution first moves the robot there.
        result = reproduce(self.store, self.models, session_id, model_id, context)
        start = "predicted"
        if from_robot and x_live is not None and near_start(x_live, np.asarray(result["x"][0])):
            result = reproduce(self.store, self.models, session_id, model_id, context, x0=x_live)
            start = "robot"
        if store:
            result["id"] = self.store.add_reproduction(session_id, model_id, context, result).id
        result["executed"] = False
        result["start"] = start
        result["approach_s"] = 0.0
        if execute:
            result["approach_s"] = self.execute(session, result, x_live)
            result["executed"] = True
        self.last_reproduction = {"session_id": session_id, **result}
        if self.scene is not None:
            self.scene.reproduction_changed()
        return result

    def execute(
        self, session: sessions.SessionInfo, result: dict, x_live: np.ndarray | None = None
    ) -> float:
        """Play a reproduction's constraints and priorities on the live loop.

        Args:
            session: the reproduction's session (its robot is live).
            result: the reproduction (see :meth:`reproduce`).
            x_live: the live relative poses; when they are away from the reproduction's
                start, an approach moves the robot there first (see :meth:`_approach`).

        Returns:
            The length of the approach (s) before the reproduction's first sample.
        """
        x = np.asarray(result["x"])
        prio = np.asarray(result["priorities"])
        times = np.asarray(result["t"]) / max(result["t"][-1], 1e-9) * result["duration_s"]
        approach_t = np.zeros(0)
        approach_x = np.zeros((0, x.shape[1]))
        if x_live is not None and not near_start(x_live, x[0]):
            approach_t, approach_x = self._approach(session, x[0])
        targets, weights = {}, {}
        for k, (a, b) in enumerate(session.pairs):
            name = f"{a}~{b}"
            if name not in self.loop.tasks:
                continue
            block = np.vstack([approach_x[:, 6 * k : 6 * k + 6], x[:, 6 * k : 6 * k + 6]])
            w = np.vstack([np.ones((len(approach_t), 6)), prio[:, 6 * k : 6 * k + 6]])
            targets[name] = [pin.SE3(pin.exp3(row[3:]), row[:3]) for row in block]
            weights[name] = w
        if not targets:
            raise InvalidInput("execute", "none of the session's frame pairs is a live task")
        if len(approach_t):
            times = np.r_[approach_t, approach_t[-1] + times - times[0] + APPROACH_GAP]
        self.loop.play(times, targets, weights)
        return float(approach_t[-1] + APPROACH_GAP) if len(approach_t) else 0.0

    def _approach(
        self, session: sessions.SessionInfo, x_start: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """A path from the live robot to the demonstrated start nearest ``x_start``.

        The path is the forward kinematics of a straight line in joint space, from the
        live configuration to the first configuration of that demonstration: every
        sample is reachable and inside the joint limits (a straight line in SE(3) from a
        posture far from the task can run an arm into a limit and hold it there).

        Returns:
            Times (s) and relative poses of every pair, shapes (n,) and (n, M).
        """
        from learning.recorder import RelativeKinematics

        best, q_start = np.inf, None
        for d in self.store.list_demonstrations(session.id):
            arrays = self.store.load_demonstration(session.id, d.id)
            dp, dr = _pair_distances(arrays.poses[0].reshape(-1), x_start)
            if dp + 0.1 * dr < best:
                best, q_start = dp + 0.1 * dr, arrays.q[0]
        _, q, v = self.loop.state()
        if q_start is None:
            q_start = q
        kin = RelativeKinematics(self.loop.robot, session.task_frames)
        model = self.loop.robot.model
        joint_distance = float(np.abs(pin.difference(model, q, q_start)).max())
        duration = max(1.0, joint_distance / APPROACH_SPEED)
        s = np.linspace(0.0, 1.0, APPROACH_SAMPLES)
        zero = np.zeros_like(v)
        # smoothstep: the path starts and ends at rest
        poses = [
            kin.compute(pin.interpolate(model, q, q_start, a), zero).poses
            for a in s * s * (3 - 2 * s)
        ]
        return duration * s, np.asarray(poses)
