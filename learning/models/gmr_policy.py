"""DP-GMM over (v, x, κ) with GMR reproduction and soft priorities (4.7-4.10, Algorithm 1).

Reproduction as an autonomous system (Algorithm 1): from the current pose
``x_t`` and the context κ, GMR on ``p(v | x_t, κ)`` gives the velocity ``v̂_t``,
Euler integration gives ``x_{t+1} = x_t + v̂_t Δt`` (4.8), and the collapsed
conditional ``p(x | v̂_t, κ)`` (4.9) gives the variances ``σ_j²`` and priorities
``w_j = 1 − σ_j²/σ̄²`` (4.10), computed in the physical units of the variables so
that a constant relative pose (a held object) keeps a small variance. ``σ̄²`` is
the largest variance over all variables and the whole reproduction, so that
priorities are comparable over time and rise towards 1 where all variances
shrink (fig. 4.9a).

The time-indexed form ``p(x | t, κ)`` (2.25) is available with ``mode="time"``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from numbers import Integral, Real
from typing import Any, NamedTuple

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import BayesianGaussianMixture
from sklearn.utils._param_validation import Interval, StrOptions
from threadpoolctl import threadpool_limits

from ..preprocessing import TrajectorySet
from .base import (
    ConstraintModel,
    Reproduction,
    pose_quantities,
    priorities_from_variance,
    ridge_fit,
    ridge_predict,
)
from .context_metric import fit_context_scales, kernel_regression
from .gmm import Conditioner, Mixture

MODES = ("autonomous", "time")
FACTORIZE = ("joint", "pair")
CONTEXT_METRICS = ("zscore", "relevance")
PRIORITY_WEIGHTS = ("state", "velocity")


def goal_features(zk: np.ndarray) -> np.ndarray:
    """Return ``[κ, κ_i κ_j (i ≤ j)]`` of z-scored contexts, shape (..., C + C(C+1)/2).

    The products let a real variable act with a different slope per category (one-hot
    entry), e.g. a rotation whose sign is the direction and whose angle is the width.
    """
    zk = np.asarray(zk, dtype=float)
    i, j = np.triu_indices(zk.shape[-1])
    return np.concatenate([zk, zk[..., i] * zk[..., j]], axis=-1)


def _smoothstep(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def _check_array(name: str, a, ndim: int = 2) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


class GMRPolicy(ConstraintModel):
    """Task constraints and priorities from a DP-GMM, reproduced by GMR (section 4.5).

    The mixture is a ``sklearn.mixture.BayesianGaussianMixture`` with a Dirichlet
    process prior (4.7) on z-scored data; components with weight below
    ``prune_threshold`` are dropped and the regression matrices of the remaining
    ones are cached (:class:`~learning.models.gmm.Conditioner`).

    **Goal attractor.** Plain GMR dynamics have no attractor: past the demonstrated
    horizon they drift or diverge. The reproduction therefore

    1. predicts the goal ``x_e(κ)`` by ridge regression of the demonstrations' end
       poses on the context and its pairwise products (their mean without context);
    2. blends the GMR velocity with a linear attractor,
       ``v = (1 − β(τ)) v_GMR + β(τ) v_att``, ``v_att = (x_e − x)(1 − e^{−g Δt/T})/Δt``
       (the exact discretization of ``ẋ = g (x_e − x)/T``, stable for any ``Δt``),
       where ``τ`` is elapsed time over the demonstrated horizon ``T`` and ``β``
       rises smoothly from 0 at ``τ = attractor_onset`` to 1 at ``τ = 1``; from
       then on ``x`` converges geometrically to ``x_e``;
    3. saturates every velocity component at ``speed_margin`` times the largest
       demonstrated speed of that variable (the saturation of 4.2);
    4. never moves a variable further out once it has left the demonstrated
       bounding box widened by ``box_margin`` of its size on each side, which keeps
       the state where the model has data;
    5. stops (Algorithm 1, ``while ‖x_e − x_t‖ > δ``) once ``τ ≥ stop_phase`` and
       every variable is within ``goal_tolerance`` of its demonstrated range from
       ``x_e``: later samples hold the pose with zero velocity.

    Args:
        n_components: upper bound K of the DP-GMM.
        weight_concentration_prior: Dirichlet-process concentration γ (``None``:
            scikit-learn's default ``1/K``).
        reg_covar: regularization added to every covariance diagonal during
            fitting (z-score units²). It makes one-hot context columns, whose
            variance inside a component is zero, positive definite on purpose.
        covariance_prior: scale ``s`` of the Wishart prior ``s·I`` on the component
            covariances (z-score units²). scikit-learn's default, the data
            covariance, is singular as soon as a categorical variable is one-hot
            encoded (its columns sum to one), so the prior is set explicitly.
        context_reg: variance (z-score units²) added to the context diagonal of
            every component after fitting. Demonstrations of one context have a
            single κ, so a component fitted to one context has a κ-variance of
            only ``reg_covar``; in a context between the demonstrated ones such
            components would lose against any component spanning several
            contexts by factors of ``exp(1/reg_covar)``. A variance comparable
            to the squared spacing of the contexts lets neighbouring contexts
            share the prediction, i.e. interpolate.
        phase_weight: autonomous mode only: the mixture is fitted over
            ``(a·t, v, x, κ)`` with the z-scored phase ``t`` scaled by ``a``, and
            ``t`` is then marginalized out (its row and column dropped), so the
            reproduction stays autonomous while components are localized in phase
            rather than split by context; components that span several contexts
            carry the x-κ covariance GMR needs to interpolate. 0 disables it
            (the thesis's plain fit). With the default 2, the variance at the goal
            comes from goal components only, which is what makes the priorities rise
            to 1 at the end of a converging motion (fig. 4.9a); the plain fit mixes
            approach components in and leaves some priorities near 0.1 there.
            Larger weights (6) with few components make every component span the
            demonstrated contexts, which interpolation between contexts needs.
        phase_input: autonomous mode with ``phase_weight > 0`` only: keep the phase as
            an input of the velocity regression, ``p(v | t, x, κ)``, instead of
            marginalizing it out. At rest ``v ≈ 0`` holds at the start and at the
            goal alike, and a new start pose is a state no demonstration passed
            through; the phase tells the regression which part of the motion it is
            in, so the state-dependence only corrects the velocity around it.
            The variances of the priorities (4.9) stay those of ``p(x | v, κ)``.
        factorize: ``"joint"`` fits one DP-GMM over all constraint variables (4.7);
            ``"pair"`` fits one per frame pair (each block of six variables with
            its twist and κ) and runs Algorithm 1 per block. Each block's
            mixture then has 12 + C dimensions instead of 2M + C: with a few
            demonstrations per context its regression matrices are estimated
            from data instead of from the covariance prior, and what one arm's
            demonstrations show (e.g. its anticlockwise turn done alone) informs
            that arm's constraint in every context, independently of what the
            other arm did in those demonstrations.
        max_iter: variational EM iterations.
        tol: convergence tolerance of the lower bound *per sample*. scikit-learn's
            variational lower bound is a sum over the N samples (unlike
            ``GaussianMixture``'s mean), so it receives ``tol · N``; an absolute
            1e-3 on a sum over thousands of samples ran 5-10x more iterations
            without changing the fit.
        n_init: EM restarts.
        prune_threshold: components with a smaller weight are removed.
        mode: ``"autonomous"`` (Algorithm 1) or ``"time"`` (``p(x | t, κ)``, 2.25).
        attractor_gain: ``g``, rate of the goal attractor per horizon (1/T).
        attractor_onset: phase at which the attractor starts to blend in.
        goal_tolerance: stop distance δ per variable, as a fraction of its range.
        stop_phase: phase before which the goal test is not applied (a loop that
            starts at its goal must not stop at once).
        box_margin: widening of the bounding box of the demonstrations (fraction).
        speed_margin: velocity saturation over the largest demonstrated speed.
        priority_weights: component weights of the collapsed conditional (4.9):
            ``"velocity"`` uses the responsibilities of ``p(x | v̂_t, κ)`` as in
            Algorithm 1; ``"state"`` (default) uses those of the current state
            ``(x_t, κ)`` from step 1 with the same per-component conditionals
            ``p(x | v̂_t, κ, k)``. At rest ``v̂ ≈ 0`` holds at the start and at the
            goal alike, so the velocity weights mix the varied starts into the
            variance at the goal; the state weights do not.
        context_metric: how the κ columns are scaled before fitting, i.e. how the
            mixture compares contexts. ``"zscore"`` divides each entry by its
            standard deviation. ``"relevance"`` divides it by the pose change it
            causes (:func:`~learning.models.context_metric.fit_context_scales`,
            per frame pair with ``factorize="pair"``), so that an entry without
            effect on a pair drops out of its comparisons and unseen combinations
            of context values are reproduced from the demonstrations that differ
            only in what matters; ``context_reg`` is then in units of the squared
            spread of the demonstrations within a context. Goal and start poses
            are then kernel-weighted means of the demonstrated ones over the same
            metric (bandwidth² ``context_reg + reg_covar``, the κ-variance a
            component fitted to one context ends with) instead of the ridge
            regression of step 1.
        random_state: seed of the mixture fit.
    """

    kind = "gmr"

    #: what each hyper-parameter may be (scikit-learn's form; checked by
    #: :func:`learning.models.hyperparameters.check_hyperparameters`)
    _parameter_constraints: dict = {
        "n_components": [Interval(Integral, 1, None, closed="left")],
        "weight_concentration_prior": [Interval(Real, 0, None, closed="neither"), None],
        "reg_covar": [Interval(Real, 0, None, closed="left")],
        "covariance_prior": [Interval(Real, 0, None, closed="neither")],
        "context_reg": [Interval(Real, 0, None, closed="left")],
        "phase_weight": [Interval(Real, 0, None, closed="left")],
        "phase_input": ["boolean"],
        "factorize": [StrOptions(set(FACTORIZE))],
        "max_iter": [Interval(Integral, 1, None, closed="left")],
        "tol": [Interval(Real, 0, None, closed="neither")],
        "n_init": [Interval(Integral, 1, None, closed="left")],
        "prune_threshold": [Interval(Real, 0, 1, closed="left")],
        "mode": [StrOptions(set(MODES))],
        "attractor_gain": [Interval(Real, 0, None, closed="left")],
        "attractor_onset": [Interval(Real, 0, 1, closed="both")],
        "goal_tolerance": [Interval(Real, 0, None, closed="left")],
        "stop_phase": [Interval(Real, 0, None, closed="left")],
        "box_margin": [Interval(Real, 0, None, closed="left")],
        "speed_margin": [Interval(Real, 0, None, closed="neither")],
        "priority_weights": [StrOptions(set(PRIORITY_WEIGHTS))],
        "random_state": ["random_state"],
        "context_metric": [StrOptions(set(CONTEXT_METRICS))],
    }

    def __init__(
        self,
        n_components: int = 50,
        weight_concentration_prior: float | None = None,
        reg_covar: float = 1e-3,
        covariance_prior: float = 1e-2,
        context_reg: float = 0.0,
        phase_weight: float = 2.0,
        phase_input: bool = False,
        factorize: str = "joint",
        max_iter: int = 300,
        tol: float = 1e-3,
        n_init: int = 1,
        prune_threshold: float = 1e-3,
        mode: str = "autonomous",
        attractor_gain: float = 10.0,
        attractor_onset: float = 0.8,
        goal_tolerance: float = 2e-3,
        stop_phase: float = 0.5,
        box_margin: float = 0.2,
        speed_margin: float = 1.5,
        priority_weights: str = "state",
        random_state: int | None = 0,
        context_metric: str = "zscore",
    ):
        self.n_components = n_components
        self.weight_concentration_prior = weight_concentration_prior
        self.reg_covar = reg_covar
        self.covariance_prior = covariance_prior
        self.context_reg = context_reg
        self.phase_weight = phase_weight
        self.phase_input = phase_input
        self.factorize = factorize
        self.max_iter = max_iter
        self.tol = tol
        self.n_init = n_init
        self.prune_threshold = prune_threshold
        self.mode = mode
        self.attractor_gain = attractor_gain
        self.attractor_onset = attractor_onset
        self.goal_tolerance = goal_tolerance
        self.stop_phase = stop_phase
        self.box_margin = box_margin
        self.speed_margin = speed_margin
        self.priority_weights = priority_weights
        self.random_state = random_state
        self.context_metric = context_metric

    # -- fitting ----------------------------------------------------------------------
    def fit_set(self, data: TrajectorySet) -> GMRPolicy:
        """Fit on preprocessed demonstrations (normalized time, Δt = 1/(S−1)); return self."""
        d, s, m = data.x.shape
        kappa = np.repeat(data.kappa, s, axis=0)
        t = np.tile(data.t, d)
        self._fit_core(
            data.x.reshape(-1, m),
            data.v.reshape(-1, m),
            kappa,
            t,
            starts=data.x[:, 0],
            goals=data.x[:, -1],
            seq_kappa=data.kappa,
            horizon=float(data.t[-1] - data.t[0]),
            dt=float(data.t[1] - data.t[0]),
        )
        return self

    def fit_arrays(
        self,
        x: np.ndarray,
        v: np.ndarray,
        context: np.ndarray | None = None,
        *,
        lengths: list[int] | None = None,
        dt: float | None = None,
    ) -> GMRPolicy:
        """Fit on plain arrays; return self.

        Args:
            x: positions, shape (N, M): one or more trajectories stacked in time order.
            v: velocities dx/dt, shape (N, M).
            context: context vectors, shape (N, C) (constant within a trajectory).
            lengths: samples per trajectory, summing to N (default: one trajectory).
                Start and end of each trajectory define the start and goal poses.
            dt: sampling period of the trajectories (default: the least-squares
                fit of ``Δx ≈ v Δt`` over consecutive samples).

        Raises:
            ValueError: wrong shapes, non-finite values or inconsistent lengths.
        """
        x = _check_array("x", x)
        v = _check_array("v", v)
        if v.shape != x.shape:
            raise ValueError(f"v: shape {v.shape} differs from x {x.shape}")
        n = len(x)
        if context is None:
            context = np.zeros((n, 0))
        context = _check_array("context", context)
        if context.shape[0] != n:
            raise ValueError(f"context: expected {n} rows, got {context.shape[0]}")
        lengths = [n] if lengths is None else [int(k) for k in lengths]
        if sum(lengths) != n or min(lengths) < 2:
            raise ValueError(f"lengths: must be >= 2 each and sum to {n}, got {lengths}")
        bounds = np.cumsum([0] + lengths)
        if dt is None:
            num = den = 0.0
            for a, b in zip(bounds[:-1], bounds[1:], strict=True):
                vm = 0.5 * (v[a : b - 1] + v[a + 1 : b])
                num += float(np.sum(np.diff(x[a:b], axis=0) * vm))
                den += float(np.sum(vm * vm))
            if den <= 0 or num <= 0:
                raise ValueError("dt: cannot be estimated from zero velocities; pass dt")
            dt = num / den
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt: must be positive, got {dt}")
        t = np.concatenate([np.arange(k) * dt for k in lengths])
        starts = x[bounds[:-1]]
        goals = x[bounds[1:] - 1]
        self._fit_core(
            x,
            v,
            context,
            t,
            starts=starts,
            goals=goals,
            seq_kappa=context[bounds[:-1]],
            horizon=float(np.mean(lengths) - 1) * dt,
            dt=float(dt),
        )
        self.schema_ = None
        self.names_ = [f"x{j}" for j in range(x.shape[1])]
        return self

    def _fit_core(self, x, v, kappa, t, *, starts, goals, seq_kappa, horizon, dt) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.factorize not in FACTORIZE:
            raise ValueError(f"factorize must be one of {FACTORIZE}, got {self.factorize!r}")
        if self.context_metric not in CONTEXT_METRICS:
            raise ValueError(
                f"context_metric must be one of {CONTEXT_METRICS}, got {self.context_metric!r}"
            )
        n, m = x.shape
        c = kappa.shape[1]
        pair = self.factorize == "pair"
        if pair and (self.mode != "autonomous" or m % 6 or m == 6):
            raise ValueError(
                f"factorize: 'pair' needs mode='autonomous' and several blocks of 6 variables "
                f"(one per frame pair), got mode={self.mode!r} and {m} variables"
            )
        phase_in = self.mode == "autonomous" and self.phase_input and self.phase_weight > 0
        if phase_in:
            joint = np.hstack([t[:, None], v, x, kappa])
            layout = {
                "t": np.arange(1),
                "v": np.arange(1, m + 1),
                "x": np.arange(m + 1, 2 * m + 1),
                "kappa": np.arange(2 * m + 1, 2 * m + 1 + c),
            }
        elif self.mode == "autonomous":
            joint = np.hstack([v, x, kappa])
            layout = {
                "v": np.arange(m),
                "x": np.arange(m, 2 * m),
                "kappa": np.arange(2 * m, 2 * m + c),
            }
        else:
            joint = np.hstack([t[:, None], x, kappa])
            layout = {
                "t": np.arange(1),
                "x": np.arange(1, m + 1),
                "kappa": np.arange(m + 1, m + 1 + c),
            }
        mean = joint.mean(axis=0)
        scale = joint.std(axis=0)
        # Constant columns (a rigidly held object, an unused category) keep unit scale:
        # dividing by ~0 would blow noise up; reg_covar then sets their variance.
        scale = np.where(scale > 1e-9 * max(1.0, float(np.abs(mean).max())), scale, 1.0)
        if phase_in:
            scale[0] /= self.phase_weight
        relevance = self.context_metric == "relevance" and c > 0
        if relevance and not pair:
            xz = (x - mean[layout["x"]]) / scale[layout["x"]]
            scale[layout["kappa"]] = fit_context_scales(xz, kappa, t).scale
        self.mean_, self.scale_, self.layout_ = mean, scale, layout
        self.context_dim_, self.n_dims_ = c, m
        self.horizon_, self.dt_ = float(horizon), float(dt)
        zk = (seq_kappa - mean[layout["kappa"]]) / scale[layout["kappa"]]
        self.goal_coef_ = ridge_fit(goal_features(zk), goals)
        self.start_coef_ = ridge_fit(goal_features(zk), starts)
        if relevance and not pair:
            # A factorized policy's goal comes from its parts' metrics, not from these.
            self.seq_context_, self.seq_goals_, self.seq_starts_ = zk, goals, starts
        self.lower_, self.upper_ = x.min(axis=0), x.max(axis=0)
        self.speed_limit_ = np.abs(v).max(axis=0) * self.speed_margin
        if pair:
            params = {**self.get_params(), "factorize": "joint"}
            self.parts_ = []
            for b in range(m // 6):
                blk = slice(6 * b, 6 * b + 6)
                part = GMRPolicy(**params)
                part._fit_core(
                    x[:, blk],
                    v[:, blk],
                    kappa,
                    t,
                    starts=starts[:, blk],
                    goals=goals[:, blk],
                    seq_kappa=seq_kappa,
                    horizon=horizon,
                    dt=dt,
                )
                self.parts_.append(part)
            self.mixture_ = None
            self.converged_ = all(p.converged_ for p in self.parts_)
            return
        self.parts_ = None
        z = (joint - mean) / scale
        fit_z = z
        if self.mode == "autonomous" and self.phase_weight > 0 and not phase_in:
            tz = (t - t.mean()) / max(float(t.std()), 1e-12)
            fit_z = np.hstack([self.phase_weight * tz[:, None], z])
        k = int(min(self.n_components, n))
        bgm = BayesianGaussianMixture(
            n_components=k,
            covariance_type="full",
            weight_concentration_prior_type="dirichlet_process",
            weight_concentration_prior=self.weight_concentration_prior,
            covariance_prior=self.covariance_prior * np.eye(fit_z.shape[1]),
            reg_covar=self.reg_covar,
            max_iter=self.max_iter,
            tol=self.tol * n,
            n_init=self.n_init,
            init_params="kmeans",
            random_state=self.random_state,
        )
        # One BLAS thread: the E/M steps are (N x D)(D x D) products with D < 100, where
        # a thread pool only adds synchronization; on a loaded 2-core machine the
        # spinning OpenBLAS threads made a 2 s fit take over 2 minutes.
        with warnings.catch_warnings(), threadpool_limits(limits=1):
            warnings.simplefilter("ignore", ConvergenceWarning)
            bgm.fit(fit_z)
        self.converged_ = bool(bgm.converged_)
        mixture = Mixture.from_sklearn(bgm)
        if fit_z is not z:
            # Marginalizing the phase out of a Gaussian drops its row and column (exact).
            mixture = Mixture(mixture.weights, mixture.means[:, 1:], mixture.covariances[:, 1:, 1:])
        mixture = mixture.pruned(self.prune_threshold)
        if self.context_reg > 0 and c:
            kidx = layout["kappa"]
            mixture.covariances[:, kidx, kidx] += self.context_reg
        self.mixture_ = mixture
        self._build_cache()

    def _build_cache(self) -> None:
        lay = self.layout_
        if self.mode == "autonomous":
            # With phase_input the phase is an input of the velocity regression too.
            v_in = np.r_[lay.get("t", np.zeros(0, dtype=int)), lay["x"], lay["kappa"]]
            self._cond_v = Conditioner(self.mixture_, v_in, lay["v"])
            self._cond_x = Conditioner(self.mixture_, np.r_[lay["v"], lay["kappa"]], lay["x"])
        else:
            self._cond_t = Conditioner(self.mixture_, np.r_[lay["t"], lay["kappa"]], lay["x"])

    def get_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Return the fitted state as arrays and JSON-compatible values (for persistence)."""
        self._check_fitted()
        parts = getattr(self, "parts_", None)
        arrays = _mixture_state("mixture.", self.mixture_) if parts is None else {}
        for name in (
            "mean_",
            "scale_",
            "goal_coef_",
            "start_coef_",
            "lower_",
            "upper_",
            "speed_limit_",
        ):
            arrays[name] = getattr(self, name)
        if self._uses_kernel() and parts is None:
            for name in ("seq_context_", "seq_goals_", "seq_starts_"):
                arrays[name] = getattr(self, name)
        meta = {
            "layout": {k: v.tolist() for k, v in self.layout_.items()},
            "context_dim": self.context_dim_,
            "n_dims": self.n_dims_,
            "horizon": self.horizon_,
            "dt": self.dt_,
            "converged": self.converged_,
        }
        if parts is not None:
            meta["parts"] = []
            for i, part in enumerate(parts):
                part_arrays, part_meta = part.get_state()
                arrays.update({f"part{i}.{k}": a for k, a in part_arrays.items()})
                meta["parts"].append(part_meta)
        return arrays, meta

    def set_state(self, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> GMRPolicy:
        """Restore the state of :meth:`get_state`; return self."""
        if "parts" in meta:
            params = {**self.get_params(), "factorize": "joint"}
            self.parts_ = [
                GMRPolicy(**params).set_state(
                    {
                        k[len(f"part{i}.") :]: a
                        for k, a in arrays.items()
                        if k.startswith(f"part{i}.")
                    },
                    part_meta,
                )
                for i, part_meta in enumerate(meta["parts"])
            ]
            self.mixture_ = None
        else:
            self.parts_ = None
            self.mixture_ = _mixture_from("mixture.", arrays)
        for name in (
            "mean_",
            "scale_",
            "goal_coef_",
            "start_coef_",
            "lower_",
            "upper_",
            "speed_limit_",
            "seq_context_",
            "seq_goals_",
            "seq_starts_",
        ):
            if name in arrays:
                setattr(self, name, np.asarray(arrays[name], dtype=float))
        self.layout_ = {k: np.asarray(v, dtype=int) for k, v in meta["layout"].items()}
        self.context_dim_, self.n_dims_ = int(meta["context_dim"]), int(meta["n_dims"])
        self.horizon_, self.dt_ = float(meta["horizon"]), float(meta["dt"])
        self.converged_ = bool(meta["converged"])
        if self.parts_ is None:
            self._build_cache()
        return self

    @property
    def n_active_(self) -> int:
        """Components left after pruning (summed over the frame-pair mixtures)."""
        parts = getattr(self, "parts_", None)
        if parts is not None:
            return sum(p.n_active_ for p in parts)
        return self.mixture_.n_components

    # -- reproduction -----------------------------------------------------------------
    def _z_kappa(self, kappa: np.ndarray) -> np.ndarray:
        idx = self.layout_["kappa"]
        return (kappa - self.mean_[idx]) / self.scale_[idx]

    def predict_goal(self, context: Mapping[str, Any] | np.ndarray | None = None) -> np.ndarray:
        """Return the goal pose ``x_e`` predicted for a context, shape (M,)."""
        self._check_fitted()
        return self._predict_end(context, "goal")

    def predict_start(self, context: Mapping[str, Any] | np.ndarray | None = None) -> np.ndarray:
        """Return the mean start pose predicted for a context, shape (M,)."""
        self._check_fitted()
        return self._predict_end(context, "start")

    def _uses_kernel(self) -> bool:
        return self.context_metric == "relevance" and self.context_dim_ > 0

    def _predict_end(self, context, which: str) -> np.ndarray:
        kappa = self.encode_context(context)
        parts = getattr(self, "parts_", None)
        if not self._uses_kernel():
            coef = self.goal_coef_ if which == "goal" else self.start_coef_
            return ridge_predict(coef, goal_features(self._z_kappa(kappa)))
        if parts is not None:
            return np.concatenate([p._predict_end(kappa, which) for p in parts])
        targets = self.seq_goals_ if which == "goal" else self.seq_starts_
        return kernel_regression(
            self._z_kappa(kappa), self.seq_context_, targets, self.context_reg + self.reg_covar
        )

    def velocity(
        self, x: np.ndarray, context: Mapping | np.ndarray | None = None, t: float = 0.0
    ) -> np.ndarray:
        """Return the GMR velocity ``E[v | x, κ]`` (``E[v | t, x, κ]`` with ``phase_input``).

        Args:
            x: pose (M,).
            context: context values or encoded κ.
            t: time since the start (model units); used only with ``phase_input``.
        """
        self._check_fitted()
        if self.mode != "autonomous":
            raise ValueError("mode: velocity() needs mode='autonomous'")
        kappa = self.encode_context(context)
        if getattr(self, "parts_", None) is not None:
            x = np.asarray(x, float)
            return np.concatenate(
                [p.velocity(x[6 * b : 6 * b + 6], kappa, t) for b, p in enumerate(self.parts_)]
            )
        lay = self.layout_
        zin = np.r_[
            (np.asarray(x, float) - self.mean_[lay["x"]]) / self.scale_[lay["x"]],
            self._z_kappa(kappa),
        ]
        if "t" in lay:
            tz = (min(max(float(t), 0.0), self.horizon_) - self.mean_[0]) / self.scale_[0]
            zin = np.r_[tz, zin]
        return self._cond_v.predict(zin) * self.scale_[lay["v"]] + self.mean_[lay["v"]]

    def reproduce(
        self, context: Mapping[str, Any] | np.ndarray | None = None, x0: np.ndarray | None = None
    ) -> Reproduction:
        """Reproduce over the demonstrated horizon from ``x0`` (default: predicted start)."""
        self._check_fitted()
        if x0 is None:
            x0 = self.predict_start(context)
        return self.rollout(x0, context)

    def rollout(
        self,
        x0: np.ndarray,
        context: Mapping[str, Any] | np.ndarray | None = None,
        dt: float | None = None,
        n_steps: int | None = None,
    ) -> Reproduction:
        """Run Algorithm 1 from ``x0`` for ``n_steps`` steps of ``dt``.

        Args:
            x0: start pose, shape (M,) (ignored in ``mode="time"``).
            context: context values (dict) or encoded κ (C,).
            dt: step (default: the sampling period of the training data).
            n_steps: number of steps (default: the demonstrated horizon).

        Returns:
            A :class:`Reproduction` with ``n_steps + 1`` samples.
        """
        self._check_fitted()
        dt = self.dt_ if dt is None else float(dt)
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt: must be positive, got {dt}")
        n_steps = int(round(self.horizon_ / dt)) if n_steps is None else int(n_steps)
        if n_steps < 0:
            raise ValueError(f"n_steps: must be >= 0, got {n_steps}")
        kappa = self.encode_context(context)
        if self.mode == "time":
            return self._rollout_time(kappa, dt, n_steps)
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        if x0.shape != (self.n_dims_,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0: expected {self.n_dims_} finite values, got shape {x0.shape}")
        return self._rollout_autonomous(x0, kappa, dt, n_steps)

    def stepper(
        self, context: Mapping[str, Any] | np.ndarray | None = None, dt: float | None = None
    ) -> Stepper:
        """Return the per-cycle form of Algorithm 1 for one context (for online control)."""
        self._check_fitted()
        if self.mode != "autonomous":
            raise ValueError("mode: stepper() needs mode='autonomous'")
        if self.priority_weights not in PRIORITY_WEIGHTS:
            raise ValueError(f"priority_weights must be one of {PRIORITY_WEIGHTS}")
        dt = self.dt_ if dt is None else float(dt)
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt: must be positive, got {dt}")
        return Stepper(self, self.encode_context(context), dt)

    def _rollout_autonomous(self, x0, kappa, dt, n_steps) -> Reproduction:
        st = self.stepper(kappa, dt)
        m = self.n_dims_
        xs = np.empty((n_steps + 1, m))
        vs = np.empty((n_steps + 1, m))
        var = np.empty((n_steps + 1, m))
        x = x0.copy()
        reached = -1
        for k in range(n_steps + 1):
            xs[k] = x
            if reached >= 0:
                vs[k] = 0.0
                var[k] = var[k - 1]
                continue
            v, var[k], at_goal = st.step(x, k * dt)
            vs[k] = v
            if at_goal:
                reached = k
            elif k < n_steps:
                x = x + v * dt
        return Reproduction(
            t=np.arange(n_steps + 1) * dt,
            x=xs,
            v=vs,
            priorities=priorities_from_variance(var, pose_quantities(var.shape[-1])),
            variance=var,
            goal=st.goal,
            reached=reached,
        )

    def _rollout_time(self, kappa, dt, n_steps) -> Reproduction:
        lay = self.layout_
        t = np.arange(n_steps + 1) * dt
        # Past the horizon the time-indexed model holds its final pose.
        zt = (np.minimum(t, self.horizon_) - self.mean_[lay["t"]][0]) / self.scale_[lay["t"]][0]
        cond = self._cond_t.fix(np.arange(1, 1 + len(kappa)), self._z_kappa(kappa))
        mx, sx = self.mean_[lay["x"]], self.scale_[lay["x"]]
        xs = np.empty((n_steps + 1, self.n_dims_))
        var = np.empty_like(xs)
        for k in range(n_steps + 1):
            mu, vz = cond.predict_with_variance(zt[k : k + 1])
            xs[k] = mu * sx + mx
            var[k] = vz * sx * sx
        vs = np.gradient(xs, dt, axis=0) if n_steps > 0 else np.zeros_like(xs)
        reached = int(np.searchsorted(t, self.horizon_ - 1e-12)) if t[-1] >= self.horizon_ else -1
        return Reproduction(
            t=t,
            x=xs,
            v=vs,
            priorities=priorities_from_variance(var, pose_quantities(var.shape[-1])),
            variance=var,
            goal=xs[-1].copy(),
            reached=reached,
        )


def _mixture_state(prefix: str, mixture: Mixture) -> dict[str, np.ndarray]:
    return {
        f"{prefix}weights": mixture.weights,
        f"{prefix}means": mixture.means,
        f"{prefix}covariances": mixture.covariances,
    }


def _mixture_from(prefix: str, arrays: Mapping[str, np.ndarray]) -> Mixture:
    return Mixture(
        arrays[f"{prefix}weights"], arrays[f"{prefix}means"], arrays[f"{prefix}covariances"]
    )


class _Block(NamedTuple):
    """Folded regression matrices of one mixture for a fixed context (see Stepper)."""

    g1: np.ndarray  # (K, r1, n): whitening + velocity rows, on physical x
    o1: np.ndarray  # (K, r1)
    g1t: np.ndarray | None  # (K, r1): phase column (phase_input) or None
    g2: np.ndarray  # (K, r2, n): whitening + pose rows, on physical v
    o2: np.ndarray  # (K, r2)
    log_norm_v: np.ndarray  # (K,)
    log_norm_x: np.ndarray  # (K,)
    cond_var: np.ndarray  # (K, n): variances of p(x | v, κ, k), physical units
    nz_v: int
    nz_x: int


def _fold(policy: GMRPolicy, kappa: np.ndarray) -> _Block:
    lay, m = policy.layout_, policy.n_dims_
    zk = policy._z_kappa(kappa)
    mx, sx = policy.mean_[lay["x"]], policy.scale_[lay["x"]]
    mv, sv = policy.mean_[lay["v"]], policy.scale_[lay["v"]]
    phase_in = "t" in lay
    cv = policy._cond_v.fix(np.arange(m + phase_in, m + phase_in + len(zk)), zk)
    k = cv.n_components
    g1t = None
    if phase_in:
        mt, st = policy.mean_[lay["t"]], policy.scale_[lay["t"]]
        g1, o1 = _physical(cv, np.r_[mt, mx], np.r_[st, sx], mv, sv)
        g1t, g1 = g1[:, 0].reshape(k, -1), g1[:, 1:]
    else:
        g1, o1 = _physical(cv, mx, sx, mv, sv)
    cx = policy._cond_x.fix(np.arange(m, m + len(zk)), zk)
    g2, o2 = _physical(cx, mv, sv, mx, sx)
    return _Block(
        g1.reshape(k, -1, m),
        o1.reshape(k, -1),
        g1t,
        g2.reshape(k, -1, m),
        o2.reshape(k, -1),
        cv.log_norm,
        cx.log_norm,
        cx.cond_var * (sx * sx),
        cv._nz,
        cx._nz,
    )


class Stepper:
    """One cycle of Algorithm 1 for a fixed context: ``step(x, t) -> (v, σ², at_goal)``.

    The context is folded into the cached regression offsets once, so a step costs
    two stacked matrix-vector products and a soft-max (see :class:`GMRPolicy` for
    the attractor, saturation, box guard and goal test). A policy factorized by
    frame pair has one mixture per block of six variables; their matrices are
    stacked block-diagonally (components padded to the largest count with zero
    weight), so the step is the same few vectorized operations with a soft-max
    per block.

    Attributes:
        goal: the goal pose x_e predicted for the context (M,).
        dt: the integration step the attractor is discretized for.
    """

    def __init__(self, policy: GMRPolicy, kappa: np.ndarray, dt: float):
        m = policy.n_dims_
        parts = getattr(policy, "parts_", None) or [policy]
        blocks = [_fold(p, kappa) for p in parts]
        nb, bs = len(blocks), m // len(blocks)
        kmax = max(b.g1.shape[0] for b in blocks)
        r1, r2 = blocks[0].g1.shape[1], blocks[0].g2.shape[1]
        self._nb, self._kmax, self._bs = nb, kmax, bs
        self._nz, nz_x = blocks[0].nz_v, blocks[0].nz_x
        g1 = np.zeros((nb, kmax, r1, m))
        o1 = np.zeros((nb, kmax, r1))
        g1t = np.zeros((nb, kmax, r1))
        g2 = np.zeros((nb, kmax, r2, m))
        o2 = np.zeros((nb, kmax, r2))
        # Padded components: zero gains and a weight of e^-inf, i.e. never responsible.
        self._log_norm_v = np.full((nb, kmax), -np.inf)
        self._log_norm_x = np.full((nb, kmax), -np.inf)
        self._cond_var = np.zeros((nb, kmax, bs))
        for i, b in enumerate(blocks):
            k, cols = b.g1.shape[0], slice(i * bs, (i + 1) * bs)
            g1[i, :k, :, cols], o1[i, :k] = b.g1, b.o1
            if b.g1t is not None:
                g1t[i, :k] = b.g1t
            g2[i, :k, :, cols], o2[i, :k] = b.g2, b.o2
            self._log_norm_v[i, :k], self._log_norm_x[i, :k] = b.log_norm_v, b.log_norm_x
            self._cond_var[i, :k] = b.cond_var
        self._g1 = g1.reshape(-1, m)
        self._o1 = o1.reshape(-1)
        self._g1t = g1t.reshape(-1) if blocks[0].g1t is not None else None
        self._g2, self._o2, self._nz_x = g2.reshape(-1, m), o2.reshape(-1), nz_x
        # Only the regression rows are needed when the state's responsibilities are reused.
        self._g2_out = np.ascontiguousarray(g2[:, :, nz_x:]).reshape(-1, m)
        self._o2_out = np.ascontiguousarray(o2[:, :, nz_x:]).reshape(-1)
        self.goal = policy.predict_goal(kappa)
        extent = np.maximum(policy.upper_ - policy.lower_, 1e-12)
        box_lo = policy.lower_ - policy.box_margin * extent
        box_hi = policy.upper_ + policy.box_margin * extent
        self._box_mid, self._box_half = (box_hi + box_lo) / 2, (box_hi - box_lo) / 2
        self._box_lo, self._box_hi = box_lo, box_hi
        self._tol = policy.goal_tolerance * extent
        self._vlim = policy.speed_limit_
        self.dt = dt
        self._horizon = policy.horizon_
        self._decay = (1.0 - np.exp(-policy.attractor_gain * dt / policy.horizon_)) / dt
        self._onset = policy.attractor_onset
        self._span = max(1.0 - policy.attractor_onset, 1e-9)
        self._stop_phase = policy.stop_phase
        self._state_weights = policy.priority_weights == "state"
        self._zero = np.zeros(m)

    def _softmax(self, y: np.ndarray, log_norm: np.ndarray, nz: int) -> np.ndarray:
        z = y[:, :, :nz]
        e = log_norm - np.einsum("bki,bki->bk", z, z)
        e -= e.max(axis=1, keepdims=True)
        # Below e^-700 a weight is irrelevant, and exp would return subnormal numbers,
        # on which every later operation runs tens of times slower.
        np.maximum(e, -700.0, out=e)
        np.exp(e, out=e)
        e /= e.sum(axis=1, keepdims=True)
        return e[:, None, :]  # (blocks, 1, K): ready for batched products

    def step(self, x: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """Return velocity, pose variances (4.9, physical units) and the goal test at ``x``.

        Args:
            x: current pose (M,).
            t: time since the start of the reproduction (units of the model's dt).
        """
        tau = t / self._horizon
        shape = (self._nb, self._kmax, -1)
        if self._g1t is None:
            y = (self._g1 @ x + self._o1).reshape(shape)
        else:
            phase = min(max(t, 0.0), self._horizon)
            y = (self._g1 @ x + self._o1 + phase * self._g1t).reshape(shape)
        h = self._softmax(y, self._log_norm_v, self._nz)
        v = (h @ y[:, :, self._nz :]).reshape(-1)
        beta = _smoothstep((tau - self._onset) / self._span)
        if beta > 0.0:
            v = (1.0 - beta) * v + beta * self._decay * (self.goal - x)
        np.clip(v, -self._vlim, self._vlim, out=v)
        if np.any(np.abs(x - self._box_mid) >= self._box_half):
            v[((x >= self._box_hi) & (v > 0)) | ((x <= self._box_lo) & (v < 0))] = 0.0
        at_goal = tau >= self._stop_phase and bool(np.all(np.abs(self.goal - x) <= self._tol))
        if at_goal:
            v = self._zero
        if self._state_weights:
            means2 = (self._g2_out @ v + self._o2_out).reshape(shape)
        else:
            y2 = (self._g2 @ v + self._o2).reshape(shape)
            h = self._softmax(y2, self._log_norm_x, self._nz_x)
            means2 = y2[:, :, self._nz_x :]
        mu = (h @ means2).reshape(-1)
        var = (h @ (self._cond_var + means2 * means2)).reshape(-1) - mu * mu
        return v, var, at_goal


def _physical(cond: Conditioner, in_mean, in_scale, out_mean, out_scale):
    """Return stacked gain/offset of ``cond`` for physical inputs and outputs.

    Whitening rows are scaled by 1/√2 so their squared norm is the exponent's
    ``½‖L⁻¹(u − μ)‖²`` directly; regression rows give physical outputs.
    """
    k, rows, n_in = cond.gain.shape
    nz = cond._nz
    gain = cond.gain / in_scale
    offset = cond.offset - gain @ in_mean
    row_scale = np.r_[np.full(nz, np.sqrt(0.5)), out_scale]
    row_shift = np.r_[np.zeros(nz), out_mean]
    gain = gain * row_scale[None, :, None]
    offset = offset * row_scale + row_shift
    return np.ascontiguousarray(gain.reshape(k * rows, n_in)), offset.reshape(-1)
