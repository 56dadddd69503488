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


def example_archives() -> list[Path]:
    """The example session archives shipped with the package."""
    folder = resources.files("sessions") / "examples"
    if not folder.is_dir():
        return []
    return sorted(Path(str(p)) for p in folder.iterdir() if p.name.endswith(".wbcs"))


class Studio:
    """Everything a running studio holds.

    Args:
        config: server configuration.
        job_kinds: job kinds (name -> :class:`JobKind`); the studio's own by default.
    """

    def __init__(self, config: StudioConfig, job_kinds: dict[str, JobKind] | None = None):
        self.config = config
        robots.use_user_dir(config.data_dir / "robots")  # robots users added (POST /api/robots)
        self.store = SessionStore(config.data_dir)
        self._robots: dict[str, robots.Robot] = {}
        self._lock = threading.RLock()
        if config.seed_examples and not self.store.list_sessions():
            from .examples import ensure_example_model

            for path in example_archives():
                info = sessions.import_session(
                    self.store,
                    path.read_bytes(),
                    known_robots=self.known_robot,
                    validate_model=validate_model_file,
                )
                ensure_example_model(self.store, info.id)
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
        frames = robot.driven_frames or [f for f in robot.frames if f != "world"][:2]
        return LiveLoop(robot, frames, rate_hz=self.config.loop_hz, root=root)

    def _root_for(self, session: sessions.SessionInfo | None) -> str:
        # The session's first task frame roots the end-effector tasks when it is fixed
        # (world, base), so reproductions map onto live tasks pair by pair.
        if session is None:
            return "world"
        first = session.task_frames[0]
        driven = self.robot(session.robot).driven_frames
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
        x0 = None
        if from_robot and live:
            from learning.recorder import RelativeKinematics

            _, q, v = self.loop.state()
            x0 = RelativeKinematics(self.loop.robot, session.task_frames).compute(q, v).poses
        result = reproduce(self.store, self.models, session_id, model_id, context, x0=x0)
        if store:
            result["id"] = self.store.add_reproduction(session_id, model_id, context, result).id
        result["executed"] = False
        if execute:
            self.execute(session, result)
            result["executed"] = True
        self.last_reproduction = {"session_id": session_id, **result}
        if self.scene is not None:
            self.scene.reproduction_changed()
        return result

    def execute(self, session: sessions.SessionInfo, result: dict) -> None:
        """Play a reproduction's constraints and priorities on the live loop."""
        x = np.asarray(result["x"])
        prio = np.asarray(result["priorities"])
        times = np.asarray(result["t"]) / max(result["t"][-1], 1e-9) * result["duration_s"]
        targets, weights = {}, {}
        for k, (a, b) in enumerate(session.pairs):
            name = f"{a}~{b}"
            if name not in self.loop.tasks:
                continue
            block = x[:, 6 * k : 6 * k + 6]
            targets[name] = [pin.SE3(pin.exp3(row[3:]), row[:3]) for row in block]
            weights[name] = prio[:, 6 * k : 6 * k + 6]
        if not targets:
            raise InvalidInput("execute", "none of the session's frame pairs is a live task")
        self.loop.play(times, targets, weights)
