"""Context schema of a session: the variables a demonstration is labelled with (4.4.1).

Kept as plain data (JSON-able) so that the store does not depend on how the
learning code encodes contexts; :meth:`ContextSchema.to_dict` is the stored form.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from .errors import InvalidInput
from .text import check_text

#: most categories of one categorical variable
MAX_CATEGORIES = 1000

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")
KINDS = ("real", "categorical")


@dataclass(frozen=True)
class ContextVariable:
    """One context variable.

    Attributes:
        name: identifier (letters, digits, underscore; at most 64 characters).
        kind: ``"real"`` or ``"categorical"``.
        unit: unit of a real variable (e.g. ``"m"``), empty for categories.
        low: lower bound of a real variable.
        high: upper bound of a real variable.
        categories: the values of a categorical variable (at least two, distinct).
        default: value used to pre-fill forms; the range midpoint or first category
            when not given.

    """

    name: str
    kind: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    categories: tuple[str, ...] = ()
    default: float | str | None = None

    def __post_init__(self) -> None:
        where = f"context_schema.{self.name}"
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise InvalidInput("context_schema.name", f"invalid variable name {self.name!r}")
        if self.kind not in KINDS:
            raise InvalidInput(f"{where}.kind", f"must be one of {KINDS}, got {self.kind!r}")
        check_text(f"{where}.unit", self.unit)
        if len(self.categories) > MAX_CATEGORIES:
            raise InvalidInput(f"{where}.categories", f"at most {MAX_CATEGORIES} categories")
        for k, cat in enumerate(self.categories):
            if isinstance(cat, str):
                check_text(f"{where}.categories.{k}", cat, allow_empty=False)
        if self.kind == "real":
            for bound in ("low", "high"):
                value = getattr(self, bound)
                if not isinstance(value, int | float) or not math.isfinite(value):
                    raise InvalidInput(f"{where}.{bound}", "a real variable needs a finite bound")
            if not self.low < self.high:
                raise InvalidInput(f"{where}.high", f"must exceed low={self.low}")
            if self.categories:
                raise InvalidInput(f"{where}.categories", "a real variable has no categories")
            default = (self.low + self.high) / 2 if self.default is None else self.default
            object.__setattr__(self, "low", float(self.low))
            object.__setattr__(self, "high", float(self.high))
        else:
            cats = tuple(self.categories)
            if len(cats) < 2 or len(set(cats)) != len(cats):
                raise InvalidInput(f"{where}.categories", "needs at least two distinct values")
            if not all(isinstance(c, str) and c for c in cats):
                raise InvalidInput(f"{where}.categories", "categories are non-empty strings")
            if self.low is not None or self.high is not None:
                raise InvalidInput(f"{where}.low", "a categorical variable has no range")
            object.__setattr__(self, "categories", cats)
            default = cats[0] if self.default is None else self.default
        object.__setattr__(self, "default", self.check(default))

    def check(self, value: object) -> float | str:
        """Return ``value`` validated for this variable.

        Raises:
            InvalidInput: wrong type, NaN, out of range or unknown category.

        """
        where = f"context.{self.name}"
        if self.kind == "real":
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InvalidInput(where, f"expected a number, got {value!r}")
            try:
                number = float(value)
            except OverflowError:  # an integer with hundreds of digits
                raise InvalidInput(where, "is far outside any range") from None
            if not math.isfinite(number):
                raise InvalidInput(where, "must be finite")
            if not self.low <= number <= self.high:
                raise InvalidInput(where, f"{number} outside [{self.low}, {self.high}] {self.unit}")
            return number
        if value not in self.categories:
            raise InvalidInput(where, f"{value!r} is not one of {list(self.categories)}")
        return str(value)

    def to_dict(self) -> dict:
        """Return the JSON form."""
        d: dict = {"name": self.name, "kind": self.kind, "unit": self.unit, "default": self.default}
        if self.kind == "real":
            d.update(low=self.low, high=self.high)
        else:
            d["categories"] = list(self.categories)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ContextVariable:
        """Build from the JSON form (unknown keys are an error)."""
        if not isinstance(d, dict):
            raise InvalidInput("context_schema", f"a variable must be an object, got {d!r}")
        allowed = {"name", "kind", "unit", "low", "high", "categories", "default"}
        extra = set(d) - allowed
        if extra:
            raise InvalidInput(f"context_schema.{d.get('name')}", f"unknown keys {sorted(extra)}")
        return cls(
            name=d.get("name"),
            kind=d.get("kind"),
            unit=d.get("unit", "") or "",
            low=d.get("low"),
            high=d.get("high"),
            categories=tuple(d.get("categories", ()) or ()),
            default=d.get("default"),
        )


@dataclass(frozen=True)
class ContextSchema:
    """The ordered context variables of a session."""

    variables: tuple[ContextVariable, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise InvalidInput("context_schema", f"duplicate variable names in {names}")
        object.__setattr__(self, "variables", tuple(self.variables))

    @property
    def names(self) -> list[str]:
        """Variable names in order."""
        return [v.name for v in self.variables]

    def __getitem__(self, name: str) -> ContextVariable:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)

    def validate(self, context: dict) -> dict:
        """Return ``context`` checked against the schema, in schema order.

        Raises:
            InvalidInput: missing or unknown variable, or a bad value (names the field).

        """
        if not isinstance(context, dict):
            raise InvalidInput("context", f"expected an object, got {type(context).__name__}")
        unknown = set(context) - set(self.names)
        if unknown:
            raise InvalidInput(f"context.{sorted(unknown)[0]}", "not a variable of the schema")
        out = {}
        for v in self.variables:
            if v.name not in context:
                raise InvalidInput(f"context.{v.name}", "missing")
            out[v.name] = v.check(context[v.name])
        return out

    def defaults(self) -> dict:
        """Return the default context."""
        return {v.name: v.default for v in self.variables}

    def to_list(self) -> list[dict]:
        """Return the JSON form (a list of variables)."""
        return [v.to_dict() for v in self.variables]

    @classmethod
    def from_list(cls, items: list[dict]) -> ContextSchema:
        """Build from the JSON form."""
        if not isinstance(items, list):
            raise InvalidInput("context_schema", "expected a list of variables")
        return cls(tuple(ContextVariable.from_dict(d) for d in items))
