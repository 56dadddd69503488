"""Context variables and their encoding into the real vector κ (section 4.4.1, table 4.1).

A real variable enters κ as it is; a categorical variable enters as a one-hot
block with one entry per category, in the order the categories are listed.

The JSON form (:meth:`ContextSchema.to_list`) is what a session stores: one object
per variable, ``{name, kind, unit, default, low, high}`` for a real variable and
``{name, kind, unit, default, categories}`` for a categorical one. Every error is a
:class:`ContextError` naming the field, in the dotted form the HTTP API reports
(``context_schema.<name>.<key>`` for the schema, ``context.<name>`` for a value).
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

KINDS = ("real", "categorical")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")
_KEYS = {"name", "kind", "unit", "low", "high", "categories", "default"}
#: most categories of one categorical variable (its one-hot block in κ)
MAX_CATEGORIES = 1000


class ContextError(ValueError):
    """A context schema or a context that fails validation.

    Args:
        field: dotted name of the bad field, e.g. ``context.width`` or
            ``context_schema.width.high``.
        reason: what is wrong.
    """

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


def _finite(value: Any, field: str) -> float:
    """Return ``value`` as a finite float; bools, strings, NaN, ±inf and huge ints are refused."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ContextError(field, f"expected a number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:  # an int beyond the float range
        raise ContextError(field, "must be finite (too large for a float)") from None
    if not math.isfinite(x):
        raise ContextError(field, "must be finite")
    return x


@dataclass(frozen=True)
class ContextVariable:
    """One context variable.

    Attributes:
        name: identifier (letters, digits, underscore; at most 64 characters), unique
            in its schema.
        kind: ``"real"`` or ``"categorical"``.
        unit: physical unit of a real variable (``"m"``, ``"rad"``, ``""``).
        range: inclusive ``(low, high)`` bounds of a real variable, ``low < high``.
        categories: the admissible values of a categorical variable (at least two,
            distinct, non-empty strings).
        default: value that pre-fills forms; the range midpoint or the first category
            when not given.
    """

    name: str
    kind: str = "real"
    unit: str = ""
    range: tuple[float, float] | None = None
    categories: tuple[str, ...] = ()
    default: float | str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ContextError("context_schema.name", f"invalid variable name {self.name!r}")
        where = f"context_schema.{self.name}"
        if self.kind not in KINDS:
            raise ContextError(f"{where}.kind", f"must be one of {KINDS}, got {self.kind!r}")
        if not isinstance(self.unit, str):
            raise ContextError(f"{where}.unit", f"must be a string, got {self.unit!r}")
        cats = self.categories
        if self.kind == "real":
            try:
                low, high = self.range
            except (TypeError, ValueError):
                raise ContextError(f"{where}.low", "a real variable needs a finite bound") from None
            lo, hi = _finite(low, f"{where}.low"), _finite(high, f"{where}.high")
            if not lo < hi:
                raise ContextError(f"{where}.high", f"must exceed low={lo}")
            if cats:
                raise ContextError(f"{where}.categories", "a real variable has no categories")
            object.__setattr__(self, "range", (lo, hi))
            object.__setattr__(self, "categories", ())
            default = (lo + hi) / 2 if self.default is None else self.default
        else:
            if isinstance(cats, str) or not isinstance(cats, Sequence):
                raise ContextError(f"{where}.categories", "expected a list of strings")
            cats = tuple(cats)
            if len(cats) > MAX_CATEGORIES:
                raise ContextError(f"{where}.categories", f"at most {MAX_CATEGORIES} categories")
            if len(cats) < 2 or len(set(cats)) != len(cats):
                raise ContextError(f"{where}.categories", "needs at least two distinct values")
            if not all(isinstance(c, str) and c for c in cats):
                raise ContextError(f"{where}.categories", "categories are non-empty strings")
            if self.range is not None:
                raise ContextError(f"{where}.low", "a categorical variable has no range")
            object.__setattr__(self, "categories", cats)
            default = cats[0] if self.default is None else self.default
        try:
            object.__setattr__(self, "default", self.check(default))
        except ContextError as err:
            raise ContextError(f"{where}.default", err.reason) from None

    @property
    def low(self) -> float | None:
        """Lower bound of a real variable (None for a categorical one)."""
        return None if self.range is None else self.range[0]

    @property
    def high(self) -> float | None:
        """Upper bound of a real variable (None for a categorical one)."""
        return None if self.range is None else self.range[1]

    @property
    def width(self) -> int:
        """Number of entries of κ this variable occupies."""
        return 1 if self.kind == "real" else len(self.categories)

    def check(self, value: Any) -> float | str:
        """Return the value in canonical form (float or category string).

        Raises:
            ContextError: wrong type, NaN, ±inf, out of range or unknown category
                (field ``context.<name>``).
        """
        where = f"context.{self.name}"
        if self.kind == "real":
            x = _finite(value, where)
            lo, hi = self.range
            if not lo <= x <= hi:
                raise ContextError(where, f"{x} outside [{lo}, {hi}] {self.unit}".rstrip())
            return x
        if not isinstance(value, str) or value not in self.categories:
            raise ContextError(where, f"{value!r} is not one of {list(self.categories)}")
        return str(value)

    def to_dict(self) -> dict:
        """Return the JSON form (a real variable has no ``categories``, a categorical no range)."""
        d: dict = {"name": self.name, "kind": self.kind, "unit": self.unit, "default": self.default}
        if self.kind == "real":
            d.update(low=self.low, high=self.high)
        else:
            d["categories"] = list(self.categories)
        return d

    @classmethod
    def from_dict(cls, data: Mapping) -> ContextVariable:
        """Build a variable from its JSON form (unknown keys are an error).

        Raises:
            ContextError: naming the field.
        """
        if not isinstance(data, Mapping):
            raise ContextError("context_schema", f"a variable must be an object, got {data!r}")
        extra = set(data) - _KEYS
        if extra:
            raise ContextError(
                f"context_schema.{data.get('name')}", f"unknown keys {sorted(extra, key=str)}"
            )
        low, high = data.get("low"), data.get("high")
        cats = data.get("categories", ()) or ()
        return cls(
            name=data.get("name"),
            kind=data.get("kind"),
            unit=data.get("unit", "") or "",
            range=None if low is None and high is None else (low, high),
            categories=tuple(cats) if isinstance(cats, list | tuple) else cats,
            default=data.get("default"),
        )


def _from_range_form(data: Any) -> Any:
    """The JSON form of a variable written with ``range`` (model files of earlier releases)."""
    if not isinstance(data, Mapping) or "range" not in data:
        return data
    out = {k: v for k, v in data.items() if k not in ("range", "categories")}
    rng = data["range"]
    if data.get("kind") == "categorical" or rng is None:
        out["categories"] = data.get("categories", [])
    else:
        out["low"], out["high"] = rng
    return out


@dataclass(frozen=True)
class ContextSchema:
    """The ordered context variables of a task and the encoding κ ∈ R^C (4.4.1).

    Attributes:
        variables: the variables, in the order their blocks appear in κ.
    """

    variables: tuple[ContextVariable, ...] = ()

    def __post_init__(self) -> None:
        variables = tuple(self.variables)
        names = [v.name for v in variables]
        if len(set(names)) != len(names):
            raise ContextError("context_schema", f"duplicate variable names in {names}")
        object.__setattr__(self, "variables", variables)

    @property
    def dim(self) -> int:
        """Length C of the encoded context vector κ."""
        return sum(v.width for v in self.variables)

    @property
    def names(self) -> list[str]:
        """Variable names in order."""
        return [v.name for v in self.variables]

    @property
    def encoded_names(self) -> list[str]:
        """Names of the entries of κ (``name`` or ``name=category``)."""
        out = []
        for v in self.variables:
            out.extend([v.name] if v.kind == "real" else [f"{v.name}={c}" for c in v.categories])
        return out

    def __getitem__(self, name: str) -> ContextVariable:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)

    def validate(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Return ``values`` in canonical form and schema order after checking them.

        Raises:
            ContextError: a variable is missing, unknown or out of its range/categories
                (field ``context.<name>``), or ``values`` is no mapping (field ``context``).
        """
        if not isinstance(values, Mapping):
            raise ContextError("context", f"expected an object, got {type(values).__name__}")
        unknown = set(values) - set(self.names)
        if unknown:
            raise ContextError(
                f"context.{sorted(unknown, key=str)[0]}",
                f"not a variable of the schema {self.names}",
            )
        out = {}
        for v in self.variables:
            if v.name not in values:
                raise ContextError(f"context.{v.name}", "missing")
            out[v.name] = v.check(values[v.name])
        return out

    def defaults(self) -> dict[str, Any]:
        """Return the default context."""
        return {v.name: v.default for v in self.variables}

    def encode(self, values: Mapping[str, Any]) -> np.ndarray:
        """Return κ for one context: reals as they are, categories one-hot (table 4.1)."""
        canon = self.validate(values)
        out = np.zeros(self.dim)
        i = 0
        for v in self.variables:
            if v.kind == "real":
                out[i] = canon[v.name]
            else:
                out[i + v.categories.index(canon[v.name])] = 1.0
            i += v.width
        return out

    def encode_many(self, contexts: Sequence[Mapping[str, Any]]) -> np.ndarray:
        """Return κ for several contexts, shape (len(contexts), C)."""
        return np.array([self.encode(c) for c in contexts]).reshape(len(contexts), self.dim)

    def decode(self, kappa: np.ndarray) -> dict[str, Any]:
        """Return the context values of an encoded vector (argmax of each one-hot block)."""
        kappa = np.asarray(kappa, dtype=float)
        if kappa.shape != (self.dim,):
            raise ValueError(f"kappa must have shape ({self.dim},), got {kappa.shape}")
        out: dict[str, Any] = {}
        i = 0
        for v in self.variables:
            if v.kind == "real":
                out[v.name] = float(kappa[i])
            else:
                out[v.name] = v.categories[int(np.argmax(kappa[i : i + v.width]))]
            i += v.width
        return out

    def to_list(self) -> list[dict]:
        """Return the JSON form a session stores: one object per variable."""
        return [v.to_dict() for v in self.variables]

    @classmethod
    def from_list(cls, items: list[dict]) -> ContextSchema:
        """Build a schema from :meth:`to_list` output.

        Raises:
            ContextError: naming the field.
        """
        if not isinstance(items, list | tuple):
            raise ContextError("context_schema", "expected a list of variables")
        return cls(tuple(ContextVariable.from_dict(d) for d in items))

    def to_dict(self) -> dict:
        """Return ``{"variables": to_list()}`` (the form a model file keeps)."""
        return {"variables": self.to_list()}

    @classmethod
    def from_dict(cls, data: Mapping) -> ContextSchema:
        """Build a schema from :meth:`to_dict` output, or the ``range`` form of older files."""
        if not isinstance(data, Mapping):
            raise ContextError("context_schema", f"expected an object, got {data!r}")
        return cls.from_list([_from_range_form(v) for v in data.get("variables", [])])
