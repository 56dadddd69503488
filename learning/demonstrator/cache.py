"""On-disk cache of generated demonstrations (npz per task family, context and seed).

Files live under ``$WBC_STUDIO_DEMO_CACHE`` or the user cache directory
(``platformdirs.user_cache_dir("wbc-studio")``), in
``demonstrations/<family>/<key>/<context>-seed<seed>.npz``. The key
(:func:`family_key`) is a hash of what decides the demonstrations for a seed: the
family's parameters (robot, frames, contexts, objects, postures, constants), the
source of the modules that perform them (the family's module, the demonstrator and
every ``learning``/``wbc``/``robots`` module they import, transitively; comments and
docstrings do not count), the robot spec files (data the robots package reads, so a
changed posture or task weighting is a change too) and the versions of the simulator,
the kinematics, the QP solver and the robot descriptions. Any change to one of those
gives a new key, so a stale file is never read. A file holds the first ``n`` demonstrations of that
context; asking for more extends it, asking for fewer returns a prefix, so reduced
and full runs share their data. Demonstration ``i`` depends only on
``(seed, family, context, i)``.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import importlib.metadata
import importlib.util
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..demonstration import Demonstration
from ..files import write_atomic

__all__ = [
    "cache_dir",
    "code_modules",
    "family_key",
    "load_cached",
    "parameters_digest",
    "source_digest",
    "store",
]

#: the packages whose modules can change what the demonstrator records
PRODUCT_PACKAGES = ("learning", "wbc", "robots")
#: distributions whose release changes the simulated demonstrations
DISTRIBUTIONS = ("mujoco", "pin", "proxsuite", "example-robot-data", "numpy")
#: family attributes that only describe (text shown to users), never what is performed
DESCRIPTIVE = {"descriptions"}


def _canonical(value: Any) -> Any:
    """Return ``value`` as JSON-able data with a stable order (for hashing)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {type(value).__name__: _canonical(dataclasses.asdict(value))}
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        return _canonical(value.tolist())
    if isinstance(value, float | int | str | bool) or value is None:
        return value
    if hasattr(value, "homogeneous"):  # pinocchio.SE3
        return _canonical(np.asarray(value.homogeneous))
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


def parameters_digest(family: Any) -> str:
    """Return the SHA-256 of a family's parameters: its public non-method attributes."""
    params = {}
    for name in dir(family):
        if name.startswith("_") or name in DESCRIPTIVE:
            continue
        value = getattr(family, name)
        if callable(value) and not dataclasses.is_dataclass(value):
            continue
        params[name] = _canonical(value)
    params["class"] = f"{type(family).__module__}.{type(family).__qualname__}"
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()


def source_digest(source: str) -> str:
    """Return the SHA-256 of a module's code: its syntax tree without docstrings.

    Comments, formatting and docstrings do not change the digest; any change to
    what runs does.
    """
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(body, list)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()


def _module_file(name: str) -> Path | None:
    if name.split(".")[0] not in PRODUCT_PACKAGES:
        return None
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def _imported_modules(name: str, path: Path) -> Iterable[str]:
    """Dotted names of the modules ``path`` (module ``name``) imports, lazily or not."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - (node.level - 1)])
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            yield target
            # ``from package import module`` names a module too
            yield from (f"{target}.{a.name}" for a in node.names)


def code_modules(roots: Iterable[str]) -> dict[str, Path]:
    """Return the ``learning``/``wbc``/``robots`` modules ``roots`` import, transitively."""
    found: dict[str, Path] = {}
    todo = list(roots)
    while todo:
        name = todo.pop()
        if name in found:
            continue
        path = _module_file(name)
        if path is None:
            continue
        found[name] = path
        todo.extend(m for m in _imported_modules(name, path) if m not in found)
    return dict(sorted(found.items()))


def _versions() -> dict[str, str]:
    out = {}
    for dist in DISTRIBUTIONS:
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = ""
    return out


def _robot_data_digests() -> dict[str, str]:
    """SHA-256 of every data file of the ``robots`` package (its spec YAML files)."""
    spec = importlib.util.find_spec("robots")
    if spec is None or not spec.origin:
        return {}
    root = Path(spec.origin).parent
    return {
        f"robots/{p.relative_to(root)}": hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.suffix in {".yaml", ".yml", ".json", ".urdf", ".xml"}
    }


@functools.cache
def _code_digest(module: str) -> str:
    modules = code_modules((module, "learning.demonstrator.runner"))
    parts = {name: source_digest(path.read_text()) for name, path in modules.items()}
    parts.update(_robot_data_digests())
    parts["versions"] = json.dumps(_versions(), sort_keys=True)
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def family_key(family: str | Any) -> str:
    """Return the cache key of a task family (a name or a family object), 16 hex digits."""
    if isinstance(family, str):
        from . import family as by_name

        family = by_name(family)
    digest = hashlib.sha256(
        (parameters_digest(family) + _code_digest(type(family).__module__)).encode()
    )
    return digest.hexdigest()[:16]


def cache_dir(family: str | None = None) -> Path:
    """Return the cache directory of a family's current key (the root if ``family`` is None)."""
    # Not WBC_STUDIO_CACHE: the test suite points that at a fresh folder per run,
    # and regenerating hundreds of simulated demonstrations per run is what this
    # cache exists to avoid; the key in the path keeps stale files out instead.
    root = os.environ.get("WBC_STUDIO_DEMO_CACHE")
    if root:
        base = Path(root)
    else:
        import platformdirs

        base = Path(platformdirs.user_cache_dir("wbc-studio"))
    root = base / "demonstrations"
    return root if family is None else root / family / family_key(family)


def _path(family: str, context: str, seed: int) -> Path:
    return cache_dir(family) / f"{context}-seed{int(seed)}.npz"


def load_cached(family: str, context: str, seed: int) -> list[Demonstration]:
    """Return the cached demonstrations of one context (empty list if none or unreadable)."""
    path = _path(family, context, seed)
    if not path.exists():
        return []
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            return [
                Demonstration.from_parts(
                    {k: data[f"{i}/{k}"] for k in ("t", "q", "v", "poses", "twists")}, m
                )
                for i, m in enumerate(meta)
            ]
    except (OSError, ValueError, KeyError):
        return []  # a truncated or foreign file is regenerated


def store(family: str, context: str, seed: int, demos: list[Demonstration]) -> Path:
    """Write the demonstrations of one context atomically; return the file path."""
    path = _path(family, context, seed)
    arrays = {f"{i}/{k}": v for i, d in enumerate(demos) for k, v in d.to_arrays().items()}
    arrays["meta"] = np.array(json.dumps([d.meta() for d in demos]))
    # Through the open file: given a name, numpy would append ".npz" to it.
    return write_atomic(path, lambda fh: np.savez_compressed(fh, **arrays))
