"""Abstract base of the constraint/priority models and their results."""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from sklearn.base import BaseEstimator, clone

from ..context import ContextSchema
from ..demonstration import Demonstration
from ..preprocessing import TrajectorySet, prepare


class Reproduction(NamedTuple):
    """Task constraints and soft priorities reproduced for one context.

    Attributes:
        t: time of each sample in the units of the model (normalized time for
            models fitted on demonstrations), shape (n+1,).
        x: constraint poses, shape (n+1, M) (m, rad).
        v: constraint velocities dx/dt, shape (n+1, M).
        priorities: soft task priorities in [0, 1] (4.10), shape (n+1, M).
        variance: pose variances σ_j² the priorities come from, shape (n+1, M).
        goal: the goal pose the reproduction converges to, shape (M,).
        reached: first sample index at the goal (Algorithm 1's stop), -1 if never.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    priorities: np.ndarray
    variance: np.ndarray
    goal: np.ndarray
    reached: int = -1


#: physical quantities of the variables of a pose vector ``[p, r]*P``
POSITION, ROTATION = 0, 1


def pose_quantities(m: int) -> np.ndarray | None:
    """Return the quantity of each variable of a pose vector ``[p (m), r (rad)]*P``.

    Args:
        m: number of variables.

    Returns:
        ``POSITION`` or ``ROTATION`` per variable, shape (m,); ``None`` when ``m`` is
        not a multiple of 6 (not a pose layout: every variable is one quantity).
    """
    if m <= 0 or m % 6:
        return None
    return np.tile(np.repeat([POSITION, ROTATION], 3), m // 6)


def reference_variance(
    variances: Sequence[np.ndarray] | np.ndarray, quantities: np.ndarray | None = None
) -> np.ndarray:
    """Return ``σ̄²`` of (4.10) per variable: the largest variance of its quantity.

    Args:
        variances: one or several variance arrays of shape (n, M) (e.g. the
            reproductions of every context one model is compared in), or (M,).
        quantities: quantity label per variable (see :func:`pose_quantities`);
            ``None``: one quantity for all.

    Returns:
        Shape (M,): for each variable the maximum over all samples, arrays and the
        variables of the same quantity.
    """
    arrays = [variances] if isinstance(variances, np.ndarray) else list(variances)
    if not arrays:
        raise ValueError("variances: need at least one array")
    m = np.asarray(arrays[0]).shape[-1]
    top = np.zeros(m)
    for a in arrays:
        a = np.asarray(a, dtype=float).reshape(-1, m)
        if a.shape[-1] != m:
            raise ValueError(f"variances: every array needs {m} variables, got {a.shape[-1]}")
        top = np.maximum(top, np.maximum(a, 0.0).max(axis=0, initial=0.0))
    if quantities is None:
        return np.full(m, top.max(initial=0.0))
    quantities = np.asarray(quantities)
    if quantities.shape != (m,):
        raise ValueError(f"quantities: expected {m} labels, got shape {quantities.shape}")
    out = np.empty(m)
    for q in np.unique(quantities):
        sel = quantities == q
        out[sel] = top[sel].max()
    return out


def priorities_from_variance(
    variance: np.ndarray,
    quantities: np.ndarray | None = None,
    per_sample: bool = False,
    reference: np.ndarray | float | None = None,
) -> np.ndarray:
    """Return soft priorities ``w_j = 1 − σ_j² / σ̄²`` (4.10).

    ``σ̄²`` is the largest variance over the constraint variables. A variance in m²
    and one in rad² are not comparable (in cm² the positions would win, in m² the
    rotations), so with ``quantities`` the maximum is taken among the variables of
    the same physical quantity: positions are weighed against positions and
    rotations against rotations, and the priorities do not depend on the units.

    Args:
        variance: variances σ_j², shape (M,) or (n, M).
        quantities: quantity label per variable (:func:`pose_quantities` for pose
            vectors); ``None``: all variables are one quantity.
        per_sample: normalize each row by its own maximum; by default ``σ̄²`` is the
            maximum over the whole array (all samples), which keeps priorities of
            different time steps comparable (fig. 4.9a).
        reference: ``σ̄²`` given instead (scalar or per variable, e.g. from
            :func:`reference_variance` over several contexts, so that priorities of
            different contexts are comparable, fig. 4.9b/c); larger variances give 0.

    Returns:
        Priorities in [0, 1], same shape; 1 where the reference variance is zero.
    """
    variance = np.maximum(np.asarray(variance, dtype=float), 0.0)
    m = variance.shape[-1]
    if reference is not None:
        top = np.broadcast_to(np.asarray(reference, dtype=float), (m,))
        if not np.all(np.isfinite(top)) or np.any(top < 0):
            raise ValueError("reference: variances must be finite and >= 0")
    elif per_sample:
        labels = np.zeros(m, dtype=int) if quantities is None else np.asarray(quantities)
        top = np.empty_like(variance)
        for q in np.unique(labels):
            sel = labels == q
            top[..., sel] = variance[..., sel].max(axis=-1, keepdims=True)
    else:
        top = reference_variance(variance, quantities)
    safe = np.where(top > 0, top, 1.0)
    return np.where(top > 0, np.clip(1.0 - variance / safe, 0.0, 1.0), 1.0)


def path_reproduction(t: np.ndarray, x: np.ndarray, variance: np.ndarray) -> Reproduction:
    """Return the reproduction that follows the path ``x(t)`` to its last sample.

    For models that give a whole path at once rather than by integrating a
    velocity: the velocities are its finite differences, the priorities come from
    ``variance`` (4.10, positions and rotations weighed apart) and the goal is the
    last pose, reached at the last sample.

    Args:
        t: sample times, shape (n+1,).
        x: poses, shape (n+1, M) (m, rad).
        variance: their variances σ_j², shape (n+1, M).
    """
    return Reproduction(
        t=t,
        x=x,
        v=np.gradient(x, t, axis=0),
        priorities=priorities_from_variance(variance, pose_quantities(variance.shape[-1])),
        variance=variance,
        goal=x[-1].copy(),
        reached=len(t) - 1,
    )


class ConstraintModel(BaseEstimator, abc.ABC):
    """A model of task constraints and priorities learned from demonstrations.

    A scikit-learn estimator: subclasses keep hyper-parameters as constructor
    arguments (``get_params``/``set_params``, :func:`sklearn.base.clone`) and put
    fitted state in attributes ending in ``_``.
    """

    #: name used in model files and the studio.
    kind: str = ""

    def clone(self) -> ConstraintModel:
        """Return an unfitted copy with the same hyper-parameters (:func:`sklearn.base.clone`)."""
        return clone(self)

    def fit(
        self,
        demos: Sequence[Demonstration] | TrajectorySet,
        schema: ContextSchema | None = None,
        n_samples: int = 200,
    ) -> ConstraintModel:
        """Preprocess demonstrations (or take a :class:`TrajectorySet`) and fit; return self."""
        data = demos if isinstance(demos, TrajectorySet) else prepare(demos, schema, n_samples)
        self.schema_ = schema or ContextSchema()
        self.names_ = list(data.names)
        return self.fit_set(data)

    @abc.abstractmethod
    def fit_set(self, data: TrajectorySet) -> ConstraintModel:
        """Fit on preprocessed demonstrations; return self."""

    @abc.abstractmethod
    def reproduce(
        self, context: Mapping[str, Any] | np.ndarray | None = None, x0: np.ndarray | None = None
    ) -> Reproduction:
        """Reproduce the constraints and priorities for a context from start ``x0``."""

    def encode_context(self, context: Mapping[str, Any] | np.ndarray | None) -> np.ndarray:
        """Return κ for a context given as values (dict) or already encoded."""
        schema = getattr(self, "schema_", None) or ContextSchema()
        dim = self.context_dim_
        if context is None:
            if dim:
                raise ValueError(f"context: the model needs a context of dimension {dim}")
            return np.zeros(0)
        if isinstance(context, Mapping):
            if schema.dim != dim:
                raise ValueError("context: the model was fitted on arrays; pass an encoded vector")
            return schema.encode(context)
        kappa = np.asarray(context, dtype=float).reshape(-1)
        if kappa.shape != (dim,):
            raise ValueError(f"context: expected {dim} encoded values, got {kappa.shape[0]}")
        if not np.all(np.isfinite(kappa)):
            raise ValueError("context: values must be finite")
        return kappa

    def _check_fitted(self) -> None:
        if not hasattr(self, "context_dim_"):
            raise RuntimeError(f"{type(self).__name__} is not fitted; call fit first")


def ridge_fit(inputs: np.ndarray, targets: np.ndarray, alpha: float = 1e-6) -> np.ndarray:
    """Return ``B`` of the ridge regression ``targets ≈ [1, inputs] B`` (intercept unpenalized).

    Args:
        inputs: (N, C) regressors.
        targets: (N, n) targets.
        alpha: ridge penalty on the slopes.
    """
    n, c = inputs.shape
    design = np.hstack([np.ones((n, 1)), inputs])
    penalty = alpha * np.eye(c + 1)
    penalty[0, 0] = 0.0
    return np.linalg.solve(design.T @ design + penalty, design.T @ targets)


def ridge_predict(coef: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Evaluate :func:`ridge_fit` coefficients at ``inputs`` (C,) or (N, C)."""
    inputs = np.asarray(inputs, dtype=float)
    return coef[0] + inputs @ coef[1:]
