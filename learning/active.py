"""Where to teach next: a map of predictive uncertainty over the context space (thesis 7.2).

The context space of a schema is covered by a grid: every real variable on
``n_grid`` equally spaced values within its range, every combination of categories
enumerated. Each cell gets a variance, and the cells of largest variance are the
suggested contexts to demonstrate next. Two criteria:

- ``"predictive"``: the model's own predicted variance of the constraints, the
  collapsed conditional covariance of GMR (4.9) or the predictive covariance of
  the ProMP (4.12), averaged over the motion and the position variables (m²).
  It is what the priorities are made of: large where the demonstrations of a
  context disagree. That is the spread of the teacher's motions (aleatoric); it
  is also large where components of different contexts mix.
- ``"epistemic"`` (default): the posterior variance of the mean motion as a
  function of the context, i.e. of a Gaussian process over κ with the model's
  own context metric and kernel bandwidth (``context_reg + reg_covar``, the
  κ-variance with which the model lets neighbouring contexts share their
  components), scaled by how much the demonstrated contexts' mean motions differ
  (m²). A demonstration in a context reduces exactly this uncertainty around it,
  whatever the spread of the teacher's hand, and it grows with the distance to
  the demonstrated contexts in the directions of κ that change the motion
  (for GMR's relevance metric an entry without effect does not count; one the
  demonstrations never varied does, since no evidence of an effect is not
  evidence of none). Picking its maximum is the greedy rule of uncertainty
  sampling for a Gaussian process, which for a stationary kernel approximates
  the reduction of the variance integrated over the context space.
- ``"coverage"`` (default): the predictive variance where the demonstrated
  combinations of categories reach, and the predictive variance plus a prior
  variance (at least the largest predictive variance of the map) at a combination
  of categories never demonstrated, so that those rank first (m²). Between two
  categories there is nothing to interpolate: a model can only answer an untaught
  combination with the components of other combinations, and its own variance
  there measures how much those disagree, not how wrong they are. Once every
  combination is taught, the largest predictive variance marks where the
  components of different contexts mix, which is where a reproduction blends
  distinct motions.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .context import ContextSchema
from .models.base import ConstraintModel, pose_quantities
from .models.context_metric import IRRELEVANT_SCALE
from .preprocessing import TrajectorySet

__all__ = [
    "CRITERIA",
    "Suggestion",
    "UncertaintyMap",
    "context_grid",
    "coverage_variance",
    "epistemic_variance",
    "integrated_variance_reduction",
    "schema_metric",
    "predictive_variance",
    "uncertainty_map",
]

CRITERIA = ("coverage", "epistemic", "predictive")
#: nugget of the Gaussian process over κ, relative to its signal variance: a
#: demonstrated context's mean motion is known up to the teacher's spread
NUGGET = 0.05
#: at most this many grid cells (``n_grid`` shrinks when many real variables)
MAX_CELLS = 4000


@dataclass(frozen=True)
class Suggestion:
    """A context to demonstrate next.

    Attributes:
        rank: 1 for the most uncertain context.
        context: the context values.
        variance: the criterion's variance there (m²).
        predictive_variance: the model's predicted position variance there (m²,
            :func:`predictive_variance`); ``None`` where the map did not compute it.
    """

    rank: int
    context: dict[str, Any]
    variance: float
    predictive_variance: float | None = None


@dataclass
class UncertaintyMap:
    """The variance of one criterion on a grid over the context space.

    Attributes:
        criterion: one of :data:`CRITERIA`.
        real_axes: grid values per real variable, in schema order.
        categories: the enumerated category combinations (one dict per combination).
        variance: shape ``(len(categories), *[len(v) for v in real_axes.values()])`` (m²).
        predictive: the model's predictive variance on the same grid (m²), where the
            criterion computed it (``"coverage"``, ``"predictive"``).
    """

    criterion: str
    real_axes: dict[str, list[float]]
    categories: list[dict[str, str]]
    variance: np.ndarray
    predictive: np.ndarray | None = None

    def context(self, index: tuple[int, ...]) -> dict[str, Any]:
        """Return the context values of cell ``index`` = (category combination, real indices…)."""
        out: dict[str, Any] = dict(self.categories[index[0]])
        for (name, values), i in zip(self.real_axes.items(), index[1:], strict=True):
            out[name] = float(values[i])
        return out

    def suggestions(
        self, n: int = 5, exclude: Sequence[Mapping[str, Any]] = ()
    ) -> list[Suggestion]:
        """Return the ``n`` cells of largest variance, most uncertain first.

        Args:
            n: number of suggestions.
            exclude: contexts not to suggest (e.g. the demonstrated ones); a cell is
                excluded when its categories match and its reals are within 1e-9.
        """
        if n < 1:
            raise ValueError(f"n: need at least one suggestion, got {n}")
        order = np.argsort(-self.variance, axis=None, kind="stable")
        out: list[Suggestion] = []
        for flat in order:
            idx = np.unravel_index(flat, self.variance.shape)
            ctx = self.context(tuple(int(i) for i in idx))
            if any(_same(ctx, e) for e in exclude):
                continue
            pred = None if self.predictive is None else float(self.predictive[idx])
            out.append(Suggestion(len(out) + 1, ctx, float(self.variance[idx]), pred))
            if len(out) == n:
                break
        return out

    def slice_2d(self, category: int = 0) -> tuple[np.ndarray, list[str]]:
        """Return a heat map over the first one or two real variables for one category.

        Further real variables are maximized out (the map shows the largest variance
        over them). Returns ``(map (n1, n2) or (1, n1), axis names)``.
        """
        v = self.variance[category]
        names = list(self.real_axes)
        while v.ndim > 2:
            v = v.max(axis=-1)
        if v.ndim == 0:
            return v.reshape(1, 1), []
        if v.ndim == 1:
            return v[None, :], names[:1]
        return v, names[:2]


def _same(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    for k, va in a.items():
        vb = b.get(k)
        if isinstance(va, str) or isinstance(vb, str):
            if str(va) != str(vb):
                return False
        elif vb is None or abs(float(va) - float(vb)) > 1e-9:
            return False
    return True


def context_grid(
    schema: ContextSchema,
    n_grid: int = 11,
    ranges: Mapping[str, tuple[float, float]] | None = None,
) -> tuple[dict[str, list[float]], list[dict[str, str]]]:
    """Return the grid of real values and the enumerated category combinations.

    Args:
        schema: the context schema.
        n_grid: values per real variable (fewer if the grid would exceed ``MAX_CELLS``).
        ranges: bounds of real variables without a range in the schema.

    Raises:
        ValueError: a real variable has no range; ``n_grid < 2``.
    """
    if n_grid < 2:
        raise ValueError(f"n_grid: need at least 2 values per real variable, got {n_grid}")
    ranges = dict(ranges or {})
    reals = [v for v in schema.variables if v.kind == "real"]
    cats = [v for v in schema.variables if v.kind == "categorical"]
    combos = [
        dict(zip([v.name for v in cats], vals, strict=True))
        for vals in itertools.product(*[v.categories for v in cats])
    ]
    while reals and len(combos) * n_grid ** len(reals) > MAX_CELLS and n_grid > 2:
        n_grid -= 1
    axes: dict[str, list[float]] = {}
    for v in reals:
        rng = v.range if v.range is not None else ranges.get(v.name)
        if rng is None:
            raise ValueError(f"context {v.name!r}: a real variable needs a range for the grid")
        axes[v.name] = np.linspace(float(rng[0]), float(rng[1]), n_grid).tolist()
    return axes, combos


def _position_mask(m: int) -> np.ndarray:
    q = pose_quantities(m)
    return np.ones(m, dtype=bool) if q is None else q == 0


def predictive_variance(model: ConstraintModel, context: Mapping[str, Any] | np.ndarray) -> float:
    """Return the model's predicted position variance for a context (m²).

    The mean over the reproduced motion (from the model's predicted start) and over
    the position variables of ``Reproduction.variance``: GMR's collapsed conditional
    variance (4.9), the ProMP's predictive variance (4.12).
    """
    rep = model.reproduce(context)
    return float(rep.variance[:, _position_mask(rep.variance.shape[1])].mean())


def _scaler(mean: np.ndarray, scale: np.ndarray, train_kappa: np.ndarray):
    """Return κ → scaled κ; an entry the training contexts never varied gets a relevant scale.

    The model's metric calls an entry irrelevant when the demonstrations show no
    effect of it (relevance metric), and an entry that never changed shows none: but
    for where to teach next no evidence is not evidence of no effect. Such entries
    get the median scale of the entries found relevant (z-score: unit scale).
    """
    scale = np.array(scale, dtype=float)
    never = np.ptp(train_kappa, axis=0) < 1e-12 if len(train_kappa) else np.ones(len(scale), bool)
    relevant = (scale < 0.1 * IRRELEVANT_SCALE) & ~never
    scale[never] = float(np.median(scale[relevant])) if relevant.any() else 1.0
    return lambda k: (np.asarray(k, dtype=float) - mean) / scale


def _metric_parts(model: ConstraintModel, train_kappa: np.ndarray) -> list[tuple[Any, float, Any]]:
    """Return ``(scaler(κ) -> z, kernel bandwidth², columns)`` per independent block."""
    parts = getattr(model, "parts_", None) or ([model] if hasattr(model, "layout_") else None)
    if parts:  # GMR: one mixture per frame pair, or one over all variables
        out = []
        for b, p in enumerate(parts):
            idx = p.layout_["kappa"]
            cols = slice(6 * b, 6 * b + 6) if len(parts) > 1 else slice(None)
            scaler = _scaler(p.mean_[idx], p.scale_[idx], train_kappa)
            out.append((scaler, float(p.context_reg + p.reg_covar), cols))
        return out
    if hasattr(model, "mixture_") and hasattr(model, "scale_"):  # ProMP: z-scored κ
        c = model.context_dim_
        scaler = _scaler(model.mean_[:c], model.scale_[:c], train_kappa)
        return [(scaler, float(model.context_reg + model.reg_covar), slice(None))]
    raise ValueError(f"model: no context metric known for {type(model).__name__}")


def _gp_variance(z_train: np.ndarray, z_query: np.ndarray, bandwidth2: float) -> np.ndarray:
    """Posterior variance of a unit GP with kernel exp(−d²/(2h²)) and nugget NUGGET."""

    def kernel(a, b):
        d2 = np.sum((a[:, None, :] - b[None, :, :]) ** 2, axis=-1)
        return np.exp(-0.5 * d2 / bandwidth2)

    k_tt = kernel(z_train, z_train) + NUGGET * np.eye(len(z_train))
    k_qt = kernel(z_query, z_train)
    sol = np.linalg.solve(k_tt, k_qt.T)
    return np.maximum(1.0 - np.einsum("qt,tq->q", k_qt, sol), 0.0)


def _gp_covariance(
    z_train: np.ndarray, z_a: np.ndarray, z_b: np.ndarray, bandwidth2: float
) -> np.ndarray:
    """Posterior covariance between query sets of a unit GP (the kernel of :func:`_gp_variance`)."""

    def kernel(a, b):
        d2 = np.sum((a[:, None, :] - b[None, :, :]) ** 2, axis=-1)
        return np.exp(-0.5 * d2 / bandwidth2)

    k_tt = kernel(z_train, z_train) + NUGGET * np.eye(len(z_train))
    k_at, k_bt = kernel(z_a, z_train), kernel(z_b, z_train)
    return kernel(z_a, z_b) - k_at @ np.linalg.solve(k_tt, k_bt.T)


def schema_metric(schema: ContextSchema, data: TrajectorySet | None = None) -> np.ndarray:
    """Return the scale of every κ entry in the schema's own metric.

    A real variable is measured in units of its range (the schema's, else the
    demonstrated one, else 1); a categorical variable's one-hot entries as they are
    (table 4.1), so two different categories are √2 apart: further than the two
    ends of a real variable's range, since between categories there is nothing to
    interpolate.
    """
    scale = np.ones(schema.dim)
    i = 0
    for v in schema.variables:
        if v.kind == "real":
            rng = v.range
            if rng is None and data is not None and data.contexts:
                vals = [float(c[v.name]) for c in data.contexts]
                rng = (min(vals), max(vals))
            width = float(rng[1] - rng[0]) if rng is not None else 0.0
            scale[i] = width if width > 0 else 1.0
        i += v.width
    return scale


def _parts(
    model: ConstraintModel,
    train: np.ndarray,
    data: TrajectorySet,
    schema: ContextSchema | None,
) -> list[tuple[Any, float, Any]]:
    """The blocks of :func:`_metric_parts`, in the schema's metric when one is given."""
    parts = _metric_parts(model, train)
    if schema is None:
        return parts
    scale = schema_metric(schema, data)
    return [(lambda k, s=scale: np.asarray(k, dtype=float) / s, h2, c) for _, h2, c in parts]


def _taught_contexts(data: TrajectorySet) -> np.ndarray:
    """The encoded κ of each demonstrated context, shape (K, C)."""
    return np.array([data.kappa[g[0]] for g in data.context_groups()])


def _position_blocks(model, data: TrajectorySet, train: np.ndarray, schema):
    """Per block of variables of :func:`_parts`: what the variance criteria weigh it by.

    Yields ``(scaler, h2, n, signal, z_train)``: the block's context metric, its GP
    length scale (floored), its number of position variables, the variance across the
    demonstrated contexts of their mean trajectories on those variables (m²) and the
    scaled taught contexts.
    """
    groups = data.context_groups()
    means = np.array([data.x[g].mean(axis=0) for g in groups])  # (K, S, M)
    pos = _position_mask(means.shape[2])
    for scaler, h2, cols in _parts(model, train, data, schema):
        sel = np.zeros(means.shape[2], dtype=bool)
        sel[cols] = True
        sel &= pos
        signal = float(means[:, :, sel].var(axis=0).mean()) if len(groups) > 1 else 0.0
        z_train = np.array([scaler(k) for k in train])
        yield scaler, max(h2, 1e-12), int(sel.sum()), signal, z_train


def integrated_variance_reduction(
    model: ConstraintModel,
    data: TrajectorySet,
    candidates: np.ndarray,
    reference: np.ndarray | None = None,
    schema: ContextSchema | None = None,
) -> np.ndarray:
    """Return how much teaching each candidate context lowers the summed epistemic variance (m²).

    The look-ahead of :func:`epistemic_variance`: demonstrating at a candidate ``c``
    (observed up to the nugget) lowers the posterior variance of the mean motion at
    every reference context ``r`` by ``C(r, c)² / (C(c, c) + nugget)``, ``C`` the
    GP's posterior covariance in the model's metric; the sum over the references,
    scaled per block as the variance is, is the expected reduction of the
    variance integrated over the context space. Unlike the largest variance it
    prefers a context that informs many others over an isolated corner of the space.

    Args:
        model: a fitted GMR or ProMP model.
        data: the demonstrations it was fitted on.
        candidates: encoded contexts that could be taught, shape (Q, C).
        reference: encoded contexts the variance is integrated over (default: the
            candidates and the demonstrated contexts).
        schema: compare contexts in this schema's metric (:func:`schema_metric`)
            instead of the model's. The model's metric is learned from the taught
            contexts: with a few of them it confounds the variables that varied
            together and can call every untaught context equally unknown, which
            leaves nothing to rank by; the look-ahead is about contexts not taught.
    """
    candidates = np.atleast_2d(np.asarray(candidates, dtype=float))
    train = _taught_contexts(data)
    reference = (
        np.vstack([candidates, train])
        if reference is None
        else np.atleast_2d(np.asarray(reference, dtype=float))
    )
    total = np.zeros(len(candidates))
    count = 0
    for scaler, h2, n, signal, z_train in _position_blocks(model, data, train, schema):
        z_cand = np.array([scaler(k) for k in candidates])
        z_ref = np.array([scaler(k) for k in reference])
        cross = _gp_covariance(z_train, z_ref, z_cand, h2)  # (R, Q)
        own = np.maximum(np.diag(_gp_covariance(z_train, z_cand, z_cand, h2)), 0.0)
        gain = np.sum(cross**2, axis=0) / (own + NUGGET)
        total += n * signal * gain
        count += n
    return total / max(count, 1)


def epistemic_variance(
    model: ConstraintModel,
    data: TrajectorySet,
    kappa: np.ndarray,
    schema: ContextSchema | None = None,
) -> np.ndarray:
    """Return the posterior variance of the mean motion at encoded contexts ``kappa`` (m²).

    For every block of variables the model compares contexts with its own metric
    (one per frame pair for a pair-factorized GMR), a Gaussian process over the
    scaled κ of the demonstrated contexts gives the unit posterior variance at the
    query; it is scaled by the variance, across the demonstrated contexts, of their
    mean trajectories (position variables of the block, averaged over the motion),
    and the blocks are averaged over their position variables.

    Args:
        model: a fitted GMR or ProMP model.
        data: the demonstrations it was fitted on.
        kappa: encoded query contexts, shape (Q, C).
        schema: compare contexts in this schema's metric (:func:`schema_metric`)
            instead of the model's (see :func:`integrated_variance_reduction`).
    """
    kappa = np.atleast_2d(np.asarray(kappa, dtype=float))
    train = _taught_contexts(data)
    total = np.zeros(len(kappa))
    count = 0
    for scaler, h2, n, signal, z_train in _position_blocks(model, data, train, schema):
        z_query = np.array([scaler(k) for k in kappa])
        total += n * signal * _gp_variance(z_train, z_query, h2)
        count += n
    return total / max(count, 1)


def _category_key(schema: ContextSchema, kappa: np.ndarray) -> tuple[str, ...]:
    """The combination of categories of an encoded context."""
    ctx = schema.decode(kappa)
    return tuple(str(ctx[v.name]) for v in schema.variables if v.kind == "categorical")


def coverage_variance(
    model: ConstraintModel,
    data: TrajectorySet,
    kappa: np.ndarray,
    schema: ContextSchema,
    predictive: np.ndarray | None = None,
) -> np.ndarray:
    """Return the predictive variance, raised where a category combination was never taught (m²).

    At a context whose combination of categories some demonstration has, the value
    is :func:`predictive_variance`; at any other it is that plus a prior variance:
    the variance across the demonstrated contexts of their mean trajectories
    (position variables, averaged over the motion; what :func:`epistemic_variance`
    tends to far from every demonstrated context), and at least the largest
    predictive variance among the queries, so that untaught combinations rank first.

    Args:
        model: a fitted model.
        data: the demonstrations it was fitted on.
        kappa: encoded query contexts, shape (Q, C).
        schema: the context schema (which entries of κ are categories).
        predictive: the predictive variance at ``kappa`` if already computed (m²).
    """
    kappa = np.atleast_2d(np.asarray(kappa, dtype=float))
    if predictive is None:
        predictive = np.array([predictive_variance(model, k) for k in kappa])
    predictive = np.asarray(predictive, dtype=float)
    groups = data.context_groups()
    taught = {_category_key(schema, data.kappa[g[0]]) for g in groups}
    untaught = np.array([_category_key(schema, k) not in taught for k in kappa])
    means = np.array([data.x[g].mean(axis=0) for g in groups])  # (K, S, M)
    pos = _position_mask(means.shape[2])
    signal = float(means[:, :, pos].var(axis=0).mean()) if len(groups) > 1 else 0.0
    prior = max(signal, float(predictive.max(initial=0.0)))
    return predictive + prior * untaught


def uncertainty_map(
    model: ConstraintModel,
    schema: ContextSchema,
    criterion: str = "coverage",
    data: TrajectorySet | None = None,
    n_grid: int = 11,
) -> UncertaintyMap:
    """Return the uncertainty map of a fitted model over the whole context space.

    Args:
        model: fitted model (GMR or ProMP; ``predictive`` works with any model).
        schema: the context schema (ranges of the real variables).
        criterion: one of :data:`CRITERIA`.
        data: the training demonstrations (needed by ``"epistemic"`` and
            ``"coverage"``; also the ranges of real variables the schema gives none for).
        n_grid: grid values per real variable.

    Raises:
        ValueError: unknown criterion; ``"epistemic"`` or ``"coverage"`` without data.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion: must be one of {CRITERIA}, got {criterion!r}")
    ranges = {}
    if data is not None and data.contexts:
        for v in schema.variables:
            if v.kind == "real":
                vals = [float(c[v.name]) for c in data.contexts]
                ranges[v.name] = (min(vals), max(vals))
    axes, combos = context_grid(schema, n_grid, ranges)
    shape = (len(combos), *[len(v) for v in axes.values()])
    cells = [
        {**combos[idx[0]], **{n: axes[n][i] for n, i in zip(axes, idx[1:], strict=True)}}
        for idx in np.ndindex(*shape)
    ]
    if criterion != "predictive" and data is None:
        raise ValueError(f"data: the {criterion} criterion needs the training demonstrations")
    kappa = schema.encode_many(cells)
    pred = None
    if criterion != "epistemic":
        pred = np.array([predictive_variance(model, k) for k in kappa])
    if criterion == "epistemic":
        var = epistemic_variance(model, data, kappa)
    elif criterion == "coverage":
        var = coverage_variance(model, data, kappa, schema, predictive=pred)
    else:
        var = pred
    pred = None if pred is None else pred.reshape(shape)
    return UncertaintyMap(criterion, axes, combos, var.reshape(shape), pred)
