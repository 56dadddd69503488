"""The viser teaching scene: the live robot, end-effector gizmos, the record panel.

The scene reads the live loop's state at ``fps`` on its own thread and pushes the
joint configuration to the robot's meshes (``ViserUrdf``). Dragging a gizmo moves
that end effector's target; the controller follows. Setting a gizmo from Python
does not fire its callbacks, so moving targets from the API cannot loop back.

Viser callbacks run on a thread pool: every shared state change goes through
the studio (which locks) or through ``self._lock``.

One browser controls at a time: the first to drag takes control, the others see
who does in the panel and their drags are put back, until the controller leaves
or someone presses *Take control*.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from typing import Any, Protocol

import numpy as np
import pinocchio as pin
import viser
from viser.extras import ViserUrdf

GIZMO_SCALE = 0.18
#: a gizmo this far from its target (m, 1 − |⟨q, q'⟩|) is moved there at the next redraw
GIZMO_TOLERANCE = (1e-4, 1e-7)
#: seconds after the last drag event before the redraw moves gizmos again
DRAG_QUIET_S = 0.5
CAMERA_POSITION = (1.9, -1.1, 1.9)  # m, world: in front of the table, to the right
CAMERA_LOOK_AT = (0.35, 0.0, 1.0)
#: colors of demonstration paths (RGB), one per demonstration in list order
DEMO_COLORS = ((40, 90, 200), (150, 60, 170), (0, 140, 150), (120, 120, 40), (200, 80, 120))
#: the demonstrations drawn with a reproduction, and their color
NEAREST_K = 2
NEAREST_COLOR = (235, 140, 20)


class ServicesPort(Protocol):
    """What the scene needs of the studio: its services (``server.services.Services``).

    The scene reaches the store, the live loop and the jobs only through these.
    """

    live: Any
    obstacles: Any
    recording: Any
    demonstrations: Any
    fit: Any
    optimize: Any
    reproduction: Any
    jobs: Any
    controller_client: str | None
    last_reproduction: dict | None

    def active_session(self): ...  # noqa: D102


def _wxyz(rotation: np.ndarray) -> np.ndarray:
    q = pin.Quaternion(rotation)
    return np.array([q.w, q.x, q.y, q.z])


class TeachingScene:
    """The scene and GUI on a viser server, driven by a studio.

    Args:
        server: the viser server (created in the FastAPI lifespan).
        services: the studio's services.
        fps: robot redraw rate (Hz).
    """

    def __init__(self, server: viser.ViserServer, services: ServicesPort, fps: float = 30.0):
        self.server = server
        self.services = services
        self.fps = fps
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._robot_name: str | None = None
        self._generation: int | None = None
        self._urdf: ViserUrdf | None = None
        self._cfg_index: np.ndarray | None = None
        self._gizmos: dict[str, viser.TransformControlsHandle] = {}
        self._gui: list = []
        self._context_inputs: dict[str, Any] = {}
        self.frames_drawn = 0
        self.priority_samples = 0
        #: seconds from a gizmo update received to the redraw of a cycle that used it
        self.latencies: deque[float] = deque(maxlen=1000)
        self._pending: tuple[float, int] | None = None
        self._urgent = threading.Event()
        self.last_drawn_version = -1
        self.last_draw_time = 0.0
        server.on_client_disconnect(self._client_left)

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Build the scene and start redrawing."""
        self.server.scene.set_up_direction("+z")
        cam = self.server.initial_camera
        cam.look_at = CAMERA_LOOK_AT
        cam.position = CAMERA_POSITION
        self.server.scene.add_grid("/ground", width=3.0, height=3.0, cell_size=0.1)
        self._build_robot()
        self._build_gui()
        self._thread = threading.Thread(target=self._run, name="viser-scene", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop redrawing."""
        self._stop.set()
        self._urgent.set()
        if self._thread is not None:
            self._thread.join(2.0)

    def _run(self) -> None:
        period = 1.0 / self.fps
        while not self._stop.is_set():
            # A drag wakes the thread early: it redraws as soon as a control cycle has run
            # with the new target, instead of at the next frame tick.
            self._urgent.wait(period)
            pending = self._pending
            if pending is not None:
                t_rx, version_rx = pending
                deadline = time.monotonic() + period
                while self.services.live.version <= version_rx + 1 and time.monotonic() < deadline:
                    time.sleep(0.001)
            try:
                self.redraw()
            except Exception:  # a transient viser error must not end the redraw thread
                time.sleep(period)
            if pending is not None and self.last_drawn_version > pending[1] + 1:
                self.latencies.append(self.last_draw_time - pending[0])
                with self._lock:
                    if self._pending is pending:
                        self._pending = None
                        self._urgent.clear()

    # -- robot -------------------------------------------------------------------------
    def _build_robot(self) -> None:
        with self._lock:
            live = self.services.live
            robot = live.robot
            if self._urdf is not None:
                self._urdf.remove()
            for g in self._gizmos.values():
                g.remove()
            self._gizmos = {}
            # The URDF hangs under a frame that carries a floating base's pose (the
            # free-flyer block of q); a fixed base stays at the origin.
            self._base = self.server.scene.add_frame("/robot", show_axes=False)
            self._floating = bool(robot.floating_base)
            self._urdf = ViserUrdf(self.server, robot.urdf, root_node_name="/robot")
            names = self._urdf.get_actuated_joint_names()
            model = robot.model
            self._cfg_index = np.array([model.joints[model.getJointId(n)].idx_q for n in names])
            self._robot_name = robot.name
            self._generation = live.generation
            for frame, pose in live.targets().items():
                handle = self.server.scene.add_transform_controls(
                    f"/targets/{frame}",
                    scale=GIZMO_SCALE,
                    position=pose.translation,
                    wxyz=_wxyz(pose.rotation),
                    depth_test=False,
                )
                handle.on_update(self._gizmo_callback(frame))
                self._gizmos[frame] = handle
            self.last_drawn_version = -1
        self.redraw()

    def _gizmo_callback(self, frame: str):
        def on_update(event) -> None:
            who = f"client {event.client_id}" if event.client_id is not None else "server"
            with self._lock:
                if self.services.controller_client is None:
                    self.services.controller_client = who
                    self._refresh_status()
                elif self.services.controller_client != who:
                    self._put_back(frame)
                    return
            handle = event.target
            live = self.services.live
            self._last_drag = time.monotonic()
            live.set_target(
                frame, np.asarray(handle.position), np.asarray(handle.wxyz), from_scene=True
            )
            with self._lock:
                if self._pending is None:
                    self._pending = (time.monotonic(), live.version)
            self._urgent.set()

        return on_update

    def _put_back(self, frame: str) -> None:
        pose = self.services.live.targets()[frame]
        handle = self._gizmos[frame]
        handle.position = pose.translation
        handle.wxyz = _wxyz(pose.rotation)

    def sync_gizmos(self) -> int:
        """Move every gizmo that is off its live target there; returns how many moved.

        Targets move without the scene (a reproduction or replay plays them, a reset
        puts them at the hands, a controller switch carries them over), so the redraw
        calls this: the next drag starts where the target is. A gizmo being dragged
        is left alone.
        """
        if time.monotonic() - getattr(self, "_last_drag", -np.inf) < DRAG_QUIET_S:
            return 0
        moved = 0
        targets = self.services.live.targets()
        with self._lock:
            for frame, handle in self._gizmos.items():
                pose = targets.get(frame)
                if pose is None:
                    continue
                wxyz = _wxyz(pose.rotation)
                off = np.linalg.norm(np.asarray(handle.position) - pose.translation)
                turned = 1.0 - abs(float(np.dot(np.asarray(handle.wxyz), wxyz)))
                if off > GIZMO_TOLERANCE[0] or turned > GIZMO_TOLERANCE[1]:
                    handle.position = pose.translation
                    handle.wxyz = wxyz
                    moved += 1
        return moved

    def _client_left(self, client) -> None:
        with self._lock:
            if self.services.controller_client == f"client {client.client_id}":
                self.services.controller_client = None
                self._refresh_status()

    def redraw(self) -> None:
        """Push the latest joint configuration to the meshes (when it changed)."""
        live = self.services.live
        if live.generation != self._generation:
            self._build_robot()
            return
        version = live.version
        if version == self.last_drawn_version:
            return
        _, q, _ = live.state()
        with self._lock:
            if self._floating:
                self._base.position = q[:3]
                self._base.wxyz = np.array([q[6], q[3], q[4], q[5]])  # pinocchio: x, y, z, w
            self._urdf.update_cfg(q[self._cfg_index])
            self.last_drawn_version = version
            self.frames_drawn += 1
            self.last_draw_time = time.monotonic()
        if self.frames_drawn % 10 == 0:
            self._refresh_alert()
            if self.services.recording.status().recording:
                self._refresh_status()
            self._refresh_fit()
        if live.playing or self.frames_drawn % 10 == 0:
            self._refresh_priorities()
            self.sync_gizmos()

    def target_moved(self, frame: str) -> None:
        """A target changed outside the scene (API): move its gizmo."""
        if frame in self._gizmos:
            self._put_back(frame)

    def targets_reset(self) -> None:
        """All targets changed (robot reset)."""
        for frame in list(self._gizmos):
            self._put_back(frame)

    # -- GUI ---------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        with self._lock:
            for h in self._gui:
                h.remove()
            self._gui = []
            self._context_inputs = {}
            self._decimals: dict[str, int] = {}
            session = self.services.active_session()
            self._title = gui.add_markdown(self._title_text(session))
            self._status = gui.add_markdown("")
            self._take = gui.add_button(
                "Take control", hint="drive the gizmos from this browser (others watch)"
            )
            self._take.on_click(self._take_control)
            # A fall, a divergence or a solver fallback is shown here with a Reset.
            self._alert = gui.add_markdown("")
            self._alert_reset = gui.add_button(
                "Reset robot", color="red", hint="back to the default posture, at rest"
            )
            self._alert_reset.on_click(lambda _: self._reset())
            self._alert_reset.visible = False
            self._alert_seen = (0, 0)
            self._gui += [self._title, self._status, self._take, self._alert, self._alert_reset]
            if session is not None:
                folder = gui.add_folder("Record")
                self._gui.append(folder)
                with folder:
                    for var in session.schema.variables:
                        if var.kind == "real":
                            # a round step (10^k, about 1/100 of the range) keeps typed values
                            step = 10.0 ** math.floor(math.log10((var.high - var.low) / 100.0))
                            self._decimals[var.name] = max(0, -int(math.log10(step)))
                            h = gui.add_slider(
                                f"{var.name} ({var.unit})" if var.unit else var.name,
                                min=var.low,
                                max=var.high,
                                step=step,
                                initial_value=var.default,
                                hint=f"context: {var.name} of the next demonstration or "
                                f"reproduction ({var.low:g} to {var.high:g} {var.unit})",
                            )
                        else:
                            h = gui.add_dropdown(
                                var.name,
                                list(var.categories),
                                initial_value=var.default,
                                hint=f"context: {var.name} of the next demonstration or "
                                "reproduction",
                            )
                        self._context_inputs[var.name] = h
                    self._label = gui.add_text(
                        "label", initial_value="", hint="a name for the next demonstration"
                    )
                    self._record = gui.add_button(
                        "Record",
                        color="red",
                        hint="start recording a demonstration in the context above; "
                        "press again to stop and store it",
                    )
                    self._record.on_click(self._toggle_record)
                demos = gui.add_folder("Demonstrations")
                self._gui.append(demos)
                with demos:
                    self._demo_list = gui.add_markdown("")
                    self._demo_pick = gui.add_dropdown(
                        "demonstration", ["-"], hint="the demonstration Replay and Delete act on"
                    )
                    replay = gui.add_button(
                        "Replay", hint="play the picked demonstration on the robot"
                    )
                    replay.on_click(lambda _: self._replay())
                    delete = gui.add_button(
                        "Delete",
                        color="gray",
                        hint="move the picked demonstration to the trash (Undo brings it back)",
                    )
                    delete.on_click(self._ask_delete)
                    self._undo = gui.add_button(
                        "Undo delete",
                        color="gray",
                        hint="restore the demonstration deleted (or trimmed) last",
                    )
                    self._undo.on_click(lambda _: self._undo_delete())
                    self._curation_status = gui.add_markdown("")
                    self._paths_folder = gui.add_folder("3D paths", expand_by_default=False)
                    self._path_boxes: dict[str, Any] = {}
                    self._path_nodes: dict[str, list] = {}
                learn = gui.add_folder("Learn")
                self._gui.append(learn)
                with learn:
                    self._fit = gui.add_button(
                        "Fit", hint="fit a model on this session's demonstrations (a job)"
                    )
                    self._fit.on_click(lambda _: self._start_fit())
                    self._fit_progress = gui.add_progress_bar(0.0)
                    self._fit_status = gui.add_markdown("")
                    self._cancel = gui.add_button(
                        "Cancel job", color="gray", hint="stop the running fit or optimization"
                    )
                    self._cancel.on_click(lambda _: self._cancel_job())
                    self._cancel.visible = False
                    self._model_pick = gui.add_dropdown(
                        "model", ["-"], hint="the model Reproduce and Optimize use"
                    )
                    self._model_options: dict[str, str] = {}
                    self._model_pick.on_update(lambda _: self._pick_model())
                    self._warnings = gui.add_markdown("")
                    self._reproduce = gui.add_button(
                        "Reproduce",
                        color="green",
                        hint="predict the task for the context above and run it on the robot",
                    )
                    self._reproduce.on_click(lambda _: self._start_reproduce())
                    self._prio_plot = gui.add_uplot(
                        data=(np.zeros(1), np.zeros(1)),
                        series=(
                            viser.uplot.Series(label="t (s)"),
                            viser.uplot.Series(label="priority"),
                        ),
                        title="priorities",
                        aspect=1.6,
                        scales={
                            "x": viser.uplot.Scale(time=False),
                            "y": viser.uplot.Scale(auto=False, range=(0.0, 1.05)),
                        },
                    )
                    self._prio_names: list[str] = []
                    self._optimize = gui.add_button(
                        "Optimize priorities",
                        hint="search priority functions for the context above with CMA-ES (a job)",
                    )
                    self._optimize.on_click(lambda _: self._start_optimize())
                tasks = gui.add_folder("Tasks", expand_by_default=False)
                self._gui.append(tasks)
                with tasks:
                    for t in self.services.live.describe_tasks():
                        h = gui.add_slider(
                            f"{t['name']}",
                            min=0.0,
                            max=1.0,
                            step=0.01,
                            initial_value=t["activation"],
                            hint=f"activation of the {t['type']} task",
                        )
                        h.on_update(self._activation_callback(t["name"]))
                    self._task_info = gui.add_markdown(self._tasks_markdown())
            control = gui.add_folder("Controller", expand_by_default=False)
            self._gui.append(control)
            with control:
                live = self.services.live
                choices = live.controller_choices()
                self._scene_pick = gui.add_dropdown(
                    "scene",
                    list(dict.fromkeys(c.scene for c in choices)),
                    initial_value=live.scene_name,
                    hint="the optimization problem of the whole-body controller",
                )
                self._solver_pick = gui.add_dropdown(
                    "solver",
                    list(dict.fromkeys(c.solver for c in choices)),
                    initial_value=live.solver_name,
                    hint="the solver of that problem",
                )
                apply = gui.add_button(
                    "Switch controller",
                    hint="switch to the scene and solver above between two cycles",
                )
                apply.on_click(lambda _: self._switch_controller())
                self._controller_info = gui.add_markdown(self._controller_markdown())
            obstacle = gui.add_folder("Obstacle", expand_by_default=False)
            self._gui.append(obstacle)
            with obstacle:
                add = gui.add_button(
                    "Add obstacle", hint="place a sphere near a hand; drag it, the arms avoid it"
                )
                add.on_click(lambda _: self._add_obstacle())
                remove = gui.add_button(
                    "Remove obstacle", color="gray", hint="take the obstacle away"
                )
                remove.on_click(lambda _: self._remove_obstacle())
            reset = gui.add_button(
                "Reset robot", hint="put the robot back to its default posture, at rest"
            )
            reset.on_click(lambda _: self._reset())
            self._gui.append(reset)
        self._refresh_status()
        self._refresh_demos()

    def context(self) -> dict:
        """The context currently entered in the form."""
        with self._lock:
            return {
                name: round(float(h.value), self._decimals[name])
                if name in self._decimals
                else h.value
                for name, h in self._context_inputs.items()
            }

    def fill_context(self, values: dict) -> None:
        """Set the Record form to ``values`` (unknown names ignored, reals clamped and rounded)."""
        with self._lock:
            for name, value in values.items():
                h = self._context_inputs.get(name)
                if h is None:
                    continue
                if name in self._decimals:
                    value = round(min(max(float(value), h.min), h.max), self._decimals[name])
                h.value = value

    def _take_control(self, event) -> None:
        with self._lock:
            self.services.controller_client = f"client {event.client_id}"
        self._refresh_status()

    def _toggle_record(self, event) -> None:
        session = self.services.active_session()
        if session is None:
            return
        recording = self.services.recording
        try:
            if not recording.status().recording:
                recording.start(session.id, self.context(), self._label.value)
                self._record.label = "Stop"
            else:
                stopped = recording.stop(self._label.value)
                self._record.label = "Record"
                if stopped.trim is not None and hasattr(self, "_curation_status"):
                    span = stopped.trim
                    self._curation_status.content = (
                        f"stored {stopped.demo.title}: idle start and end trimmed, "
                        f"{span.n_kept} of {span.n_samples} samples kept "
                        f"({span.start:.2f}–{span.end:.2f} s); Undo brings back the whole take"
                    )
        except ValueError as exc:
            self._status.content = f"⚠ {exc}"
            return
        self._refresh_status()

    def _reset(self) -> None:
        self.services.live.reset()  # moves the gizmos back through targets_reset
        stats = self.services.live.stats()
        self._alert_seen = (stats.diverged, stats.fallbacks)
        self._refresh_alert()

    def alert_text(self) -> str:
        """What went wrong in the loop since the last reset ("" when nothing did)."""
        stats = self.services.live.stats()
        diverged = stats.diverged - self._alert_seen[0]
        fallbacks = stats.fallbacks - self._alert_seen[1]
        lines = []
        if stats.fallen:
            # closed-loop legs stand on the actuation-space scene, other bases on the tree's
            torque = self.services.live.robot.default_controller[0]
            torque = torque if torque == "actuation_tsid" else "acceleration_tsid"
            lines.append(
                f"⚠ **the robot fell** (base at {stats.base_height:.2f} m): "
                f"press Reset, or pick a torque-level controller ({torque})"
            )
        if diverged > 0:
            lines.append(f"⚠ the simulation diverged {diverged}× (state restored)")
        if fallbacks > 0:
            lines.append(f"⚠ the QP failed {fallbacks}× (damped least-squares fallback used)")
        return "  \n".join(lines)

    def _refresh_alert(self) -> None:
        if not hasattr(self, "_alert"):
            return
        text = self.alert_text()
        if self._alert.content != text:
            self._alert.content = text
        self._alert_reset.visible = bool(text)

    def _refresh_status(self) -> None:
        who = self.services.controller_client
        rec = self.services.recording.status()
        lines = [f"control: {who or 'free'}"]
        if rec.recording:
            lines.append(f"● recording: {rec.n_samples} samples, {rec.duration:.1f} s")
        self._status.content = "  \n".join(lines)

    def _start_fit(self) -> None:
        session = self.services.active_session()
        if session is None:
            return
        try:
            job = self.services.fit.submit(session.id)
        except ValueError as exc:
            self._fit_status.content = f"⚠ {exc}"
            return
        self._fit_job = job.id
        self._fit_status.content = "fit queued"
        self._cancel.visible = True

    def _refresh_fit(self) -> None:
        jid = getattr(self, "_fit_job", None)
        if jid is None or not hasattr(self, "_fit_progress"):
            return
        job = self.services.jobs.get(jid)
        self._fit_progress.value = 100.0 * job.progress
        self._fit_status.content = f"{job.kind} {job.state}: {job.message}"
        if job.kind == "optimize" and job.state == "succeeded" and job.result:
            r = job.result  # the run's curves and Apply are on the page and the API
            self._fit_status.content = (
                f"optimize succeeded: {r['seed_cost']:.4g} → {r['best_cost']:.4g}; "
                "see *Optimization results* on the page to view and apply"
            )
        done = job.state in ("succeeded", "failed", "cancelled")
        self._cancel.visible = not done
        if done:
            self._fit_job = None
            self._refresh_models()

    def _cancel_job(self) -> None:
        jid = getattr(self, "_fit_job", None)
        if jid is None:
            return
        try:
            job = self.services.jobs.cancel(jid)
        except ValueError as exc:
            self._fit_status.content = f"⚠ {exc}"
            return
        self._fit_status.content = f"{job.kind} {job.state}: cancel requested"

    def _refresh_models(self) -> None:
        """The model picker: every model of the session, newest first, at the active one."""
        session = self.services.active_session()
        if session is None or not hasattr(self, "_model_pick"):
            return
        models = self.services.models.list(session.id)
        options = {}
        for m in reversed(models):
            when = time.strftime("%Y-%m-%d %H:%M", time.localtime(m.created))
            n = m.metrics.get("n_demonstrations", len(m.demonstrations))
            options[f"{m.kind} · {when} · {n} demos · {m.id[:6]}"] = m.id
        active = self.services.models.active(session.id).model
        shown = next((k for k, v in options.items() if active and v == active.id), "-")
        with self._lock:
            self._syncing_model = True  # a value set here is the server's, not a pick
            try:
                if list(options) != list(self._model_options):
                    self._model_options = options
                    self._model_pick.options = list(options) or ["-"]
                self._model_pick.value = shown
            finally:
                self._syncing_model = False

    def _pick_model(self) -> None:
        """A model picked in the panel becomes the session's active model (page too)."""
        session = self.services.active_session()
        picked = self._model_options.get(self._model_pick.value)
        if session is None or picked is None or getattr(self, "_syncing_model", False):
            return
        try:
            self.services.models.set_active(session.id, picked)
        except (KeyError, ValueError) as exc:  # deleted meanwhile (NotFound)
            self._fit_status.content = f"⚠ {exc}"

    def _add_obstacle(self) -> None:
        self.services.obstacles.place_near_hand()  # shown through obstacle_moved

    def _remove_obstacle(self) -> None:
        self.services.obstacles.remove()

    def obstacle_moved(self) -> None:
        """Show (or hide) the obstacle and its gizmo where the loop has it."""
        p = self.services.obstacles.position
        with self._lock:
            if p is None:
                for h in getattr(self, "_obstacle_nodes", ()):
                    h.remove()
                self._obstacle_nodes = ()
                return
            if not getattr(self, "_obstacle_nodes", ()):
                gizmo = self.server.scene.add_transform_controls(
                    "/obstacle", scale=0.12, disable_rotations=True, position=p, depth_test=False
                )
                sphere = self.server.scene.add_icosphere(
                    "/obstacle/sphere", radius=0.04, color=(220, 60, 40)
                )

                def on_update(event) -> None:
                    self.services.obstacles.place(event.target.position, from_scene=True)

                gizmo.on_update(on_update)
                self._obstacle_nodes = (sphere, gizmo)
            else:
                self._obstacle_nodes[1].position = p

    def _switch_controller(self) -> None:
        try:
            self.services.live.set_controller(self._scene_pick.value, self._solver_pick.value)
        except Exception as exc:  # the reason of a refused combination, shown in the panel
            self._controller_info.content = f"{self._controller_markdown()}\n\n**refused:** {exc}"

    def _controller_markdown(self) -> str:
        live = self.services.live
        mode = "torque mode" if live.torque_mode else "joint servos"
        return f"live: `{live.scene_name}` + `{live.solver_name}` ({mode})"

    def controller_changed(self) -> None:
        """The live scene or solver changed (API or panel): show it."""
        if not hasattr(self, "_controller_info"):
            return
        live = self.services.live
        with self._lock:
            self._scene_pick.value = live.scene_name
            self._solver_pick.value = live.solver_name
            self._controller_info.content = self._controller_markdown()

    def _activation_callback(self, name: str):
        def on_update(event) -> None:
            self.services.live.set_task(name, activation=float(event.target.value))
            self._task_info.content = self._tasks_markdown()

        return on_update

    def _tasks_markdown(self) -> str:
        rows = ["| task | weights | priority |", "|---|---|---|"]
        for t in self.services.live.describe_tasks():
            w = t["weights"]
            shown = " ".join(f"{v:.2g}" for v in w[:6]) + (" …" if len(w) > 6 else "")
            rows.append(f"| {t['name']} | {shown} | {t['priority']} |")
        return "\n".join(rows)

    def _latest_model(self):
        """Return ``(session, model)`` of the active session's active model, or None."""
        session = self.services.active_session()
        if session is None:
            return None
        model = self.services.models.active(session.id).model
        if model is None:
            self._fit_status.content = "⚠ no model yet: press Fit"
            return None
        return session, model

    def _start_optimize(self) -> None:
        latest = self._latest_model()
        if latest is None:
            return
        session, model = latest
        try:
            job = self.services.optimize.submit(
                session.id, {"model_id": model.id, "context": self.context()}
            )
        except ValueError as exc:
            self._fit_status.content = f"⚠ {exc}"
            return
        self._fit_job = job.id
        self._fit_status.content = "optimization queued"
        self._cancel.visible = True

    def _start_reproduce(self) -> None:
        latest = self._latest_model()
        if latest is None:
            return
        session, model = latest
        try:
            rep = self.services.reproduction.reproduce(
                session.id, model.id, self.context(), execute=True
            )
        except ValueError as exc:
            self._fit_status.content = f"⚠ {exc}"
            return
        self._warnings.content = "  \n".join(f"⚠ {w}" for w in rep.get("warnings", []))

    def reproduction_changed(self) -> None:
        """Draw the predicted end-effector paths and reset the priority plot."""
        rep = self.services.last_reproduction
        if rep is None:
            return
        session = self.services.active_session()
        x = np.asarray(rep["x"])
        prio = np.asarray(rep["priorities"])
        names, series = [], []
        live = self.services.live
        root = live.root_pose
        for k, (a, b) in enumerate(session.pairs):
            if a == live.root and b in self._gizmos:
                points = x[:, 6 * k : 6 * k + 3] @ root.rotation.T + root.translation
                self.server.scene.add_spline_catmull_rom(
                    f"/reproduction/{b}",
                    points,
                    color=(20, 160, 60),
                    thickness=0.006,
                )
            names.append(f"{a}~{b}")
            series.append(prio[:, 6 * k : 6 * k + 6].mean(axis=1))
        self._draw_nearest(session, rep.get("context"))
        t = np.asarray(rep["t"]) / max(rep["t"][-1], 1e-9) * rep["duration_s"]
        with self._lock:
            self._prio_full = (t, series)
            self._prio_names = names
            self._prio_start = time.monotonic()
            self.priority_samples = 0
        colors = ["#c33", "#36c", "#393", "#c93", "#939", "#399"]
        self._prio_plot.series = (
            viser.uplot.Series(label="t (s)"),
            *[
                viser.uplot.Series(label=n, stroke=colors[i % len(colors)], width=2)
                for i, n in enumerate(names)
            ],
        )
        self._prio_plot.scales = {
            "x": viser.uplot.Scale(time=False, auto=False, range=(0.0, float(t[-1]))),
            "y": viser.uplot.Scale(auto=False, range=(0.0, 1.05)),
        }
        self._refresh_priorities()

    def _draw_nearest(self, session, context: dict | None) -> None:
        """Draw the demonstrations nearest a reproduction's context beside its green paths."""
        with self._lock:
            for h in getattr(self, "_nearest_nodes", []):
                h.remove()
            self._nearest_nodes = []
            self.nearest_drawn: list[str] = []
        if session is None or context is None:
            return
        lines = []
        for near in self.services.demonstrations.nearest(session.id, context, k=NEAREST_K):
            arrays = self.services.demonstrations.load(session.id, near.demo.id)
            with self._lock:
                for frame, points in self._world_paths(arrays.poses, arrays.pairs).items():
                    self._nearest_nodes.append(
                        self.server.scene.add_spline_catmull_rom(
                            f"/reproduction/nearest/{near.demo.id}/{frame}",
                            points,
                            color=NEAREST_COLOR,
                            thickness=0.004,
                        )
                    )
                self.nearest_drawn.append(near.demo.id)
            lines.append(f"{near.demo.title} (distance {near.distance:.2f})")
        if hasattr(self, "_curation_status"):
            self._curation_status.content = (
                "reproduction (green) against its nearest demonstrations (orange): "
                + "; ".join(lines)
            )

    def _refresh_priorities(self) -> None:
        """Reveal the priority curves up to the time the robot has reached."""
        full = getattr(self, "_prio_full", None)
        if full is None:
            return
        t, series = full
        elapsed = time.monotonic() - self._prio_start
        n = int(np.searchsorted(t, elapsed, side="right"))
        n = max(1, min(n, t.size))
        if n == self.priority_samples:
            return
        self._prio_plot.data = (t[:n], *[s[:n] for s in series])
        self.priority_samples = n

    def _picked_demo(self) -> str | None:
        """Id of the demonstration picked in the Demonstrations panel, None for none."""
        return getattr(self, "_demo_options", {}).get(self._demo_pick.value)

    def _replay(self) -> None:
        session = self.services.active_session()
        did = self._picked_demo()
        if session is None or did is None:
            return
        try:
            self.services.reproduction.replay(session.id, did)
        except ValueError as exc:  # e.g. a torque-level scene is live
            self._fit_status.content = f"⚠ {exc}"

    def _ask_delete(self, event) -> None:
        """Ask the browser that pressed Delete to confirm, in a modal (the API needs none)."""
        session = self.services.active_session()
        did = self._picked_demo()
        client = getattr(event, "client", None)
        if session is None or did is None:
            return
        if client is None:
            self._delete_demo()
            return
        label = self._demo_pick.value
        with client.gui.add_modal("Delete demonstration?") as modal:
            client.gui.add_markdown(f"Move **{label}** to the trash? *Undo delete* restores it.")
            yes = client.gui.add_button(
                "Move to the trash", color="red", hint="delete it; Undo delete brings it back"
            )
            no = client.gui.add_button("Cancel", color="gray", hint="keep the demonstration")

            def confirmed(_) -> None:
                modal.close()
                if self._picked_demo() == did:
                    self._delete_demo()

            yes.on_click(confirmed)
            no.on_click(lambda _: modal.close())

    def _delete_demo(self) -> None:
        session = self.services.active_session()
        did = self._picked_demo()
        if session is None or did is None:
            return
        info = self.services.demonstrations.delete(session.id, did)  # to the trash
        self._curation_status.content = f"deleted {info.title}: Undo brings it back"

    def _undo_delete(self) -> None:
        """Restore the demonstration trashed last (a delete, or the original of a trim)."""
        session = self.services.active_session()
        if session is None:
            return
        trash = self.services.demonstrations.trash(session.id)
        if not trash:
            self._curation_status.content = "the trash is empty"
            return
        try:
            info = self.services.demonstrations.restore(session.id, trash[0].demo.id)
        except ValueError as exc:  # e.g. the schema no longer accepts its context
            self._curation_status.content = f"⚠ {exc}"
            return
        self._curation_status.content = f"restored {info.title}"

    def _world_paths(self, poses: np.ndarray, pairs) -> dict[str, np.ndarray]:
        """World positions (n, 3) of each task frame whose pair is relative to the root."""
        live = self.services.live
        root = live.root_pose
        out = {}
        for k, (a, b) in enumerate(pairs):
            if a == live.root:
                out[b] = poses[:, k, :3] @ root.rotation.T + root.translation
        return out

    def show_demo_path(self, demo_id: str, on: bool = True) -> int:
        """Draw (or hide) a demonstration's task-frame paths; returns how many are drawn.

        Each frame relative to the robot's root is drawn as a line in the demonstration's
        color under ``/demos/<id>/<frame>``.
        """
        session = self.services.active_session()
        with self._lock:
            for h in self._path_nodes.pop(demo_id, []):
                h.remove()
            if not on or session is None:
                return 0
            arrays = self.services.demonstrations.load(session.id, demo_id)
            ids = [d.id for d in self.services.demonstrations.list(session.id)]
            k = ids.index(demo_id) if demo_id in ids else 0
            color = DEMO_COLORS[k % len(DEMO_COLORS)]
            nodes = [
                self.server.scene.add_spline_catmull_rom(
                    f"/demos/{demo_id}/{frame}", points, color=color, thickness=0.004
                )
                for frame, points in self._world_paths(arrays.poses, arrays.pairs).items()
            ]
            self._path_nodes[demo_id] = nodes
            return len(nodes)

    def shown_demo_paths(self) -> list[str]:
        """Ids of the demonstrations whose paths are drawn."""
        with self._lock:
            return sorted(d for d, nodes in self._path_nodes.items() if nodes)

    def _path_toggle(self, demo_id: str):
        def on_update(event) -> None:
            self.show_demo_path(demo_id, bool(event.target.value))

        return on_update

    def _refresh_path_boxes(self, demos, names) -> None:
        """One checkbox per demonstration in the 3D paths folder (rebuilt when the list changes)."""
        if not hasattr(self, "_paths_folder"):
            return
        ids = [d.id for d in demos]
        with self._lock:
            if list(self._path_boxes) == ids:
                return
            for did in list(self._path_nodes):
                if did not in ids:
                    self.show_demo_path(did, False)
            for box in self._path_boxes.values():
                box.remove()
            self._path_boxes = {}
            with self._paths_folder:
                for k, d in enumerate(demos, 1):
                    ctx = ", ".join(str(d.context[n]) for n in names)
                    box = self.server.gui.add_checkbox(
                        f"{k}. {d.title}",
                        initial_value=d.id in self._path_nodes,
                        hint=f"draw the hand paths of this demonstration ({ctx}) in the scene",
                    )
                    box.on_update(self._path_toggle(d.id))
                    self._path_boxes[d.id] = box

    def _refresh_demos(self) -> None:
        session = self.services.active_session()
        if session is None or not hasattr(self, "_demo_list"):
            return
        demos = self.services.demonstrations.list(session.id)
        names = session.schema.names
        head = "| label | " + " | ".join(names) + " | s |\n|---|" + "---|" * (len(names) + 1)
        rows = []
        for d in demos:
            vals = [
                f"{d.context[n]:.3g}" if isinstance(d.context[n], float) else d.context[n]
                for n in names
            ]
            rows.append(f"| {d.title} | " + " | ".join(vals) + f" | {d.duration:.1f} |")
        self._demo_list.content = (
            f"{len(demos)} demonstrations\n\n" + head + ("\n" + "\n".join(rows) if rows else "")
        )
        options = {}
        for k, d in enumerate(demos, 1):
            ctx = ", ".join(str(d.context[n]) for n in names)
            options[f"{k}. {d.title} ({ctx})"] = d.id
        self._demo_options = options
        self._demo_pick.options = ["-", *options]
        self._refresh_path_boxes(demos, names)
        self._refresh_models()

    @staticmethod
    def _title_text(session) -> str:
        return f"**{session.name}** · {session.robot}" if session else "no session"

    # -- notifications from the studio -------------------------------------------------
    def session_renamed(self) -> None:
        """The active session was renamed: update the panel's title."""
        with self._lock:
            self._title.content = self._title_text(self.services.active_session())

    def session_changed(self) -> None:
        """The active session changed: rebuild robot (if needed) and panels."""
        if self.services.live.generation != self._generation:
            self._build_robot()
        self._build_gui()

    def data_changed(self) -> None:
        """Stored data changed: refresh the lists."""
        self._refresh_demos()
        self._refresh_status()
        self._refresh_fit()
