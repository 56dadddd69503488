"""Model files: arrays and JSON only, versioned and checksummed.

A model file is a NumPy ``.npz`` archive. It holds the model's arrays and one
``uint8`` array ``__meta__`` with UTF-8 JSON: the format name and version, the
model kind, its hyper-parameters, its JSON state, the context schema and a
SHA-256 checksum over the JSON (without the checksum) and every array (name,
dtype, shape, bytes). Loading uses ``allow_pickle=False``, accepts only numeric
arrays and only the model kinds listed in :data:`KINDS`, so opening a file from
someone else runs no code from it; any change or truncation is reported.

Versions: 2 (current). Version 1 files are read through :func:`migrate_v1`: GMR
models written before the goal/start regression gained context interactions
(``goal_coef_`` with ``1 + C`` rows instead of ``1 + C + C(C+1)/2``) get zero
interaction coefficients, which predict exactly what the file did, and GMR
models written before ``phase_weight`` existed were fitted without phase
localization, so they get ``phase_weight = 0`` rather than today's default;
version 1 predates ``phase_input``, ``factorize`` and ``context_metric`` too, so
those are pinned to what every version-1 model was (``False``, ``"joint"``: one
mixture, ``"zscore"``), whatever the defaults become. Version 2 files may hold a
pair-factorized GMR (``parts`` in the state, ``part<i>.`` arrays). A newer version
than :data:`VERSION` is refused with the version it names.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .context import ContextSchema
from .files import write_atomic
from .models.base import ConstraintModel
from .models.baselines import FixedPriorities, StrictHierarchyFusion
from .models.gmr_policy import GMRPolicy
from .models.promp import ProMPPolicy

FORMAT = "wbc-studio-model"
VERSION = 2
#: versions :func:`load` reads (older ones through their migration)
READABLE = (1, 2)
KINDS: dict[str, type] = {
    "gmr": GMRPolicy,
    "promp": ProMPPolicy,
    "fixed": FixedPriorities,
    "strict_fusion": StrictHierarchyFusion,
}
_WRAPPERS = ("fixed", "strict_fusion")


class ModelFileError(ValueError):
    """A model file is truncated, modified, of another format or of an unknown version."""


def _checksum(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    h.update(json.dumps(meta, sort_keys=True).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype.str).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _model_parts(model: ConstraintModel) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    kind = model.kind
    if kind not in KINDS:
        raise TypeError(f"model: {type(model).__name__} cannot be saved (kinds: {sorted(KINDS)})")
    if kind in _WRAPPERS:
        base_arrays, base_meta = _model_parts(model.base_)
        arrays = {f"base.{k}": v for k, v in base_arrays.items()}
        params = {k: v for k, v in model.get_params(deep=False).items() if k != "base"}
        state: dict[str, Any] = {"base": base_meta}
        if kind == "strict_fusion":
            arrays["hierarchies_"] = model.hierarchies_
    else:
        arrays, state = model.get_state()
        params = model.get_params(deep=False)
    schema = getattr(model, "schema_", None)
    meta = {
        "kind": kind,
        "params": params,
        "state": state,
        "schema": schema.to_dict() if schema is not None else None,
        "names": list(getattr(model, "names_", []) or []),
    }
    return {k: np.asarray(v) for k, v in arrays.items()}, meta


def _build(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> ConstraintModel:
    kind = meta.get("kind")
    if kind not in KINDS:
        raise ModelFileError(f"kind: unknown model kind {kind!r}")
    cls = KINDS[kind]
    try:
        if kind in _WRAPPERS:
            base = _build(
                {k[5:]: v for k, v in arrays.items() if k.startswith("base.")},
                meta["state"]["base"],
            )
            model = cls(base=None, **meta["params"])
            model.base_ = base
            model.context_dim_ = base.context_dim_
            if kind == "strict_fusion":
                model.hierarchies_ = np.asarray(arrays["hierarchies_"], dtype=int)
        else:
            model = cls(**meta["params"]).set_state(arrays, meta["state"])
        schema = meta.get("schema")
        model.schema_ = ContextSchema.from_dict(schema) if schema is not None else None
        model.names_ = list(meta.get("names", []))
    except (KeyError, TypeError, ValueError) as err:
        raise ModelFileError(f"state: inconsistent model file ({err})") from err
    return model


def save(model: ConstraintModel, path: str | os.PathLike) -> Path:
    """Write a fitted model to ``path`` atomically (temporary file, then rename).

    Raises:
        TypeError: the model kind cannot be saved (e.g. scikit-learn regressors).
    """
    path = Path(path)
    arrays, meta = _model_parts(model)
    for name, a in arrays.items():
        if a.dtype.kind not in "biuf":
            raise TypeError(f"array {name!r} has non-numeric dtype {a.dtype}")
    header = {"format": FORMAT, "version": VERSION, **meta}
    header["checksum"] = _checksum(header, arrays)
    payload = dict(arrays)
    payload["__meta__"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    return write_atomic(path, lambda fh: np.savez(fh, **payload))


def load(path: str | os.PathLike) -> ConstraintModel:
    """Read a model written by :func:`save`.

    Raises:
        ModelFileError: the file is truncated, modified (checksum), not a model
            file, or of an unsupported version.
        FileNotFoundError: no file at ``path``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"model file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as err:
        raise ModelFileError(
            f"{path}: not a readable model file (truncated or corrupt: {err})"
        ) from err
    raw = arrays.pop("__meta__", None)
    if raw is None or raw.dtype != np.uint8:
        raise ModelFileError(f"{path}: no model header")
    try:
        header = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelFileError(f"{path}: model header is not valid JSON") from err
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ModelFileError(f"{path}: not a {FORMAT} file")
    version = header.get("version")
    if version not in READABLE:
        raise ModelFileError(
            f"{path}: unsupported version {version!r} (this build reads versions "
            f"{', '.join(map(str, READABLE))}; a newer file needs a newer wbc-studio)"
        )
    for name, a in arrays.items():
        if a.dtype.kind not in "biuf":
            raise ModelFileError(f"{path}: array {name!r} has non-numeric dtype {a.dtype}")
    stored = header.pop("checksum", None)
    if stored != _checksum(header, arrays):
        raise ModelFileError(f"{path}: checksum mismatch, the file was modified or damaged")
    if version == 1:
        arrays, header = migrate_v1(arrays, header)
    return _build(arrays, header)


def migrate_v1(
    arrays: Mapping[str, np.ndarray], header: Mapping[str, Any]
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Bring a version-1 model's arrays and header to version 2 (see the module doc).

    Wrapped models (``fixed``, ``strict_fusion``) migrate their GMR base, whose
    arrays carry the ``base.`` prefix.

    Raises:
        ModelFileError: a regression coefficient array fits neither layout.
    """
    arrays = dict(arrays)
    header = json.loads(json.dumps(header))  # deep copy, JSON values only
    _migrate_gmr_v1(arrays, header, "")
    header["version"] = 2
    return arrays, header


def _migrate_gmr_v1(arrays: dict[str, np.ndarray], meta: dict[str, Any], prefix: str) -> None:
    kind = meta.get("kind")
    if kind in _WRAPPERS:
        _migrate_gmr_v1(arrays, meta.get("state", {}).get("base", {}), prefix + "base.")
        return
    if kind != "gmr":
        return
    params = meta.setdefault("params", {})
    for name, value in (
        ("phase_weight", 0.0),
        ("phase_input", False),
        ("factorize", "joint"),
        ("context_metric", "zscore"),
    ):
        params.setdefault(name, value)
    c = int(meta.get("state", {}).get("context_dim", 0))
    n_quadratic = c * (c + 1) // 2
    for name in ("goal_coef_", "start_coef_"):
        key = prefix + name
        if key not in arrays:
            raise ModelFileError(f"{key}: missing from the version-1 GMR model")
        coef = np.asarray(arrays[key], dtype=float)
        if coef.ndim == 2 and coef.shape[0] == 1 + c and n_quadratic:
            pad = np.zeros((n_quadratic, coef.shape[1]))
            arrays[key] = np.vstack([coef, pad])
        elif coef.ndim != 2 or coef.shape[0] != 1 + c + n_quadratic:
            raise ModelFileError(
                f"{key}: shape {coef.shape} fits neither the linear ({1 + c} rows) nor the "
                f"interaction layout ({1 + c + n_quadratic} rows) of {c} context dimensions"
            )
