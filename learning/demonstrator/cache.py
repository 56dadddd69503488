"""On-disk cache of generated demonstrations (npz per task family, context and seed).

Files live under ``$WBC_STUDIO_DEMO_CACHE`` or the user cache directory
(``platformdirs.user_cache_dir("wbc-studio")``), in
``demonstrations/v<version>/<family>/<context>-seed<seed>.npz``, where the
version is the family's entry in ``FAMILY_VERSIONS`` or ``VERSION``: a change to
one family's demonstrator regenerates that family only. A file holds the
first ``n`` demonstrations of that context; asking for more extends it, asking
for fewer returns a prefix, so reduced and full runs share their data.
Demonstration ``i`` depends only on ``(seed, family, context, i)``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..demonstration import Demonstration
from ..files import write_atomic

__all__ = ["FAMILY_VERSIONS", "cache_dir", "load_cached", "store", "version"]

#: bump when the demonstrator's output changes for the same seed
VERSION = 2  # 2: fresh solver per demonstration, reachable HRC board (v1 files predate them)
#: per-family overrides of VERSION; bump a family here when only its output changes
FAMILY_VERSIONS: dict[str, int] = {
    # 3: g1 stands on its feet only (free base, torque-mode balance), pelvis no longer held
    # 4: g1 workspaces within the arms' reach (panel, board and table closer, forearms raised)
    "rotate_panel": 4,
    "wipe_whiteboard": 4,
    "place_object": 4,
    # 3: dual-arm workspaces inside the Panda's wrist range (ready postures, turning at
    # chest height, 45° grasps at table height), joint-limit avoidance, stiff grasp welds
    "rotate_object": 3,
    "assembly": 3,
    # 4: HRC hands point inward and 45° down (the board's roll is the roll of the
    # base→hand rotation vector); v3 gripped 45° down forward
    "hrc_carry": 4,
}


def version(family: str) -> int:
    """Return the cache version of one task family."""
    return FAMILY_VERSIONS.get(family, VERSION)


def cache_dir(family: str | None = None) -> Path:
    """Return the cache directory of a family's version (the root if ``family`` is None)."""
    # Not WBC_STUDIO_CACHE: the test suite points that at a fresh folder per run,
    # and regenerating hundreds of simulated demonstrations per run is what this
    # cache exists to avoid; VERSION in the path keeps stale files out instead.
    root = os.environ.get("WBC_STUDIO_DEMO_CACHE")
    if root:
        base = Path(root)
    else:
        import platformdirs

        base = Path(platformdirs.user_cache_dir("wbc-studio"))
    root = base / "demonstrations"
    return root if family is None else root / f"v{version(family)}"


def _path(family: str, context: str, seed: int) -> Path:
    return cache_dir(family) / family / f"{context}-seed{int(seed)}.npz"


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
