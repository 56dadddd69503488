"""The assistant panel of the viser scene: where to teach next, which context, which model.

Hooked into the teaching scene with one call, :func:`attach_assistant`. The panel
shows, for the session's active model (the one Reproduce uses),

- a heat map of the model's uncertainty over one real context variable (columns)
  for every combination of categories (rows), or over two real variables for a
  chosen combination;
- the ranked suggested contexts, each with a *Record this* button that fills the
  Record form;
- the comparison of the session's models and the recommended one;
- while a demonstration is recorded, the context identified from the motion so
  far; it pre-fills the Record form (and *Use identified context* relabels the
  running recording).

It uses the studio's ``assistant`` service only; a background thread polls it
(the panel never blocks the scene's redraw thread).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from sessions import InvalidInput, NotFound

#: refresh period of the panel (s)
PERIOD = 0.5
#: pixels per heat-map cell
CELL = 24
#: suggestions listed
N_SUGGESTIONS = 5
#: what the panel says with no session shown, and between recordings
NO_SESSION = "no session: pick or create one on the page"
NOT_RECORDING = "identification: not recording"
NO_DEMONSTRATIONS = "identification: needs a stored demonstration in this session first"


def _colormap(values: np.ndarray) -> np.ndarray:
    """Return RGB uint8 of ``values`` normalized to [0, 1] (matplotlib's viridis)."""
    from matplotlib import colormaps

    v = np.asarray(values, dtype=float)
    lo, hi = float(np.nanmin(v)), float(np.nanmax(v))
    z = (v - lo) / (hi - lo) if hi > lo else np.zeros_like(v)
    return (colormaps["viridis"](z)[..., :3] * 255).astype(np.uint8)


def heat_image(grid: np.ndarray) -> np.ndarray:
    """Return the heat map of a 2-D grid as an RGB image, ``CELL`` pixels per cell."""
    rgb = _colormap(grid)
    return np.repeat(np.repeat(rgb, CELL, axis=0), CELL, axis=1)


def _describe(ctx: dict[str, Any]) -> str:
    return ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in ctx.items())


class AssistantPanel:
    """The assistant's folder in the scene's GUI.

    Args:
        scene: the :class:`web.scene.TeachingScene` (its server, services and form).
    """

    def __init__(self, scene):
        self.scene = scene
        self.server = scene.server
        self.services = scene.services
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._handles: list = []
        self._suggestion_buttons: list = []
        self._state: tuple | None = None
        self.suggestions: list = []
        self.identification = None
        #: identifications computed while recording (they follow the motion)
        self.n_identified = 0
        self.heat: np.ndarray | None = None
        self._build()

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> None:
        """Start refreshing the panel."""
        self._thread = threading.Thread(target=self._run, name="assistant-panel", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop refreshing."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)

    def _run(self) -> None:
        while not self._stop.wait(PERIOD):
            try:
                self.refresh()
            except Exception as exc:  # noqa: BLE001 - a failed refresh must not end the panel
                self._status.content = f"⚠ {exc}"

    # -- GUI -------------------------------------------------------------------------------
    def _build(self) -> None:
        gui = self.server.gui
        with self._lock:
            self._folder = gui.add_folder("Assistant")
            with self._folder:
                self._status = gui.add_markdown("fit a model to see where to teach next")
                self._heat = gui.add_image(np.zeros((CELL, CELL, 3), np.uint8), label="uncertainty")
                self._heat_caption = gui.add_markdown("")
                self._category = gui.add_dropdown(
                    "map category",
                    ["-"],
                    visible=False,
                    hint="the categories whose uncertainty map is shown",
                )
                self._category.on_update(lambda _: self._draw_heat())
                self._suggest_folder = gui.add_folder("Where to teach next")
                self._ident = gui.add_markdown(NOT_RECORDING)
                self._use = gui.add_button(
                    "Use identified context",
                    visible=False,
                    hint="fill the Record form with the context identified from the motion",
                )
                self._use.on_click(lambda _: self._use_identified())
                self._compare = gui.add_markdown("")
            self._umap = None

    def _fill_form(self, ctx: dict[str, Any]) -> None:
        """Set the Record form's inputs to ``ctx``."""
        self.scene.fill_context(ctx)

    def _record_this(self, index: int) -> None:
        if index < len(self.suggestions):
            self._fill_form(self.suggestions[index].context)

    def _use_identified(self) -> None:
        ident = self.identification
        rec = self.services.recording
        if ident is None or not rec.status().recording:
            return
        try:
            rec.set_context(self._form_context(ident.context))
        except ValueError as exc:
            self._status.content = f"⚠ {exc}"

    def _form_context(self, ctx: dict[str, Any]) -> dict[str, Any]:
        self._fill_form(ctx)
        return self.scene.context()

    # -- refresh ---------------------------------------------------------------------------
    def refresh(self) -> None:
        """Update the map and suggestions after a fit, and the identification while recording."""
        session = self.services.active_session()
        if session is None:  # none shown (or the shown one was deleted): nothing of it stays
            if self._state != NO_SESSION:
                self._state = NO_SESSION
                self._clear(NO_SESSION)
            return
        model = self.services.models.active(session.id).model
        n_models = len(self.services.studio.store.list_models(session.id))
        state = (session.id, model.id if model else None, n_models)
        if state != self._state:
            self._state = state
            self._refresh_model(session, model)
        self._refresh_identification(session)

    def _clear(self, status: str) -> None:
        """Empty the panel: map, suggestions, comparison, identification; show ``status``."""
        with self._lock:
            for b in self._suggestion_buttons:
                b.remove()
            self._suggestion_buttons = []
            self.suggestions = []
            self._umap = None
            self.heat = None
            self._heat.image = np.zeros((CELL, CELL, 3), np.uint8)
            self._heat_caption.content = ""
            self._category.visible = False
            self._compare.content = ""
            self._ident.content = NOT_RECORDING
            self._use.visible = False
            self.identification = None
            self._status.content = status

    def _refresh_model(self, session, model) -> None:
        if model is None:  # another session's map and suggestions must not stay
            self._clear("fit a model to see where to teach next")
            return
        assistant = self.services.assistant
        comparison, cards = assistant.comparison(session.id)
        self._compare.content = self._comparison_markdown(comparison, cards)
        for b in self._suggestion_buttons:
            b.remove()
        self._suggestion_buttons = []
        umap, demonstrated = assistant.uncertainty(session.id, model.id)
        self._umap = umap
        self.suggestions = umap.suggestions(N_SUGGESTIONS, exclude=demonstrated)
        gui = self.server.gui
        with self._lock, self._suggest_folder:
            for i, s in enumerate(self.suggestions):
                b = gui.add_button(
                    f"Record this: {_describe(s.context)} (±{100 * s.variance**0.5:.1f} cm)",
                    hint="fill the Record form with this context, where the model is least sure",
                )
                b.on_click(lambda _, i=i: self._record_this(i))
                self._suggestion_buttons.append(b)
        reals = list(umap.real_axes)
        combos = [_describe(c) or "all" for c in umap.categories]
        self._category.visible = len(reals) >= 2
        if len(reals) >= 2:
            self._category.options = combos
            self._category.value = combos[0]
        self._status.content = (
            f"model {model.id}: {umap.criterion} uncertainty over {len(umap.variance.flat)} "
            f"contexts"
        )
        self._draw_heat()

    def _draw_heat(self) -> None:
        umap = self._umap
        if umap is None:
            return
        reals = list(umap.real_axes)
        if len(reals) >= 2:
            combos = [_describe(c) or "all" for c in umap.categories]
            k = combos.index(self._category.value) if self._category.value in combos else 0
            grid, names = umap.slice_2d(k)
            caption = f"rows: {names[0]}, columns: {names[1]}"
        else:
            grid = umap.variance.reshape(len(umap.categories), -1)
            names = reals
            rows = " · ".join(
                f"{i + 1}: {_describe(c) or 'all'}" for i, c in enumerate(umap.categories)
            )
            caption = f"rows {rows}" + (
                f"; columns: {names[0]} {umap.real_axes[names[0]][0]:.3g}…"
                f"{umap.real_axes[names[0]][-1]:.3g}"
                if names
                else ""
            )
        self.heat = np.sqrt(np.maximum(grid, 0.0)) * 100  # cm
        self._heat.image = heat_image(self.heat)
        self._heat_caption.content = (
            f"{caption}; σ {self.heat.min():.2f}–{self.heat.max():.2f} cm (bright: uncertain)"
        )

    def _comparison_markdown(self, comparison, cards) -> str:
        if not cards:
            return ""
        lines = ["**models** (held-out error, leave one context out)"]
        for mid in comparison.ranking:
            card = cards[mid]
            star = " ★ recommended" if mid == comparison.recommended else ""
            flag = f" ⚠ {card.flags[0]}" if card.flags else ""
            lines.append(
                f"- {mid} {card.kind}: {100 * card.score:.2f} cm{star}{flag}"
                if card.score is not None
                else f"- {mid} {card.kind}: {card.note}"
            )
        for mid, card in cards.items():
            if card is None:
                lines.append(f"- {mid}: no model card (fitted before cards)")
        return "  \n".join(lines)

    def _refresh_identification(self, session) -> None:
        rec = self.services.recording.status()
        if not rec.recording or rec.session_id != session.id:
            if self.identification is not None or self._ident.content != NOT_RECORDING:
                self._ident.content = NOT_RECORDING
                self._use.visible = False
                self.identification = None
            return
        try:
            _, ident = self.services.assistant.identify_live()
        except InvalidInput as exc:
            if exc.field != "session":
                raise
            # the first demonstration of a session: nothing to identify against, no error
            self._ident.content = NO_DEMONSTRATIONS
            return
        except NotFound:  # the recording stopped meanwhile
            return
        if ident is None:
            self._ident.content = "identification: waiting for motion"
            return
        self.identification = ident
        self.n_identified += 1
        parts = []
        for name, probs in ident.categorical.items():
            best = max(probs, key=probs.get)
            parts.append(f"{name} {best} ({100 * probs[best]:.0f} %)")
        for name, est in ident.real.items():
            parts.append(f"{name} {est.mean:.3g} ± {est.std:.2g}")
        novel = " · ⚠ fits no demonstrated context" if ident.novel else ""
        self._ident.content = (
            f"identified ({100 * ident.phase:.0f} % of the motion): " + ", ".join(parts) + novel
        )
        self._use.visible = True
        self._fill_form(ident.context)


def attach_assistant(scene) -> AssistantPanel:
    """Add the assistant panel to a started teaching scene and start refreshing it."""
    panel = AssistantPanel(scene)
    panel.start()
    scene.assistant = panel
    return panel
