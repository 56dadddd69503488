"""The live controller as data: read, validate, apply and save its :class:`ControllerSpec`.

Shared by the REST routes (:mod:`server.routers.controller_spec`) and the page. A spec
is applied to the live loop between two cycles with the refusal rules of a scene
switch (:meth:`server.live.LiveLoop.set_spec`) and saved with the active session, so
that it travels in the session's archive.
"""

from __future__ import annotations

import logging

from sessions import InvalidInput, SessionStore
from wbc import specs
from wbc.spec import ControllerSpec, SpecError

log = logging.getLogger("wbc_studio")

__all__ = [
    "apply_spec",
    "attach_example_spec",
    "current_spec",
    "load_session_spec",
    "parse_spec",
    "validate_archive_spec",
]


def parse_spec(data: dict | str) -> ControllerSpec:
    """A spec from plain data or YAML/JSON text.

    Raises:
        InvalidInput: naming the bad field (``spec`` when the text does not parse).
    """
    try:
        if isinstance(data, str):
            return ControllerSpec.from_yaml(data)
        return ControllerSpec.from_dict(data)
    except SpecError as err:
        raise InvalidInput(f"spec.{err.field}" if err.field else "spec", err.reason) from None


def current_spec(studio) -> ControllerSpec:
    """The live loop's controller spec (weights and activations as set now)."""
    return studio.loop.spec


def apply_spec(studio, data: dict | str) -> ControllerSpec:
    """Validate ``data``, apply it to the live loop between two cycles, save it.

    It is saved with the active session when that session's robot is the live robot.

    Raises:
        InvalidInput: the field and the reason (bad spec, wrong robot, a scene or
            solver that does not fit the robot, a frame the robot lacks); nothing
            changes then.
    """
    spec = parse_spec(data)
    try:
        studio.loop.set_spec(spec)
    except SpecError as err:
        raise InvalidInput(f"spec.{err.field}" if err.field else "spec", err.reason) from None
    session = studio.active_session()
    if session is not None and session.robot == studio.robot_name:
        studio.store.set_controller_spec(session.id, spec.to_yaml())
    if studio.scene is not None:
        studio.scene.controller_changed()
    return spec


def load_session_spec(studio, session) -> None:
    """Put the session's saved controller spec on the live loop, if it has a valid one."""
    if session is None or session.robot != studio.robot_name:
        return
    text = studio.store.controller_spec(session.id)
    if text is None:
        return
    try:
        studio.loop.set_spec(ControllerSpec.from_yaml(text))
    except SpecError as err:
        log.warning("controller spec of session %s not applied: %s", session.id, err)


def validate_archive_spec(text: str, robot: str) -> None:
    """Check an archive's controller spec: valid, and for the session's robot.

    Raises:
        ValueError: naming the field.
    """
    spec = ControllerSpec.from_yaml(text)
    if spec.robot != robot:
        raise SpecError("robot", f"the spec is for {spec.robot!r}, the session's robot {robot!r}")


def attach_example_spec(store: SessionStore, session_id: str, name: str) -> None:
    """Give an example session the shipped spec of the same name (when it has none)."""
    if name in specs.names() and store.controller_spec(session_id) is None:
        store.set_controller_spec(session_id, specs.load(name).to_yaml())
