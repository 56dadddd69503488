"""Locate robot descriptions in the installed ``example-robot-data`` distribution.

Nothing here touches the network: the URDFs and meshes are files of an installed
package, found through its distribution record rather than a hard-coded path.
"""

from __future__ import annotations

import functools
import importlib.metadata
from pathlib import Path

_MARKER = "share/example-robot-data/robots/"


@functools.cache
def share_dir() -> Path:
    """Return the ``.../share/example-robot-data`` folder of the installed package.

    Raises:
        RuntimeError: the distribution is not installed or ships no robots folder.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise RuntimeError(
            "example-robot-data is not installed (pip install example-robot-data)"
        ) from exc
    for f in dist.files or ():
        text = str(f).replace("\\", "/")
        if _MARKER in text:
            prefix = text[: text.index(_MARKER) + len("share/example-robot-data")]
            path = Path(dist.locate_file(prefix)).resolve()
            if path.is_dir():
                return path
    raise RuntimeError(
        "example-robot-data is installed but ships no share/example-robot-data/robots"
    )


def robot_file(relative: str) -> Path:
    """Return an existing file below ``share/example-robot-data/robots``.

    Args:
        relative: path relative to the robots folder, e.g. ``panda_description/urdf/panda.urdf``.
    """
    path = share_dir() / "robots" / relative
    if not path.is_file():
        raise FileNotFoundError(f"example-robot-data has no file robots/{relative}")
    return path


def resolve_uri(uri: str) -> Path:
    """Resolve a ``package://example-robot-data/...`` URI (or a plain path) to a file path."""
    prefix = "package://example-robot-data/"
    if uri.startswith(prefix):
        return share_dir() / uri[len(prefix) :]
    if uri.startswith("package://"):
        raise ValueError(f"cannot resolve {uri!r}: only example-robot-data packages are shipped")
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    return Path(uri)
