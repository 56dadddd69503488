"""*Optimize priorities*: queue CMA-ES jobs (5.2), read their runs, apply a run live."""

from __future__ import annotations

import numpy as np

import sessions
from sessions import Conflict, InvalidInput, NotFound

from .base import Service

#: which profile of a run :meth:`OptimizeService.apply` plays
PROFILES = ("optimized", "initial")


class OptimizeService(Service):
    """Queue optimization jobs, read finished runs and play their priorities live."""

    def submit(self, session_id: str, params: dict) -> sessions.JobInfo:
        """Queue an optimize job; ``serve --ray-address`` sends its rollouts to Ray.

        Args:
            session_id: the session.
            params: ``model_id``, ``context``, ``cost``, ``popsize``, ``generations``,
                ``n_basis``, ``steps`` (see :class:`server.schemas.OptimizeIn`).

        Raises:
            InvalidInput: a parameter the optimize kind's check rejects.
        """
        return self.studio.services.jobs.submit("optimize", dict(params), session_id)

    def compare(self, session_id: str, run_id: str) -> sessions.JobInfo:
        """Queue a *compare* job: the side-by-side metrics of a run stored without them.

        Raises:
            NotFound: unknown run. Conflict: not a priority run, metrics stored already,
                or a configuration that no longer fits (see :func:`server.optimize.check_compare`).
        """
        self.view(session_id, run_id)  # the same 404 and 409 as the run's view
        return self.studio.services.jobs.submit("compare", {"run_id": run_id}, session_id)

    def runs(self, session_id: str) -> list[sessions.OptimizationRunInfo]:
        """A session's finished optimization runs."""
        return self.studio.store.list_optimization_runs(session_id)

    def run(self, session_id: str, run_id: str) -> sessions.OptimizationRunInfo:
        """One finished run of a session.

        Raises:
            NotFound: no such run in the session.
        """
        found = self.studio.store.list_optimization_runs(session_id, run_id)
        if not found:
            raise NotFound(f"no optimization run {run_id!r}")
        return found[0]

    def view(self, session_id: str, run_id: str) -> dict:
        """A run as the results view shows it: profiles, costs, history, side-by-side.

        Returns:
            The fields of :class:`server.schemas.OptimizationOut`.

        Raises:
            NotFound: unknown run. Conflict: a stored run without priority profiles.
        """
        run = self.run(session_id, run_id)
        r = run.result
        try:
            return {
                "id": run.id,
                "session_id": run.session_id,
                "model_id": run.model_id,
                "created": run.created,
                "config": run.config,
                "cost": run.config.get("cost", "f1"),
                "seed_cost": r["seed_cost"],
                "best_cost": r["best_cost"],
                "seed_kept": r.get("seed_kept", False),
                "rollouts": r["rollouts"],
                "history": r["history"],
                "tasks": r["tasks"],
                "keep": r.get("keep"),
                "goal": r.get("goal"),
                "duration_s": r.get("duration_s"),
                "phase": r["phase"],
                "initial": r["seed_priorities"],
                "optimized": r["priorities"],
                "comparison": r.get("comparison"),
            }
        except (KeyError, TypeError, AttributeError):
            raise Conflict(f"optimization run {run_id}: not a priority optimization") from None

    def apply(self, session_id: str, run_id: str, profile: str = "optimized") -> dict:
        """Play a run's reproduction on the live robot, weighted by its priority profile.

        The live controller follows the same references as the run's rollouts (the
        model's reproduction for the run's context) with every frame pair's task
        weights set to that pair's priority function over time (5.10): the optimized
        one, or the initial one the optimizer started from. When the robot stands away
        from the reproduction's start, it first moves there
        (:meth:`~server.services.reproduce.ReproductionService.execute`).

        Args:
            session_id: the run's session (its robot must be live).
            run_id: the run.
            profile: ``"optimized"`` or ``"initial"``.

        Returns:
            ``tasks``, ``times`` (s from the start of the played trajectory, one per
            profile sample), ``weights`` (tasks × samples, the weight of all six
            variables), ``approach_s``, ``duration_s`` and ``started_at`` (the loop's
            simulation time once the trajectory was handed over, s).

        Raises:
            NotFound: unknown run. InvalidInput: field ``profile``; field ``execute``
                when the live robot or scene cannot play it. Conflict: a stored run
                without priority profiles or a valid configuration.
        """
        from learning.recorder import RelativeKinematics

        from ..optimize import optimization_reference

        if profile not in PROFILES:
            raise InvalidInput("profile", f"must be one of {PROFILES}")
        st = self.studio
        session = st.store.get_session(session_id)
        run = self.run(session_id, run_id)
        shown = self.view(session_id, run_id)
        if session.robot != st.robot_name:
            raise InvalidInput(
                "execute",
                f"the live robot is {st.robot_name!r}, the session's is "
                f"{session.robot!r}; activate the session first",
            )
        if st.loop.torque_mode and not st.loop.robot.floating_base:
            raise InvalidInput(
                "execute",
                f"priorities on a fixed base run on velocity-level scenes (velocity, "
                f"velocity_qp); the live scene is {st.loop.scene_name!r}",
            )
        model_id = run.model_id or run.config.get("model_id")
        model = st.models.get(session_id, model_id)
        tasks = list(shown["tasks"])
        try:
            profiles = np.asarray(shown[profile], dtype=float)
            steps = int(run.config["steps"])
            context = session.schema.validate(run.config["context"])
        except (KeyError, TypeError, ValueError):
            raise Conflict(f"optimization run {run_id}: no valid configuration") from None
        phase, x, _ = optimization_reference(model, context, steps)
        if profiles.shape != (len(tasks), steps):
            raise Conflict(f"optimization run {run_id}: profiles of shape {profiles.shape}")
        by_pair = {name: profiles[j] for j, name in enumerate(tasks)}
        prio = np.zeros_like(x)
        for k, (a, b) in enumerate(session.pairs):
            w = by_pair.get(f"{a}~{b}")
            prio[:, 6 * k : 6 * k + 6] = 1.0 if w is None else w[:, None]
        duration = float(
            shown["duration_s"]
            or st.store.get_model(session_id, model_id).metrics.get("mean_duration_s", 5.0)
        )
        _, q, v = st.loop.state()
        x_live = RelativeKinematics(st.loop.robot, session.task_frames).compute(q, v).poses
        played = {
            "t": phase.tolist(),
            "x": x.tolist(),
            "priorities": prio.tolist(),
            "duration_s": duration,
            "names": list(getattr(model, "names_", [])),
            "goal": x[-1].tolist(),
            "context": context,  # the scene draws the demonstrations nearest it
            "warnings": [],
        }
        approach = st.services.reproduction.execute(session, played, x_live)
        started_at = float(st.loop.state()[0])
        st.last_reproduction = {"session_id": session_id, **played}
        scene = self._scene()
        if scene is not None:
            scene.reproduction_changed()
        return {
            "run_id": run.id,
            "profile": profile,
            "tasks": tasks,
            "times": (approach + phase * duration).tolist(),
            "weights": profiles.tolist(),
            "approach_s": approach,
            "duration_s": duration,
            "started_at": started_at,
        }
