"""The studio: store, live robot, recording, jobs and viewers behind one object.

It holds the state; what can be done with it lives in :mod:`server.services`, which the
REST API and the viser scene both call, so everything the page does the API does too.
It is created and started in the FastAPI lifespan.
"""

from __future__ import annotations

import logging
import threading
from importlib import resources
from pathlib import Path

import robots
import sessions
from sessions import InvalidInput, NotFound, SessionStore

from .config import StudioConfig
from .jobs import JobKind, JobRunner, reap_orphaned_jobs
from .learn import ModelCache, validate_model_file
from .live import LiveLoop, LoopSettings, session_root
from .recording import Recording
from .rerun_hub import RerunHub
from .services import JobEvents, Services
from .services.controller_spec import (
    attach_example_spec,
    load_session_spec,
    validate_archive_spec,
)
from .settings import StudioSettings

log = logging.getLogger("wbc_studio")

DEFAULT_ROBOT = "dual_panda"


def example_archives(per_robot: bool = False) -> list[Path]:
    """The example session archives shipped with the package.

    Args:
        per_robot: also the examples seeded only for their robot (``serve --robot``):
            ``sessions/examples/arms/`` (one per arm family) and
            ``sessions/examples/humanoids/``.
    """
    folder = resources.files("sessions") / "examples"
    if not folder.is_dir():
        return []
    folders = [folder, folder / "arms", folder / "humanoids"] if per_robot else [folder]
    return [
        Path(str(p))
        for f in folders
        if f.is_dir()
        for p in sorted(f.iterdir(), key=lambda p: p.name)
        if p.name.endswith(".wbcs")
    ]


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
        robots.use_user_dir(config.data_dir / "robots")  # robots users added (POST /api/robots)
        # Job processes of a crashed server end before the store marks their jobs.
        reaped = reap_orphaned_jobs(config.data_dir)
        if reaped:
            log.warning("killed %d job process(es) left by the previous server", len(reaped))
        self.store = SessionStore(config.data_dir)
        self._robots: dict[str, robots.Robot] = {}
        #: guards the recording and the swap of the live loop
        self.lock = threading.RLock()
        if config.seed_examples:
            self._seed_examples(config.robot)
        listed = self.store.list_sessions()
        self.settings = StudioSettings.load(config.data_dir)
        # the session shown before the restart, else the first one
        listed.sort(key=lambda s: s.id != self.settings.active_session_id)
        self.active_session_id: str | None = listed[0].id if listed else None
        robot_name = config.robot or (listed[0].robot if listed else DEFAULT_ROBOT)
        if not self.known_robot(robot_name):
            raise InvalidInput("robot", f"unknown robot {robot_name!r}; known: {robots.names()}")
        if config.robot is not None:
            match = [s for s in listed if s.robot == config.robot]
            self.active_session_id = match[0].id if match else None
        active = self.active_session()
        self.loop = self._make_loop(robot_name, self._root_for(active))
        load_session_spec(self, active)
        self._restore_settings()
        #: increases whenever :attr:`loop` is replaced, so viewers rebuild the robot
        self.loop_generation = 0
        self.recording: Recording | None = None
        self.hub = RerunHub() if config.rerun else None
        if job_kinds is None:
            from .tasks import JOB_KINDS

            job_kinds = JOB_KINDS
        self.job_events = JobEvents()
        # a job's end changes what the scene lists (a fitted model, a run) wherever it began
        self.job_events.on_final(lambda job: self.notify())
        self.jobs = JobRunner(
            self.store,
            job_kinds,
            max_parallel=config.max_jobs,
            events=self.job_events,
            ray_address=config.ray_address,
        )
        self.models = ModelCache(self.store)
        self.last_reproduction: dict | None = None
        self.scene = None
        self.assistant_panel = None
        self.viser_server = None
        #: the token viser's port asks of every connection (server.viser_access)
        self.viser_token: str | None = None
        self.controller_client: str | None = None
        self.services = Services(self)

    def _seed_examples(self, robot: str | None) -> None:
        # An empty store gets every example of the top folder; a store without a session
        # of the robot asked for (``serve --robot ur5``) gets that robot's examples, the
        # per-robot examples included, so the studio always opens on a working session.
        from .examples import ensure_example_model

        present = {s.robot for s in self.store.list_sessions()}
        if present and (robot is None or robot in present):
            return
        top = set(example_archives())
        for path in example_archives(per_robot=robot is not None):
            data = path.read_bytes()
            if (present or path not in top) and example_robot(data) != robot:
                continue
            info = sessions.import_session(
                self.store,
                data,
                known_robots=self.known_robot,
                validate_model=validate_model_file,
                validate_controller=validate_archive_spec,
            )
            ensure_example_model(self.store, info.id)
            attach_example_spec(self.store, info.id, path.stem)

    # -- robots ------------------------------------------------------------------------
    @staticmethod
    def known_robot(name: str) -> bool:
        """Whether ``name`` is in the catalog."""
        return name in robots.names()

    def robot(self, name: str) -> robots.Robot:
        """Load (once) and return a catalog robot."""
        with self.lock:
            if name not in self._robots:
                if not self.known_robot(name):
                    raise NotFound(f"no robot {name!r}; known: {', '.join(robots.names())}")
                self._robots[name] = robots.load(name)
            return self._robots[name]

    def _make_loop(self, robot_name: str, root: str = "world"):
        robot = self.robot(robot_name)
        frames = robot.driven_frames or [f for f in robot.frames if f != "world"][:2]
        settings = LoopSettings(rate_hz=self.config.loop_hz, root=root)
        if self.config.loop == "process":
            from .loop_process import ProcessLoop

            return ProcessLoop(robot, frames, settings)
        return LiveLoop(robot, frames, settings)

    def _root_for(self, session: sessions.SessionInfo | None) -> str:
        if session is None:
            return "world"
        return session_root(self.robot(session.robot), list(session.task_frames))

    @property
    def robot_name(self) -> str:
        """Robot of the live loop."""
        return self.loop.robot.name

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Start the loop, the rerun hub and the viser scene."""
        self.loop.start()
        if self.hub is not None and not self.hub.start():
            log.warning("rerun hub not started: %s", self.hub.error)
        if self.config.viser:
            from web.assistant import attach_assistant
            from web.scene import TeachingScene

            from .viser_access import start_viser

            # viser has no access control of its own: it listens on loopback with a
            # per-start token that only the studio's proxy sends (server.viser_access).
            self.viser_server, self.viser_token = start_viser(self.config.viser_port)
            self.scene = TeachingScene(self.viser_server, self.services)
            self.scene.start()
            self.assistant_panel = attach_assistant(self.scene)

    def stop(self) -> None:
        """Stop everything started by :meth:`start` and close the store.

        Every step runs even if an earlier one fails, so no process (job, rerun hub)
        outlives the server.
        """
        steps = []
        if self.recording is not None:
            steps.append(self.services.recording.interrupt)
        if self.assistant_panel is not None:
            steps.append(self.assistant_panel.stop)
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
        with self.lock:
            if self.recording is not None:
                raise InvalidInput("session_id", "stop the recording before switching sessions")
            root = self._root_for(session)
            if session.robot != self.robot_name or root != self.loop.root:
                running = self.loop.running
                self.loop.stop()
                choice = (self.loop.scene_name, self.loop.solver_name)
                self.loop = self._make_loop(session.robot, root)
                self.loop_generation += 1
                try:  # keep the chosen scene and solver when they fit the new robot
                    self.loop.set_controller(*choice)
                except InvalidInput:
                    log.info(
                        "controller %s + %s does not fit %s; using the default",
                        *choice,
                        session.robot,
                    )
                if running:
                    self.loop.start()
            self.active_session_id = session_id
            load_session_spec(self, session)
        self.settings.active_session_id = session_id
        self.settings.save()
        if self.scene is not None:
            self.scene.session_changed()
        return session

    def _restore_settings(self) -> None:
        """Put back the controller and task weights chosen before the restart."""
        st = self.settings
        if st.scene or st.solver:
            try:
                self.loop.set_controller(st.scene, st.solver)
            except InvalidInput as exc:
                log.info("saved controller not restored: %s", exc)
        for name, task in st.tasks.get(self.robot_name, {}).items():
            try:
                self.loop.set_task(name, task.get("weights"), task.get("activation"))
            except (InvalidInput, NotFound) as exc:
                log.info("saved task %s not restored: %s", name, exc)

    def active_session(self) -> sessions.SessionInfo | None:
        """The session the scene shows."""
        if self.active_session_id is None:
            return None
        try:
            return self.store.get_session(self.active_session_id)
        except NotFound:
            self.active_session_id = None
            return None

    def delete_session(self, session_id: str) -> None:
        """Delete a session; the scene stops showing it if it was the active one.

        Raises:
            InvalidInput: a recording of this session is running.
        """
        with self.lock:
            if self.recording is not None and self.recording.session.id == session_id:
                raise InvalidInput("session_id", "a recording of this session is running")
            self.store.delete_session(session_id)
            was_active = self.active_session_id == session_id
            if was_active:
                self.active_session_id = None
        if was_active:
            self.settings.active_session_id = None
            self.settings.save()
            if self.scene is not None:
                self.scene.session_changed()
        self.notify()

    def rename_session(
        self, session_id: str, name: str | None, description: str | None
    ) -> sessions.SessionInfo:
        """Rename a session or change its description; the scene's title follows."""
        info = self.store.update_session(session_id, name, description)
        if self.scene is not None and session_id == self.active_session_id:
            self.scene.session_renamed()
        return info

    def notify(self) -> None:
        """Tell the scene that stored data changed (demonstrations, models, jobs)."""
        if self.scene is not None:
            self.scene.data_changed()
