"""Reproduction: predict constraints and priorities for a context, play them or a demo."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import sessions
from sessions import InvalidInput

from ..learn import reproduce
from .base import Service


class ReproductionService(Service):
    """Reproduce a fitted model for a context and play it (or a demonstration) live."""

    def latest_model(self, session_id: str) -> sessions.ModelInfo | None:
        """The session's newest model, None when none is fitted."""
        models = self.studio.store.list_models(session_id)
        return models[-1] if models else None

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
            The prediction (see :func:`server.learn.reproduce`), plus ``id`` when stored
            and ``executed``.

        Raises:
            InvalidInput: field ``execute`` when the live robot or scene cannot play it;
                ``context.<name>`` for a bad context.
        """
        st = self.studio
        session = st.store.get_session(session_id)
        live = session.robot == st.robot_name
        if execute and not live:
            raise InvalidInput(
                "execute",
                f"the live robot is {st.robot_name!r}, the session's is "
                f"{session.robot!r}; activate the session first",
            )
        if execute and st.loop.torque_mode:
            raise InvalidInput(
                "execute",
                f"reproductions run on velocity-level scenes (velocity, velocity_qp); "
                f"the live scene is {st.loop.scene_name!r}",
            )
        x0 = None
        if from_robot and live:
            from learning.recorder import RelativeKinematics

            _, q, v = st.loop.state()
            x0 = RelativeKinematics(st.loop.robot, session.task_frames).compute(q, v).poses
        result = reproduce(st.store, st.models, session_id, model_id, context, x0=x0)
        if store:
            result["id"] = st.store.add_reproduction(session_id, model_id, context, result).id
        result["executed"] = False
        if execute:
            self.execute(session, result)
            result["executed"] = True
        st.last_reproduction = {"session_id": session_id, **result}
        scene = self._scene()
        if scene is not None:
            scene.reproduction_changed()
        return result

    def execute(self, session: sessions.SessionInfo, result: dict) -> None:
        """Play a reproduction's constraints and priorities on the live loop."""
        loop = self.studio.loop
        x = np.asarray(result["x"])
        prio = np.asarray(result["priorities"])
        times = np.asarray(result["t"]) / max(result["t"][-1], 1e-9) * result["duration_s"]
        targets, weights = {}, {}
        for k, (a, b) in enumerate(session.pairs):
            name = f"{a}~{b}"
            if name not in loop.tasks:
                continue
            block = x[:, 6 * k : 6 * k + 6]
            targets[name] = [pin.SE3(pin.exp3(row[3:]), row[:3]) for row in block]
            weights[name] = prio[:, 6 * k : 6 * k + 6]
        if not targets:
            raise InvalidInput("execute", "none of the session's frame pairs is a live task")
        loop.play(times, targets, weights)

    def replay(self, session_id: str, demo_id: str) -> bool:
        """Play a stored demonstration's relative poses on the live robot.

        Returns:
            Whether any of its frame pairs is a live task rooted at the loop's root (and
            so was played).

        Raises:
            InvalidInput: field ``execute`` when a torque-level scene is live.
        """
        st = self.studio
        session = st.store.get_session(session_id)
        arrays = st.store.load_demonstration(session_id, demo_id)
        loop = st.loop
        targets = {}
        for k, (a, b) in enumerate(session.pairs):
            name = f"{a}~{b}"
            if a == loop.root and name in loop.tasks:
                targets[name] = [pin.SE3(pin.exp3(r[3:]), r[:3]) for r in arrays.poses[:, k]]
        if not targets:
            return False
        loop.play(arrays.t, targets)
        return True
