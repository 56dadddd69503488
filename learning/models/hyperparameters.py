"""Hyper-parameters of the constraint models: checked before a fit, described for a form.

Every model declares its constraints the scikit-learn way, as a class attribute
``_parameter_constraints`` (``{name: [Interval(...), StrOptions(...), "boolean", None]}``),
and scikit-learn's own validator checks a value against them. This module adds what a
fit request needs on top: every value is checked on its own, so the error names the
hyper-parameter; numbers must be finite and booleans are not numbers (``True`` is an
``int`` to Python, never a component count); and a form can be built from the same
constraints (:func:`describe_hyperparameters`).
"""

from __future__ import annotations

import inspect
import math
import re
from collections.abc import Mapping
from numbers import Integral
from typing import Any

from sklearn.utils._param_validation import (
    Interval,
    InvalidParameterError,
    StrOptions,
    make_constraint,
    validate_parameter_constraints,
)

__all__ = ["HyperparameterError", "check_hyperparameters", "describe_hyperparameters"]


class HyperparameterError(ValueError):
    """A hyper-parameter value a model refuses.

    Attributes:
        name: the hyper-parameter.
        reason: why its value is refused.
    """

    def __init__(self, name: str, reason: str):
        super().__init__(f"{name}: {reason}")
        self.name = name
        self.reason = reason


def _constraints(cls) -> dict[str, list]:
    return dict(getattr(cls, "_parameter_constraints", {}))


def _numeric(constraints: list) -> bool:
    return any(isinstance(c, Interval) for c in constraints)


def check_hyperparameters(cls, params: Mapping[str, Any]) -> dict[str, Any]:
    """Check hyper-parameter values against a model class's constraints.

    Args:
        cls: a :class:`~learning.models.base.ConstraintModel` subclass.
        params: name -> value, as a request gives them (JSON types).

    Returns:
        ``params`` as a plain dict, unchanged.

    Raises:
        HyperparameterError: an unknown name, or a value its constraints refuse
            (the first one found, named).
    """
    known = set(cls().get_params())
    constraints = _constraints(cls)
    for name, value in params.items():
        if name not in known:
            raise HyperparameterError(name, f"not a hyper-parameter of {cls.kind}")
        allowed = constraints.get(name)
        if allowed is None:
            continue
        if isinstance(value, bool) and _numeric(allowed) and "boolean" not in allowed:
            raise HyperparameterError(name, f"must be a number, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise HyperparameterError(name, f"must be finite, got {value!r}")
        try:
            validate_parameter_constraints(
                {name: allowed}, {name: value}, caller_name=type(cls()).__name__
            )
        except InvalidParameterError as exc:
            # scikit-learn's message: "The 'n' parameter of X must be ... Got -3 instead."
            reason = str(exc).split(" must ", 1)[-1].removesuffix(".")
            raise HyperparameterError(name, f"must {reason}") from None
    return dict(params)


def _docs(cls) -> dict[str, str]:
    """The ``Args:`` entries of the class docstring, one line each."""
    doc = inspect.getdoc(cls) or ""
    out: dict[str, str] = {}
    section, name = False, None
    for line in doc.splitlines():
        if line.strip() == "Args:":
            section = True
            continue
        if not section:
            continue
        if line and not line.startswith(" "):
            break
        m = re.match(r"^    (\w+): (.*)$", line)
        if m:
            name = m.group(1)
            out[name] = m.group(2).strip()
        elif name and line.strip():
            out[name] += " " + line.strip()
    return out


def _describe(constraint) -> dict[str, Any]:
    if isinstance(constraint, Interval):
        kind = "integer" if constraint.type is Integral else "real"
        return {
            "type": kind,
            "low": constraint.left,
            "high": constraint.right,
            "closed": constraint.closed,
        }
    if isinstance(constraint, StrOptions):
        return {"type": "choice", "options": sorted(constraint.options)}
    if constraint == "boolean":
        return {"type": "boolean"}
    if constraint == "random_state":
        return {"type": "integer", "low": 0, "high": 2**32 - 1, "closed": "both"}
    return {"type": str(make_constraint(constraint))}


def describe_hyperparameters(cls, defaults: Mapping[str, Any] | None = None) -> list[dict]:
    """Describe a model class's hyper-parameters, for a form.

    Args:
        cls: a :class:`~learning.models.base.ConstraintModel` subclass.
        defaults: values to show instead of the class defaults (the studio's presets).

    Returns:
        One dict per hyper-parameter, in constructor order: ``name``, ``default``,
        ``type`` (``integer``, ``real``, ``boolean``, ``choice``), ``low``/``high``/
        ``closed`` for numbers, ``options`` for choices, ``nullable``, and
        ``description`` (the docstring's entry).
    """
    defaults = dict(defaults or {})
    constraints = _constraints(cls)
    docs = _docs(cls)
    out = []
    params = cls().get_params()
    order = [n for n in inspect.signature(cls.__init__).parameters if n in params]
    for name in order:
        value = params[name]
        allowed = constraints.get(name, [])
        main = next((c for c in allowed if c is not None), None)
        entry = {"name": name, "default": defaults.get(name, value)}
        entry.update(_describe(main) if main is not None else {"type": "any"})
        entry["nullable"] = None in allowed or main == "random_state"
        entry["description"] = docs.get(name, "")
        out.append(entry)
    return out
