"""Mesh conversion cache: DAE meshes are converted once to binary STL.

MuJoCo reads STL/OBJ but not COLLADA, so DAE visuals are converted with trimesh
(pycollada backend) into a cache folder. A cached file is reused when its
recorded source size and mtime match and the STL is structurally complete
(binary STL length = 84 + 50 * triangles); anything else is rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
from pathlib import Path

import platformdirs

#: counts conversions done by this process (tests use it to prove cache reuse).
conversions = 0


def default_cache_dir() -> Path:
    """Return the cache folder: ``$WBC_STUDIO_CACHE`` or the user cache dir."""
    env = os.environ.get("WBC_STUDIO_CACHE")
    return Path(env) if env else Path(platformdirs.user_cache_dir("wbc-studio")) / "meshes"


def stl_is_complete(path: Path) -> bool:
    """Return True when ``path`` is a binary STL whose length matches its triangle count."""
    try:
        size = path.stat().st_size
        if size < 84:
            return False
        with path.open("rb") as f:
            f.seek(80)
            (n,) = struct.unpack("<I", f.read(4))
        return n > 0 and size == 84 + 50 * n
    except OSError:
        return False


def _cache_key(source: Path) -> str:
    return hashlib.sha1(str(source.resolve()).encode()).hexdigest()[:16]


def converted_stl(source: Path, cache_dir: Path | None = None) -> Path:
    """Return an STL path for ``source``, converting DAE (or other) meshes once.

    STL and OBJ sources are returned as they are. Other formats are loaded with
    trimesh, merged into one mesh and written atomically as binary STL.

    Raises:
        FileNotFoundError: the source mesh does not exist.
        ValueError: the source cannot be read as a triangle mesh.
    """
    global conversions
    source = Path(source)
    if source.suffix.lower() in (".stl", ".obj"):
        return source
    if not source.is_file():
        raise FileNotFoundError(f"mesh {source} does not exist")
    cache_dir = Path(cache_dir) if cache_dir else default_cache_dir()
    cache_dir.mkdir(parents=True, exist_ok=True)
    stem = f"{source.stem}-{_cache_key(source)}"
    target = cache_dir / f"{stem}.stl"
    meta_path = cache_dir / f"{stem}.json"
    st = source.stat()
    meta = {"source": str(source.resolve()), "size": st.st_size, "mtime_ns": st.st_mtime_ns}
    try:
        if json.loads(meta_path.read_text()) == meta and stl_is_complete(target):
            return target
    except (OSError, ValueError):
        pass
    import trimesh  # imported lazily: only conversions need it

    try:
        loaded = trimesh.load(source, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for broken files
        raise ValueError(f"cannot read mesh {source}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ValueError(f"mesh {source} has no triangles")
    tmp = target.with_suffix(f".tmp{os.getpid()}")
    tmp.write_bytes(loaded.export(file_type="stl"))
    os.replace(tmp, target)
    meta_tmp = meta_path.with_suffix(f".tmp{os.getpid()}")
    meta_tmp.write_text(json.dumps(meta))
    os.replace(meta_tmp, meta_path)
    conversions += 1
    return target
