"""The teacher's assistant: where to teach next, which context this is, which model to trust.

Shared by the ``assistant`` API router and the page's assistant panel. The
learning parts live in :mod:`learning.active`, :mod:`learning.identification` and
:mod:`learning.evaluation`; this service loads what they need from the session
store and caches it (keyed by the demonstrations' ids and contexts, so a new,
deleted or relabelled demonstration rebuilds it).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from learning.active import CRITERIA, UncertaintyMap, uncertainty_map
from learning.evaluation import Comparison, ModelCard, compare
from learning.identification import ContextIdentifier, Identification
from learning.preprocessing import TrajectorySet, prepare
from sessions import DemoArrays, InvalidInput, NotFound

from ..learn import to_demonstration
from .base import Service

#: samples per demonstration of the assistant's data (the means of each context only)
SAMPLES = 50


class _LatestPerSession:
    """One value per session, kept while the session's demonstrations stay the same.

    Keys are ``(session id, ...)``; storing a new key of a session drops its old one.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._values: dict[tuple, Any] = {}

    def get(self, key: tuple, compute: Callable[[], Any]) -> Any:
        """Return the value of ``key``, computing (outside the lock) and keeping it if new."""
        with self._lock:
            if key in self._values:
                return self._values[key]
        value = compute()
        with self._lock:
            self._values = {k: v for k, v in self._values.items() if k[0] != key[0]}
            self._values[key] = value
        return value


class AssistantService(Service):
    """Model cards and comparison, suggestions, and context identification of a session."""

    def __init__(self, studio):
        super().__init__(studio)
        self._data = _LatestPerSession()  # TrajectorySet per demonstration set
        self._identifiers = _LatestPerSession()  # ContextIdentifier per demonstration set

    # -- data ----------------------------------------------------------------------
    def _demos(self, session_id: str, ids: Sequence[str] | None = None):
        store = self.studio.store
        session = store.get_session(session_id)
        infos = store.list_demonstrations(session_id)
        if ids is not None:
            wanted = set(ids)
            infos = [d for d in infos if d.id in wanted]
        return session, infos

    def _key(self, session_id: str, infos) -> tuple:
        return (session_id, tuple((d.id, repr(sorted(d.context.items()))) for d in infos))

    def training_set(self, session_id: str, ids: Sequence[str] | None = None) -> TrajectorySet:
        """Return the preprocessed demonstrations ``ids`` (all by default) of a session.

        Raises:
            InvalidInput: none of them exists any more.
        """
        session, infos = self._demos(session_id, ids)
        if not infos:
            raise InvalidInput("demonstrations", "none of the demonstrations exists any more")
        store = self.studio.store

        def compute() -> TrajectorySet:
            demos = [
                to_demonstration(
                    store.load_demonstration(session_id, d.id),
                    session.task_frames,
                    d.context,
                    d.label,
                )
                for d in infos
            ]
            return prepare(demos, session.schema, SAMPLES)

        return self._data.get(self._key(session_id, infos), compute)

    # -- which model to trust -------------------------------------------------------
    def card(self, session_id: str, model_id: str) -> ModelCard | None:
        """Return a model's card (computed by its fit job); None for a model without one."""
        info = self.studio.store.get_model(session_id, model_id)
        raw = info.metrics.get("card")
        return ModelCard.from_dict(raw) if raw else None

    def comparison(self, session_id: str) -> tuple[Comparison, dict[str, ModelCard | None]]:
        """Compare the session's models that have a card; recommend one."""
        store = self.studio.store
        store.get_session(session_id)
        cards = {m.id: self.card(session_id, m.id) for m in store.list_models(session_id)}
        return compare({k: c for k, c in cards.items() if c is not None}), cards

    # -- where to teach next ----------------------------------------------------------
    def uncertainty(
        self, session_id: str, model_id: str, criterion: str = "coverage", n_grid: int = 11
    ) -> tuple[UncertaintyMap, list[dict]]:
        """Return the model's uncertainty map and the demonstrated contexts.

        Raises:
            InvalidInput: unknown criterion (field ``criterion``) or grid size (``n_grid``).
        """
        if criterion not in CRITERIA:
            raise InvalidInput("criterion", f"must be one of {CRITERIA}")
        if not 2 <= n_grid <= 51:
            raise InvalidInput("n_grid", "must be an integer in [2, 51]")
        store = self.studio.store
        session = store.get_session(session_id)
        info = store.get_model(session_id, model_id)
        model = self.studio.models.get(session_id, model_id)
        data = self.training_set(session_id, info.demonstrations or None)
        schema = session.schema
        try:
            umap = uncertainty_map(model, schema, criterion, data=data, n_grid=n_grid)
        except ValueError as exc:
            raise InvalidInput("criterion", str(exc)) from None
        return umap, list(data.contexts)

    # -- which context this is --------------------------------------------------------
    def identifier(self, session_id: str) -> ContextIdentifier:
        """Return the context identifier fitted on all demonstrations of a session.

        Raises:
            InvalidInput: the session has no demonstration.
        """
        session, infos = self._demos(session_id)
        if not infos:
            raise InvalidInput("session", "identification needs demonstrations in the session")
        return self._identifiers.get(
            self._key(session_id, infos),
            lambda: ContextIdentifier().fit(self.training_set(session_id), session.schema),
        )

    def identify_arrays(
        self, session_id: str, arrays: DemoArrays, fraction: float = 1.0
    ) -> Identification:
        """Identify the context of a demonstration's arrays from their first ``fraction``.

        Raises:
            InvalidInput: frame pairs other than the session's, or a bad fraction.
        """
        session = self.studio.store.get_session(session_id)
        if tuple(map(tuple, arrays.pairs)) != tuple(session.pairs):
            raise InvalidInput("arrays.pairs", f"the session's pairs are {list(session.pairs)}")
        ident = self.identifier(session_id)
        demo = to_demonstration(arrays, session.task_frames, {}, "")
        try:
            return ident.identify_demonstration(demo, fraction)
        except ValueError as exc:
            raise InvalidInput("fraction", str(exc)) from None

    def identify_demonstration(
        self, session_id: str, demo_id: str, fraction: float = 1.0
    ) -> Identification:
        """Identify a stored demonstration from its first ``fraction``."""
        self.studio.store.get_demonstration(session_id, demo_id)
        arrays = self.studio.store.load_demonstration(session_id, demo_id)
        return self.identify_arrays(session_id, arrays, fraction)

    def identify_live(self) -> tuple[str, Identification | None]:
        """Identify the running recording's motion so far.

        Returns:
            ``(session id, identification)``; None while the recording has too few
            moving samples.

        Raises:
            NotFound: no recording runs.
        """
        rec = self.studio.recording
        if rec is None:
            raise NotFound("no recording runs")
        t, q, v = rec.samples()
        sid = rec.session.id
        if len(t) < 5:
            return sid, None
        n_pairs = len(rec.kinematics.pairs)
        poses = np.empty((len(t), 6 * n_pairs))
        for k in range(len(t)):
            poses[k] = rec.kinematics.compute(q[k], v[k]).poses
        arrays = DemoArrays(
            t=t - t[0],
            q=q,
            qd=v,
            pairs=tuple(rec.kinematics.pairs),
            poses=poses.reshape(len(t), n_pairs, 6),
            twists=np.zeros((len(t), n_pairs, 6)),
        )
        try:
            return sid, self.identify_arrays(sid, arrays, 1.0)
        except InvalidInput as exc:
            if exc.field == "fraction":  # still standing: nothing to compare yet
                return sid, None
            raise
