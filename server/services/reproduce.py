"""Reproduction: predict constraints and priorities for a context, play them or a demo."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import sessions
from sessions import InvalidInput

from ..learn import reproduce
from .base import Service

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


#: the part of a variable's range within which a value beyond the demonstrated ones is
#: taken for the forms' rounding (half their step of about 1/100 of the range)
ROUNDING_SLACK = 0.005


def extrapolation_warnings(schema, context: dict, demonstrated: list[dict]) -> list[str]:
    """Warnings for a context outside what the demonstrations covered.

    Args:
        schema: the session's context schema (``sessions.ContextSchema``).
        context: a validated context.
        demonstrated: the contexts of the demonstrations the model learned from.

    Returns:
        One line per real variable outside the demonstrated range and per category
        never demonstrated (empty when the context is covered).
    """
    out = []
    for var in schema.variables:
        value = context[var.name]
        seen = [d[var.name] for d in demonstrated if var.name in d]
        if not seen:
            out.append(f"{var.name}: never demonstrated")
        elif var.kind == "real":
            lo, hi = min(seen), max(seen)
            # the scene's and page's forms round to about 1/100 of the range: a
            # demonstrated 0.5236 rad comes back as 0.524, which is rounding, not extrapolation
            slack = ROUNDING_SLACK * (var.high - var.low)
            if not lo - slack <= float(value) <= hi + slack:
                unit = f" {var.unit}" if var.unit else ""
                out.append(
                    f"{var.name}: {value:g}{unit} is outside the demonstrated range "
                    f"[{lo:g}, {hi:g}]{unit}: the model extrapolates"
                )
        elif value not in seen:
            shown = ", ".join(sorted(set(map(str, seen))))
            out.append(
                f"{var.name}: {value!r} was never demonstrated (demonstrated: {shown}); "
                "the model has no data for it"
            )
    return out


class ReproductionService(Service):
    """Reproduce a fitted model for a context and play it (or a demonstration) live."""

    def models(self, session_id: str) -> list[sessions.ModelInfo]:
        """The session's models, oldest first."""
        return self.studio.store.list_models(session_id)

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
            InvalidInput: field ``execute`` when the live robot or scene cannot play it (a
                fixed base on a torque-level scene);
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
        if execute and st.loop.torque_mode and not st.loop.robot.floating_base:
            raise InvalidInput(
                "execute",
                f"reproductions on a fixed base run on velocity-level scenes (velocity, "
                f"velocity_qp); the live scene is {st.loop.scene_name!r}",
            )
        x_live = None
        if live and (from_robot or execute):
            from learning.recorder import RelativeKinematics

            _, q, v = st.loop.state()
            x_live = RelativeKinematics(st.loop.robot, session.task_frames).compute(q, v).poses
        # Algorithm 1 runs from the live robot only when it stands where the demonstrations
        # start: elsewhere the autonomous system is outside its data, every frame pair drifts
        # on its own and the pairs' targets contradict each other. Then the reproduction
        # starts at the predicted start and the execution first moves the robot there.
        result = reproduce(st.store, st.models, session_id, model_id, context)
        start = "predicted"
        if from_robot and x_live is not None and near_start(x_live, np.asarray(result["x"][0])):
            result = reproduce(st.store, st.models, session_id, model_id, context, x0=x_live)
            start = "robot"
        if store:
            result["id"] = st.store.add_reproduction(session_id, model_id, context, result).id
        result["warnings"] = self.warnings(session, model_id, context)
        result["executed"] = False
        result["start"] = start
        result["approach_s"] = 0.0
        if execute:
            result["approach_s"] = self.execute(session, result, x_live)
            result["executed"] = True
        st.last_reproduction = {"session_id": session_id, **result}
        scene = self._scene()
        if scene is not None:
            scene.reproduction_changed()
        return result

    def warnings(self, session: sessions.SessionInfo, model_id: str, context: dict) -> list[str]:
        """Extrapolation warnings of a context for a model (see :func:`extrapolation_warnings`)."""
        store = self.studio.store
        context = session.schema.validate(context)
        used = set(store.get_model(session.id, model_id).demonstrations)
        demos = [d for d in store.list_demonstrations(session.id) if not used or d.id in used]
        return extrapolation_warnings(session.schema, context, [d.context for d in demos])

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
            if name not in self.studio.loop.tasks:
                continue
            block = np.vstack([approach_x[:, 6 * k : 6 * k + 6], x[:, 6 * k : 6 * k + 6]])
            w = np.vstack([np.ones((len(approach_t), 6)), prio[:, 6 * k : 6 * k + 6]])
            targets[name] = [pin.SE3(pin.exp3(row[3:]), row[:3]) for row in block]
            weights[name] = w
        if not targets:
            raise InvalidInput("execute", "none of the session's frame pairs is a live task")
        if len(approach_t):
            times = np.r_[approach_t, approach_t[-1] + times - times[0] + APPROACH_GAP]
        self.studio.loop.play(times, targets, weights)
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
        for d in self.studio.store.list_demonstrations(session.id):
            arrays = self.studio.store.load_demonstration(session.id, d.id)
            dp, dr = _pair_distances(arrays.poses[0].reshape(-1), x_start)
            if dp + 0.1 * dr < best:
                best, q_start = dp + 0.1 * dr, arrays.q[0]
        _, q, v = self.studio.loop.state()
        if q_start is None:
            q_start = q
        kin = RelativeKinematics(self.studio.loop.robot, session.task_frames)
        model = self.studio.loop.robot.model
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

    def replay(self, session_id: str, demo_id: str) -> bool:
        """Play a stored demonstration's relative poses on the live robot.

        Returns:
            Whether any of its frame pairs is a live task rooted at the loop's root (and
            so was played).

        Raises:
            InvalidInput: field ``execute`` when a fixed base's torque-level scene is live.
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
