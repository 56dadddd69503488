"""Errors of the session store; the server maps them to HTTP status codes."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from learning.context import ContextError


class StoreError(Exception):
    """Base of every error raised by :mod:`sessions`."""


class NotFound(StoreError, KeyError):
    """An id that names no stored object (HTTP 404)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else "not found"


class InvalidInput(StoreError, ValueError):
    """Input that fails validation; the message names the bad field (HTTP 422)."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


@contextmanager
def context_input() -> Iterator[None]:
    """Re-raise a :class:`learning.context.ContextError` as :class:`InvalidInput`.

    The schema and its contexts are validated by :mod:`learning.context`; the store
    reports every bad input as :class:`InvalidInput`, with the same field and reason.
    """
    try:
        yield
    except ContextError as exc:
        raise InvalidInput(exc.field, exc.reason) from None


class Conflict(StoreError):
    """A change that clashes with what is stored, e.g. an id already taken (HTTP 409).

    Args:
        message: what clashes.
        field: the request field it concerns, if one is to blame.
    """

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field


class Corrupt(Conflict):
    """A stored file that is missing or fails its SHA-256 check (HTTP 409).

    The message names the object (``demonstration 0123456789ab``) and what is wrong.
    """


class ArchiveError(InvalidInput):
    """A session archive that fails the import checks (HTTP 422)."""

    def __init__(self, reason: str, field: str = "archive"):
        super().__init__(field, reason)


class TooLarge(InvalidInput):
    """An upload or archive over the size limits (HTTP 413)."""
