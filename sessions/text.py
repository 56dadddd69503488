"""The one check of every user-given text that is stored: names, labels, units, categories.

Import, upload and API pass through it, so a text the API refuses cannot come in by an
archive either. A text is refused when it is not a string, is longer than its limit
(or empty where it must not be), or holds characters that are never part of a name:
control characters (NUL among them) and the bidirectional overrides and isolates that
make a name display as another (U+202A–U+202E, U+2066–U+2069).
"""

from __future__ import annotations

import unicodedata

from .errors import InvalidInput

__all__ = ["MAX_NAME", "MAX_TEXT", "check_text"]

#: longest name, label, unit or category (characters)
MAX_NAME = 200
#: longest free text (a description)
MAX_TEXT = 10_000
_BIDI_CONTROLS = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")


def check_text(field: str, value, max_length: int = MAX_NAME, allow_empty: bool = True) -> str:
    """Return ``value`` if it is an acceptable stored text.

    Args:
        field: the field name for the error.
        value: the text.
        max_length: the longest allowed (characters).
        allow_empty: whether ``""`` is allowed.

    Raises:
        InvalidInput: naming ``field`` and the reason.
    """
    if not isinstance(value, str):
        raise InvalidInput(field, f"must be a string, got {type(value).__name__}")
    if not value and not allow_empty:
        raise InvalidInput(field, "must not be empty")
    if len(value) > max_length:
        raise InvalidInput(field, f"must have at most {max_length} characters, got {len(value)}")
    multiline = max_length > MAX_NAME
    for ch in value:
        if ch in _BIDI_CONTROLS:
            raise InvalidInput(field, f"must not contain the bidirectional control U+{ord(ch):04X}")
        if unicodedata.category(ch) == "Cc" and not (multiline and ch in "\n\t"):
            raise InvalidInput(field, f"must not contain the control character U+{ord(ch):04X}")
    return value
