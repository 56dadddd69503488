"""Example sessions shipped with the package.

Besides *Rotate Object* below, every arm added by a spec file gets examples of the
arm families (:mod:`learning.demonstrator.arm`) in ``sessions/examples/arms/``
(``ur5_place_object.wbcs``, …): not seeded into a fresh store, but into a store
without a session of that arm when the studio is opened on it (``serve --robot ur5``).

*Rotate Object* (thesis 4.6.1, table 4.2) on ``dual_panda``: demonstrations by
the scripted demonstrator of :mod:`learning.demonstrator` (both hands carry a box
of width 0.25–0.55 m and turn it by 90°, clockwise or anticlockwise, performed
through the WBC in simulation). The archive in ``sessions/examples/`` holds the
demonstrations and a GMR model fitted on them with the studio's default
hyper-parameters (:func:`server.learn.default_hyperparameters`). When the studio
seeds an empty store it checks that the shipped model reproduces with the
installed learning code and refits it otherwise (:func:`ensure_example_model`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sessions import SessionStore

if TYPE_CHECKING:
    from learning.demonstrator.examples import ExampleSession

EXAMPLE_SAMPLES = 100
#: demonstrations per context and sample stride (the recordings run at 250 Hz)
EXAMPLE_PER_CONTEXT, EXAMPLE_STRIDE = 2, 4
#: demonstrations per context of the arm examples (one frame pair, quick to perform)
ARM_EXAMPLE_PER_CONTEXT = 4


def _example_data(store: SessionStore, session_id: str):
    """Return the session's demonstrations preprocessed as the example model sees them."""
    from learning.preprocessing import prepare

    from .learn import to_demonstration

    session = store.get_session(session_id)
    infos = store.list_demonstrations(session_id)
    demos = [
        to_demonstration(
            store.load_demonstration(session_id, d.id), session.task_frames, d.context, d.label
        )
        for d in infos
    ]
    return prepare(demos, session.schema, EXAMPLE_SAMPLES), [d.id for d in infos]


def _example_metrics(model, data, ids: list[str], fit_time_s: float | None) -> dict:
    """The metrics of an example model, with its model card (as a fit job stores them)."""
    from .learn import model_card

    card = model_card(model, data, ids, fit_time_s=fit_time_s)
    metrics = {
        "mean_duration_s": float(np.mean(data.durations)),
        "n_demonstrations": data.n_demos,
        "n_contexts": len(data.context_groups()),
        "card": card.to_dict(),
    }
    if card.score is not None:
        metrics["loco_mae"] = card.score
    return metrics


def fit_example_model(store: SessionStore, session_id: str):
    """Fit a GMR model on all demonstrations of a session, in this process; store it.

    The model gets its model card (leave-one-context-out score, baselines), as a
    model fitted by a fit job does.
    """
    import time

    from learning.models.gmr_policy import GMRPolicy

    from .learn import default_hyperparameters, model_to_bytes

    session = store.get_session(session_id)
    data, ids = _example_data(store, session_id)
    n = len(session.task_frames)
    hyper = default_hyperparameters("gmr", n * (n - 1) // 2)
    model = GMRPolicy(**hyper)
    model.schema_, model.names_ = session.schema, list(data.names)
    start = time.perf_counter()
    model.fit_set(data)
    fit_time = time.perf_counter() - start
    return store.add_model(
        session_id,
        "gmr",
        model_to_bytes(model),
        ext="npz",
        hyperparameters=hyper,
        metrics=_example_metrics(model, data, ids, fit_time),
        demonstrations=ids,
    )


def add_example_cards(store: SessionStore, session_id: str) -> int:
    """Give every model of a session that has no model card one; return how many got one.

    The model file is kept byte for byte (so its SHA-256 in an archive stays); the
    model's row is stored again under the same id with the card in its metrics.
    """
    from .learn import model_from_bytes

    data, ids = _example_data(store, session_id)
    done = 0
    for info in store.list_models(session_id):
        if "card" in info.metrics:
            continue
        blob = store.model_bytes(session_id, info.id)
        model = model_from_bytes(blob)
        # Scored with the demonstrations it was fitted on, in its own order.
        order = [ids.index(d) for d in info.demonstrations] if info.demonstrations else None
        sub = data if order is None else data.subset(np.asarray(order))
        used = ids if order is None else list(info.demonstrations)
        metrics = {**info.metrics, **_example_metrics(model, sub, used, None)}
        ext = info.file.rsplit(".", 1)[-1]
        store.delete_model(session_id, info.id)
        store.add_model(
            session_id,
            info.kind,
            blob,
            ext=ext,
            hyperparameters=info.hyperparameters,
            metrics=metrics,
            demonstrations=list(info.demonstrations),
            model_id=info.id,
            created=info.created,
        )
        done += 1
    return done


def ensure_example_model(store: SessionStore, session_id: str) -> None:
    """Keep the session's models that reproduce its default context; refit if none does."""
    from .learn import ModelCache, reproduce

    session = store.get_session(session_id)
    cache = ModelCache(store)
    usable = 0
    for m in store.list_models(session_id):
        try:
            reproduce(store, cache, session_id, m.id, session.schema.defaults())
            usable += 1
        except Exception:  # a model file of another learning release: replace it
            store.delete_model(session_id, m.id)
    if not usable:
        fit_example_model(store, session_id)


def write_archive(path: str | Path, example: ExampleSession) -> Path:
    """Build a session from ``example`` in a temporary store and export it to ``path``."""
    import tempfile

    from sessions import DemoArrays
    from sessions.archive import export_to_file

    with tempfile.TemporaryDirectory() as tmp, SessionStore(tmp) as store:
        info = store.create_session(
            example.name,
            example.robot,
            example.task_frames,
            example.context_schema,
            example.description,
        )
        for i, d in enumerate(example.demos):
            arrays = DemoArrays(
                t=d["t"],
                q=d["q"],
                qd=d["qd"],
                pairs=tuple(d["pairs"]),
                poses=d["poses"],
                twists=d["twists"],
            )
            store.add_demonstration(
                info.id, arrays, d["context"], label=d["label"], source="scripted", created=float(i)
            )
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return export_to_file(store, info.id, path)


def example_spec(archive: Path, rate_hz: float = 250.0):
    """The live loop's controller of the example session in ``archive``.

    The robot's default scene and solver, the end-effector tasks rooted as the studio
    roots them for this session (:func:`server.live.session_root`).
    """
    import json
    import zipfile

    import robots

    from .live import initial_controller, live_spec, session_root

    with zipfile.ZipFile(archive) as zf:
        session = json.loads(zf.read("manifest.json"))["session"]
    robot = robots.load(session["robot"])
    root = session_root(robot, session["task_frames"])
    scene, solver = initial_controller(robot)
    return live_spec(robot, list(robot.driven_frames), root, scene, solver, rate_hz)


def write_example_spec(archive: Path, folder: Path) -> Path:
    """Write ``<folder>/<archive stem>.yaml``, the :func:`example_spec` of ``archive``.

    The studio attaches it to the example session when it seeds the store
    (:func:`server.services.controller_spec.attach_example_spec`).
    """
    spec = example_spec(archive)
    first = spec.tasks[0]
    header = f"# Live controller of the example session {archive.stem} ({spec.robot}"
    header += f", root frame {first.root}).\n" if first.type == "cartesian" else ").\n"
    path = Path(folder) / f"{Path(archive).stem}.yaml"
    path.write_text(header + spec.to_yaml())
    return path


def arm_example_name(family: str) -> str:
    """Archive file name of an arm family: ``place_object@ur5`` is ``ur5_place_object.wbcs``."""
    name, _, robot = family.partition("@")
    return f"{robot}_{name}.wbcs"


#: the g1 example shipped as ``sessions/examples/rotate_panel_g1.wbcs`` (seeded like
#: *Rotate Object*): family and contexts
G1_EXAMPLE = ("rotate_panel", ("R11", "R12", "R21", "R22"))
#: the Talos example shipped as ``sessions/examples/humanoids/rotate_panel_talos.wbcs``
#: (seeded for ``serve --robot talos``): family and contexts (R13 and R23, halfway, stay unseen)
TALOS_EXAMPLE = ("rotate_panel@talos", ("R11", "R12", "R21", "R22"))
#: the humanoid examples: family -> contexts taught
HUMANOID_EXAMPLES = dict([G1_EXAMPLE, TALOS_EXAMPLE])


def write_example(path: Path, family: str | None = None) -> Path:
    """Generate an example with the scripted demonstrator, fit its model, export.

    Args:
        path: archive to write.
        family: an arm family of :data:`learning.demonstrator.examples.ARM_EXAMPLES`
            (``place_object@ur5``) or a family of :data:`HUMANOID_EXAMPLES` (*Rotate
            Panel* on ``g1`` or ``talos``, standing); *Rotate Object* on ``dual_panda``
            when None.
    """
    import tempfile

    from learning.demonstrator.examples import ARM_EXAMPLES, family_example, rotate_object_example
    from sessions import export_session, import_session

    if family is None:
        example = rotate_object_example(n=EXAMPLE_PER_CONTEXT, stride=EXAMPLE_STRIDE)
    else:
        contexts = ARM_EXAMPLES.get(family) or HUMANOID_EXAMPLES[family]
        n = ARM_EXAMPLE_PER_CONTEXT if family in ARM_EXAMPLES else EXAMPLE_PER_CONTEXT
        example = family_example(family, contexts, n=n, stride=EXAMPLE_STRIDE)
    with tempfile.TemporaryDirectory() as tmp, SessionStore(Path(tmp) / "store") as store:
        demos = write_archive(Path(tmp) / "demos.wbcs", example)
        session = import_session(store, demos.read_bytes())
        fit_example_model(store, session.id)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_bytes(export_session(store, session.id))
    return Path(path)
