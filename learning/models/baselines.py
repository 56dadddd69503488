"""Baselines for the comparisons of section 4.5.4 (fig. 4.10) and fig. 4.8b.

- :class:`FixedPriorities`: the constraints of a base model with every priority
  set to a constant (``w = 1``, "manually selected" in 4.5.4).
- :class:`StrictHierarchyFusion`: Silvério et al. 2019 as used in 4.5.4: the
  candidate strict hierarchies are all orderings of the P constraints (frame
  pairs); each hierarchy gets a time-varying weight from the demonstration
  variance of its constraints, and the controller fuses the joint velocities of
  the hierarchies with these weights.
- :class:`RegressorPolicy`: scikit-learn regressors on ``(t, κ) → x`` (GBR, RFR,
  DTR, GPR, SVR, MLP); they give no variance except GPR, so their priorities are 1
  (GPR: 4.10 on its predictive variance).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
from sklearn.base import clone

from ..preprocessing import TrajectorySet
from .base import ConstraintModel, Reproduction, path_reproduction
from .promp import ProMPPolicy


class FixedPriorities(ConstraintModel):
    """A base model's constraints with constant priorities (4.5.4 ii).

    Args:
        base: the model that reproduces the constraints (default ``ProMPPolicy()``).
        value: the priority of every variable, in [0, 1].
    """

    kind = "fixed"

    def __init__(self, base: ConstraintModel | None = None, value: float = 1.0):
        self.base = base
        self.value = value

    def fit_set(self, data: TrajectorySet) -> FixedPriorities:
        """Fit the base model; return self."""
        if not 0.0 <= float(self.value) <= 1.0:
            raise ValueError(f"value: priority must lie in [0, 1], got {self.value}")
        base = clone(self.base) if self.base is not None else ProMPPolicy()
        base.schema_ = getattr(self, "schema_", None)
        base.names_ = list(data.names)
        self.base_ = base.fit_set(data)
        self.context_dim_ = self.base_.context_dim_
        return self

    def reproduce(self, context=None, x0=None) -> Reproduction:
        """Return the base reproduction with all priorities equal to ``value``."""
        self._check_fitted()
        rep = self.base_.reproduce(context, x0)
        return rep._replace(priorities=np.full_like(rep.x, float(self.value)))


class HierarchyReproduction(NamedTuple):
    """Reproduction of :class:`StrictHierarchyFusion`.

    Attributes:
        reproduction: constraints of the base model; ``priorities`` holds, per
            variable, the fused weight of the hierarchies that put its constraint
            on the top level.
        hierarchies: candidate orderings of the constraint indices, shape (H, P).
        weights: fusion weight of each hierarchy over time, shape (n, H), rows sum to 1.
    """

    reproduction: Reproduction
    hierarchies: np.ndarray
    weights: np.ndarray


class StrictHierarchyFusion(ConstraintModel):
    """Fusion of candidate strict hierarchies weighted by demonstration variance [Sil+19].

    A hierarchy ``h = (c_1, …, c_P)`` (highest level first) is the more relevant the
    less its upper levels vary in the demonstrations: its cost is
    ``J_h(t) = Σ_l γ^(l−1) σ²_{c_l}(t)``, with ``σ²_c`` the mean reproduction variance
    of the six variables of constraint ``c`` and ``γ`` the level discount, and its
    weight ``α_h(t) ∝ 1/J_h(t)`` (normalized over hierarchies). The WBC then runs
    each hierarchy and sums their joint velocities weighted by ``α_h``.

    Args:
        base: model providing constraints and variances (default ``ProMPPolicy()``).
        discount: γ in (0, 1], weight of a level relative to the one above it.
        max_constraints: refuse more constraints than this (P! hierarchies).
    """

    kind = "strict_fusion"

    def __init__(
        self, base: ConstraintModel | None = None, discount: float = 0.5, max_constraints: int = 6
    ):
        self.base = base
        self.discount = discount
        self.max_constraints = max_constraints

    def fit_set(self, data: TrajectorySet) -> StrictHierarchyFusion:
        """Fit the base model and enumerate the hierarchies; return self."""
        m = data.x.shape[2]
        if m % 6:
            raise ValueError(f"data: constraint variables must come in blocks of 6, got {m}")
        p = m // 6
        if p > self.max_constraints:
            raise ValueError(
                f"data: {p} constraints give {p}! hierarchies; max_constraints is "
                f"{self.max_constraints}"
            )
        if not 0.0 < float(self.discount) <= 1.0:
            raise ValueError(f"discount: must lie in (0, 1], got {self.discount}")
        base = clone(self.base) if self.base is not None else ProMPPolicy()
        base.schema_ = getattr(self, "schema_", None)
        base.names_ = list(data.names)
        self.base_ = base.fit_set(data)
        self.hierarchies_ = np.array(list(itertools.permutations(range(p))), dtype=int)
        self.context_dim_ = self.base_.context_dim_
        return self

    def hierarchy_weights(self, variance: np.ndarray) -> np.ndarray:
        """Return α_h(t), shape (n, H), for variances of shape (n, 6P)."""
        n, m = variance.shape
        per_constraint = variance.reshape(n, m // 6, 6).mean(axis=2)
        levels = float(self.discount) ** np.arange(self.hierarchies_.shape[1])
        cost = np.einsum("nhl,l->nh", per_constraint[:, self.hierarchies_], levels)
        inv = 1.0 / np.maximum(cost, 1e-300)
        return inv / inv.sum(axis=1, keepdims=True)

    def reproduce_hierarchies(self, context=None, x0=None) -> HierarchyReproduction:
        """Return constraints, hierarchies and their fusion weights."""
        self._check_fitted()
        rep = self.base_.reproduce(context, x0)
        alpha = self.hierarchy_weights(rep.variance)
        p = self.hierarchies_.shape[1]
        top = np.zeros((len(self.hierarchies_), p))
        top[np.arange(len(self.hierarchies_)), self.hierarchies_[:, 0]] = 1.0
        prio = np.repeat(alpha @ top, 6, axis=1)
        return HierarchyReproduction(rep._replace(priorities=prio), self.hierarchies_, alpha)

    def reproduce(self, context=None, x0=None) -> Reproduction:
        """Return the constraints with the top-level weight of each constraint as priority."""
        return self.reproduce_hierarchies(context, x0).reproduction


REGRESSORS = ("gbr", "rfr", "dtr", "gpr", "svr", "mlp")


def make_regressor(
    name: str, params: Mapping[str, Any] | None = None, random_state: int = 0, n_inputs: int = 1
):
    """Return an unfitted multi-output scikit-learn regressor by short name (fig. 4.8b)."""
    from sklearn.ensemble import GradientBoostingRegressor, RandomForestRegressor
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from sklearn.multioutput import MultiOutputRegressor
    from sklearn.neural_network import MLPRegressor
    from sklearn.svm import SVR
    from sklearn.tree import DecisionTreeRegressor

    params = dict(params or {})
    if name == "gbr":
        return MultiOutputRegressor(GradientBoostingRegressor(random_state=random_state, **params))
    if name == "rfr":
        return RandomForestRegressor(random_state=random_state, **params)
    if name == "dtr":
        return DecisionTreeRegressor(random_state=random_state, **params)
    if name == "gpr":
        # Bounded length scales. Unbounded, the optimizer runs to tiny length scales
        # with a large noise, i.e. predicts the mean (fig. 4.8b); with the context
        # length scales free below 0.5 it keeps each width apart, which cannot
        # interpolate. Input 0 is the phase, the others κ. The noise may
        # reach the variance of the (normalized) targets and starts there, as in
        # scikit-learn's WhiteKernel: with two or more demonstrations per context the
        # marginal likelihood puts it at 0.24-0.28, and a bound of 0.1 held it there.
        bounds = np.array([(1e-2, 1e3)] + [(0.5, 1e3)] * (n_inputs - 1))
        kernel = ConstantKernel(1.0) * RBF(
            length_scale=np.ones(n_inputs), length_scale_bounds=bounds
        ) + WhiteKernel(1.0, noise_level_bounds=(1e-8, 1.0))
        return GaussianProcessRegressor(
            kernel=kernel, normalize_y=True, random_state=random_state, **params
        )
    if name == "svr":
        return MultiOutputRegressor(SVR(**params))
    if name == "mlp":
        params.setdefault("hidden_layer_sizes", (64, 64))
        params.setdefault("max_iter", 2000)
        return MLPRegressor(random_state=random_state, **params)
    raise ValueError(f"estimator: unknown regressor {name!r}; known: {REGRESSORS}")


class RegressorPolicy(ConstraintModel):
    """Time-indexed regression ``(t, κ) → x`` with a scikit-learn estimator (fig. 4.8b).

    Args:
        estimator: one of ``gbr, rfr, dtr, gpr, svr, mlp``.
        params: keyword arguments of the estimator.
        max_train: at most this many training rows (evenly subsampled; GPR, cubic
            in the rows, uses at most 600).
        random_state: seed of the estimator.
    """

    kind = "regressor"

    def __init__(
        self,
        estimator: str = "gbr",
        params: dict | None = None,
        max_train: int = 2000,
        random_state: int = 0,
    ):
        self.estimator = estimator
        self.params = params
        self.max_train = max_train
        self.random_state = random_state

    def fit_set(self, data: TrajectorySet) -> RegressorPolicy:
        """Fit the regressor on all samples of all demonstrations; return self."""
        d, s, m = data.x.shape
        inputs = np.hstack([np.tile(data.t, d)[:, None], np.repeat(data.kappa, s, axis=0)])
        targets = data.x.reshape(-1, m)
        self.in_mean_, self.in_scale_ = (
            inputs.mean(0),
            np.where(inputs.std(0) > 0, inputs.std(0), 1),
        )
        self.out_mean_ = targets.mean(0)
        self.out_scale_ = np.where(targets.std(0) > 0, targets.std(0), 1)
        cap = min(self.max_train, 600) if self.estimator == "gpr" else self.max_train
        step = max(1, int(np.ceil(len(inputs) / cap)))
        zin = (inputs[::step] - self.in_mean_) / self.in_scale_
        zout = (targets[::step] - self.out_mean_) / self.out_scale_
        import warnings

        from sklearn.exceptions import ConvergenceWarning

        est = make_regressor(self.estimator, self.params, self.random_state, zin.shape[1])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.model_ = est.fit(zin, zout)
        self.context_dim_, self.n_dims_, self.n_samples_ = data.kappa.shape[1], m, s
        return self

    def reproduce(self, context=None, x0=None) -> Reproduction:
        """Predict the trajectory on the training time grid; ``x0`` is not used."""
        self._check_fitted()
        kappa = self.encode_context(context)
        t = np.linspace(0.0, 1.0, self.n_samples_)
        zin = (
            np.hstack([t[:, None], np.tile(kappa, (len(t), 1))]) - self.in_mean_
        ) / self.in_scale_
        if self.estimator == "gpr":
            zx, std = self.model_.predict(zin, return_std=True)
            std = std if std.ndim == 2 else np.tile(std[:, None], (1, self.n_dims_))
            var = (std * self.out_scale_) ** 2
        else:
            zx = self.model_.predict(zin)
            var = np.zeros((len(t), self.n_dims_))
        x = np.asarray(zx).reshape(len(t), -1) * self.out_scale_ + self.out_mean_
        return path_reproduction(t, x, var)
