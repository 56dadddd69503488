"""Controller specs shipped with the package: one YAML file per example session's controller.

``load(name)`` reads ``<name>.yaml`` of this folder (e.g. ``rotate_object``, the live
controller of the example session *Rotate Object*).
"""

from __future__ import annotations

from importlib import resources

from ..spec import ControllerSpec

__all__ = ["load", "names"]


def names() -> list[str]:
    """Names of the shipped specs."""
    folder = resources.files(__package__)
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))


def load(name: str) -> ControllerSpec:
    """The shipped spec ``name``.

    Raises:
        KeyError: no such spec (the message lists them).
    """
    if name not in names():
        raise KeyError(f"no shipped controller spec {name!r}; specs: {', '.join(names())}")
    return ControllerSpec.from_yaml((resources.files(__package__) / f"{name}.yaml").read_text())
