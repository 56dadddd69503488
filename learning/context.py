"""Context variables and their encoding into the real vector κ (section 4.4.1, table 4.1).

A real variable enters κ as it is; a categorical variable enters as a one-hot
block with one entry per category, in the order the categories are listed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

KINDS = ("real", "categorical")


@dataclass(frozen=True)
class ContextVariable:
    """One context variable.

    Attributes:
        name: identifier, unique in its schema.
        kind: ``"real"`` or ``"categorical"``.
        unit: physical unit of a real variable (``"m"``, ``"rad"``, ``""``).
        range: inclusive ``(low, high)`` bounds of a real variable.
        categories: the admissible values of a categorical variable.
    """

    name: str
    kind: str = "real"
    unit: str = ""
    range: tuple[float, float] | None = None
    categories: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("context variable name must be a non-empty string")
        if self.kind not in KINDS:
            raise ValueError(f"context variable {self.name!r}: kind must be one of {KINDS}")
        if self.kind == "real":
            if self.categories:
                raise ValueError(
                    f"context variable {self.name!r}: a real variable has no categories"
                )
            if self.range is not None:
                lo, hi = (float(v) for v in self.range)
                if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                    raise ValueError(f"context variable {self.name!r}: invalid range {self.range}")
                object.__setattr__(self, "range", (lo, hi))
        else:
            cats = tuple(str(c) for c in self.categories)
            if len(cats) < 2 or len(set(cats)) != len(cats):
                raise ValueError(
                    f"context variable {self.name!r}: needs at least two distinct categories"
                )
            object.__setattr__(self, "categories", cats)

    @property
    def width(self) -> int:
        """Number of entries of κ this variable occupies."""
        return 1 if self.kind == "real" else len(self.categories)

    def check(self, value: Any) -> Any:
        """Return the value in canonical form (float or category string).

        Raises:
            ValueError: the value does not fit the variable; the message names it.
        """
        if self.kind == "real":
            try:
                x = float(value)
            except (TypeError, ValueError) as err:
                raise ValueError(f"context {self.name!r}: {value!r} is not a number") from err
            if not math.isfinite(x):
                raise ValueError(f"context {self.name!r}: value must be finite, got {value!r}")
            if self.range is not None and not (self.range[0] <= x <= self.range[1]):
                raise ValueError(
                    f"context {self.name!r}: {x} {self.unit} outside range {self.range}"
                )
            return x
        if str(value) not in self.categories:
            raise ValueError(
                f"context {self.name!r}: {value!r} is not one of {list(self.categories)}"
            )
        return str(value)

    def to_dict(self) -> dict:
        """Return a JSON-compatible description."""
        return {
            "name": self.name,
            "kind": self.kind,
            "unit": self.unit,
            "range": list(self.range) if self.range is not None else None,
            "categories": list(self.categories),
        }

    @classmethod
    def from_dict(cls, data: Mapping) -> ContextVariable:
        """Build a variable from :meth:`to_dict` output."""
        rng = data.get("range")
        return cls(
            name=data["name"],
            kind=data.get("kind", "real"),
            unit=data.get("unit", ""),
            range=tuple(rng) if rng is not None else None,
            categories=tuple(data.get("categories", ())),
        )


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
            raise ValueError(f"context schema has duplicate variable names: {names}")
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

    def validate(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Return ``values`` in canonical form after checking them against the schema.

        Raises:
            ValueError: a variable is missing, unknown or out of its range/categories.
        """
        if not isinstance(values, Mapping):
            raise ValueError(f"context must be a mapping of variable -> value, got {type(values)}")
        unknown = sorted(set(values) - set(self.names))
        if unknown:
            raise ValueError(f"context has unknown variables {unknown}; schema: {self.names}")
        missing = [n for n in self.names if n not in values]
        if missing:
            raise ValueError(f"context is missing variables {missing}")
        return {v.name: v.check(values[v.name]) for v in self.variables}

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

    def to_dict(self) -> dict:
        """Return a JSON-compatible description."""
        return {"variables": [v.to_dict() for v in self.variables]}

    @classmethod
    def from_dict(cls, data: Mapping) -> ContextSchema:
        """Build a schema from :meth:`to_dict` output."""
        return cls(tuple(ContextVariable.from_dict(v) for v in data.get("variables", ())))
