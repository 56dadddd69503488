"""Which context this is: identify the context of a partial demonstration (thesis 7.2).

Each demonstrated context is described, on normalized time (4.4.2), by the mean
and the variance over its demonstrations of the constraint poses and of their
rates of change, as a predictive distribution for a new demonstration:

- the variance of a context is shrunk towards the variance pooled over the
  contexts (a normal–inverse-gamma prior worth ``prior_demos`` demonstrations):
  two or three demonstrations are too few to weigh residuals by their own spread;
- the means are shrunk towards the common mean by empirical Bayes, per time and
  variable, where the contexts do not differ beyond the sampling noise of so few
  demonstrations (:func:`_shrink_means`), so chance differences tell no context
  apart; the uncertainty of the mean and a floor for the sensor and hand noise
  are added to the variance;
- a variable is Student-t distributed around the mean (the posterior predictive
  of a normal with unknown mean and variance), so its log density counts the
  spread of a context (a context whose demonstrations vary explains a motion
  without that variation worse than a context whose demonstrations never show it)
  and a single outlying variable does not decide.

A partial motion (the first part of a demonstration, or the live motion while the
user drags) is compared with every context at every phase ``φ`` it may have
reached: it is resampled onto the phases ``[0, φ]`` of the reference, and the mean
log density per sample and variable ``ℓ_k(φ)`` is computed; the duration of the
partial motion, divided by the context's mean demonstrated duration, gives the
phase expected (a Gaussian prior with the relative spread of a teacher's
timing), and the best phase counts. The context log-likelihood is ``n_eff M ℓ_k``:
the samples of a smooth motion are strongly correlated, so they count as
``n_eff`` independent observations rather than as all of them, which would make
every posterior a certainty. With a uniform prior over the demonstrated contexts
this gives

- a posterior over each categorical variable (the sum over the contexts with each
  category; a category never demonstrated has probability 0);
- for each real variable the posterior mean and standard deviation over the
  contexts' values;
- a novelty score, the mean squared standardized pose residual

      D_k(φ) = mean_{t, j} (x_j(t) − μ_kj(t))² / σ²_kj(t)

  of the most probable context: about 1 for a motion like the demonstrations,
  large when it fits no demonstrated context.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.special import gammaln

from .context import ContextSchema
from .demonstration import Demonstration
from .models.base import pose_quantities
from .preprocessing import TrajectorySet, active_span, continuous_poses

__all__ = ["ContextIdentifier", "Identification", "RealEstimate"]

#: floor of a velocity's standard deviation per unit of progress, relative to the
#: pose's floor: the noise of a pose over a tenth of the motion
VELOCITY_FLOOR = 10.0


@dataclass(frozen=True)
class RealEstimate:
    """Estimate of a real context variable.

    Attributes:
        mean: posterior mean (units of the variable).
        std: posterior standard deviation.
    """

    mean: float
    std: float


@dataclass
class Identification:
    """The identified context of a partial motion.

    Attributes:
        categorical: posterior per categorical variable, ``{name: {category: p}}``.
        real: estimate per real variable.
        context: the most probable context values (argmax per category, means of reals).
        novelty: ``D_k`` (mean squared standardized residual) of the most probable context.
        novel: novelty above the identifier's threshold.
        phase: the estimated progress of the motion in the best context, in [0, 1].
        posterior: probability of each demonstrated context, by label.
    """

    categorical: dict[str, dict[str, float]]
    real: dict[str, RealEstimate]
    context: dict[str, Any]
    novelty: float
    novel: bool
    phase: float
    posterior: dict[str, float] = field(default_factory=dict)


class ContextIdentifier:
    """Identify the context of a partial motion from the demonstrated contexts.

    Args:
        noise_position: floor of the position standard deviation (m).
        noise_rotation: floor of the rotation standard deviation (rad).
        n_eff: effective number of independent observations in a motion.
        n_phase: phases ``φ`` tried between ``min_phase`` and 1.
        min_phase: smallest progress considered.
        n_points: samples of the partial motion that are compared.
        novelty_threshold: ``D`` above which a motion is called novel.
        speed_threshold: joint speed (rad/s) below which the start is still (trimmed
            as in :func:`learning.preprocessing.prepare`).
        timing_spread: relative spread of a demonstration's duration (the phase prior
            of :meth:`identify`).
        prior_demos: weight of the pooled variance in a context's variance, in
            demonstrations.
        velocity_weight: weight of the rates of change against the poses (0: poses only).
        mean_shrinkage: shrink the context means towards their common mean.
        equal_counts: score every context (the categories, the novelty and the phase)
            as if taught as often as the average context, rather than by its own
            number of demonstrations.
    """

    def __init__(
        self,
        noise_position: float = 0.005,
        noise_rotation: float = 0.03,
        n_eff: float = 8.0,
        n_phase: int = 40,
        min_phase: float = 0.05,
        n_points: int = 30,
        novelty_threshold: float = 4.0,
        speed_threshold: float = 1e-2,
        timing_spread: float = 0.25,
        prior_demos: float = 2.0,
        velocity_weight: float = 1.0,
        mean_shrinkage: bool = True,
        equal_counts: bool = True,
    ):
        self.noise_position = noise_position
        self.noise_rotation = noise_rotation
        self.n_eff = n_eff
        self.n_phase = n_phase
        self.min_phase = min_phase
        self.n_points = n_points
        self.novelty_threshold = novelty_threshold
        self.speed_threshold = speed_threshold
        self.timing_spread = timing_spread
        self.prior_demos = prior_demos
        self.velocity_weight = velocity_weight
        self.mean_shrinkage = mean_shrinkage
        self.equal_counts = equal_counts

    def fit(self, data: TrajectorySet, schema: ContextSchema) -> ContextIdentifier:
        """Store the mean and variance of every demonstrated context; return self.

        Raises:
            ValueError: no demonstration, or contexts that do not fit the schema.
        """
        if data.n_demos == 0:
            raise ValueError("data: need at least one demonstration")
        groups = data.context_groups()
        m = data.x.shape[2]
        q = pose_quantities(m)
        floor = np.full(m, self.noise_position**2)
        if q is not None:
            floor[q == 1] = self.noise_rotation**2
        x = data.x
        if self.velocity_weight > 0:
            # The rates of change on normalized time: where a motion turns is visible
            # in its velocity before the pose has moved away (per unit of progress).
            x = np.concatenate([x, np.gradient(x, data.t, axis=1)], axis=2)
            floor = np.r_[floor, floor * VELOCITY_FLOOR**2]
        self.schema_ = schema
        self.t_ = data.t.copy()
        self.means_ = np.array([x[g].mean(axis=0) for g in groups])
        counts = np.array([len(g) for g in groups], dtype=float)
        # Sample variances (ddof 1) of every context, shrunk towards the variance
        # pooled over the contexts: with two or three demonstrations per context a
        # context's own variance is too rough to weigh residuals with; the prior
        # counts as ``prior_demos`` demonstrations (a normal–inverse-gamma posterior).
        sq = np.array(
            [((x[g] - mu) ** 2).sum(axis=0) for g, mu in zip(groups, self.means_, strict=True)]
        )
        dof = counts - 1.0
        pooled = sq.sum(axis=0) / dof.sum() if dof.sum() > 0 else np.zeros(sq.shape[1:])
        nu0 = float(self.prior_demos)
        shrunk = (nu0 * pooled[None] + sq) / np.maximum(nu0 + dof, 1e-12)[:, None, None]
        # Predictive of a new demonstration: the mean is only known from n_k of them.
        # The floor (sensor and hand noise) is not: a context of fewer demonstrations
        # must not explain a variable that never moves worse than one of more.
        pool = [np.arange(len(groups))] if self.mean_shrinkage and len(groups) > 1 else []
        # The real variables are estimated from the unshrunk means of the poses alone:
        # neighbouring values of a real variable differ a little everywhere, which
        # the shrinkage and the noisier rates would blur; the categories (and the
        # novelty and the phase) use the shrunk means and the rates.
        self.real_model_ = _shrink_means(self.means_, shrunk, pooled, counts, [], floor)
        # The contexts are scored as if each had been taught equally often: how often
        # the teacher showed a context is no evidence about a new motion, but through
        # the variance of the mean and the degrees of freedom it would favour the
        # context taught more often on every variable where the contexts do not differ.
        scored = np.full_like(counts, counts.mean()) if self.equal_counts else counts
        self.means_, self.vars_ = _shrink_means(self.means_, shrunk, pooled, scored, pool, floor)
        self.dof_ = np.maximum(nu0 + scored - 1.0, 1.0)
        self.contexts_ = [
            schema.validate(data.contexts[g[0]]) if data.contexts else {} for g in groups
        ]
        self.labels_ = [
            (data.labels[g[0]] if data.labels and data.labels[g[0]] else f"context {i}")
            for i, g in enumerate(groups)
        ]
        self.n_dims_ = m
        durations = np.asarray(data.durations, dtype=float)
        self.durations_ = (
            np.array([durations[g].mean() for g in groups])
            if len(durations) == data.n_demos
            else np.zeros(len(groups))
        )
        return self

    # -- identification ---------------------------------------------------------------
    def distances(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``D_k(φ)`` for every context and tried phase (partial poses, in time).

        Args:
            poses: the partial motion's poses sampled uniformly in time, shape (n, M),
                rotations as so(3) vectors (made continuous here), n >= 2.

        Returns:
            ``(D (K, n_phase), phases (n_phase,))``.
        """
        d, _, phases = self._compare(poses)
        return d, phases

    def log_likelihoods(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the mean log predictive density per sample and variable, ``(K, n_phase)``.

        Under context ``k`` a variable of a new demonstration at a time is Student-t
        distributed with the context's mean, its shrunk predictive variance and
        ``ν_k = prior_demos + n_k − 1`` degrees of freedom (``n_k`` the mean number of
        demonstrations per context with ``equal_counts``) (the posterior predictive
        of a normal with unknown mean and variance). Unlike ``D_k`` this counts the
        spread of a context: a context whose demonstrations vary (a tilt the teacher
        may or may not make) explains a motion without that variation worse than a
        context whose demonstrations never show it.

        Returns:
            ``(log density (K, n_phase), phases (n_phase,))``.
        """
        _, ll, phases = self._compare(poses)
        return ll, phases

    def _compare(
        self,
        poses: np.ndarray,
        model: tuple[np.ndarray, np.ndarray] | None = None,
        velocity_weight: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self._check_fitted()
        means, variances = (self.means_, self.vars_) if model is None else model
        poses = np.asarray(poses, dtype=float)
        if poses.ndim != 2 or poses.shape[1] != self.n_dims_ or len(poses) < 2:
            raise ValueError(f"poses: expected shape (n >= 2, {self.n_dims_}), got {poses.shape}")
        if not np.all(np.isfinite(poses)):
            raise ValueError("poses: contains NaN or inf")
        poses = continuous_poses(poses) if self.n_dims_ % 6 == 0 else poses
        u = np.linspace(0.0, 1.0, len(poses))
        s = np.linspace(0.0, 1.0, self.n_points)
        obs = np.stack([np.interp(s, u, poses[:, j]) for j in range(self.n_dims_)], axis=1)
        phases = np.linspace(self.min_phase, 1.0, self.n_phase)
        rate = np.gradient(obs, s, axis=0) if self.velocity_weight > 0 else None
        m = self.n_dims_
        weight = np.ones(means.shape[2])
        weight[m:] = self.velocity_weight if velocity_weight is None else velocity_weight
        nu = self.dof_[:, None, None]
        const = gammaln((nu + 1.0) / 2.0) - gammaln(nu / 2.0) - 0.5 * np.log(nu * np.pi)
        dist = np.empty((len(means), len(phases)))
        loglik = np.empty_like(dist)
        for i, phi in enumerate(phases):
            tq = s * phi
            x = obs if rate is None else np.concatenate([obs, rate / phi], axis=1)
            # Reference mean and variance at the phases tq, every context and variable.
            mu = _interp_rows(self.t_, means, tq)
            var = _interp_rows(self.t_, variances, tq)
            r2 = (x[None] - mu) ** 2 / var
            dist[:, i] = np.mean(r2[..., :m], axis=(1, 2))
            logpdf = const - 0.5 * np.log(var) - 0.5 * (nu + 1.0) * np.log1p(r2 / nu)
            loglik[:, i] = np.mean(logpdf @ weight, axis=1) / m
        return dist, loglik, phases

    def identify(self, poses: np.ndarray, elapsed: float | None = None) -> Identification:
        """Return the identified context of a partial motion (poses sampled uniformly in time).

        Args:
            poses: shape (n, M), from the start of the motion.
            elapsed: duration of the partial motion (s). With it, the phase a context
                has reached is expected near ``elapsed / T_k`` (``T_k`` its mean
                demonstrated duration), with the relative spread ``timing_spread``
                of a teacher's timing; without it every phase is equally likely.
        """
        d, ll, phases = self._compare(poses)
        prior = np.zeros((len(d), len(phases)))
        if elapsed is not None and np.all(self.durations_ > 0):
            if not np.isfinite(elapsed) or elapsed <= 0:
                raise ValueError(f"elapsed: must be a positive duration, got {elapsed}")
            expect = np.minimum(float(elapsed) / self.durations_, 1.0)[:, None]
            prior = -0.5 * ((phases[None] - expect) / (self.timing_spread * expect)) ** 2
        post, best_phase = self._posterior(ll, prior)
        post_real = None
        rows = np.arange(len(d))
        d_best = d[rows, best_phase]
        categorical: dict[str, dict[str, float]] = {}
        real: dict[str, RealEstimate] = {}
        context: dict[str, Any] = {}
        for v in self.schema_.variables:
            if v.kind == "categorical":
                probs = {c: 0.0 for c in v.categories}
                for p, ctx in zip(post, self.contexts_, strict=True):
                    probs[ctx[v.name]] += float(p)
                categorical[v.name] = probs
                context[v.name] = max(probs, key=probs.get)
            else:
                vals = np.array([float(ctx[v.name]) for ctx in self.contexts_])
                if post_real is None:
                    ll_real = self._compare(poses, self.real_model_, velocity_weight=0.0)[1]
                    post_real = self._posterior(ll_real, prior)[0]
                mean = float(post_real @ vals)
                std = float(np.sqrt(max(post_real @ (vals - mean) ** 2, 0.0)))
                real[v.name] = RealEstimate(mean, std)
                context[v.name] = mean
        k = int(np.argmax(post))
        return Identification(
            categorical=categorical,
            real=real,
            context=context,
            novelty=float(d_best[k]),
            novel=bool(d_best[k] > self.novelty_threshold),
            phase=float(phases[best_phase[k]]),
            posterior={lab: float(p) for lab, p in zip(self.labels_, post, strict=True)},
        )

    def _posterior(self, ll: np.ndarray, prior: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the context posterior and each context's best phase index."""
        score = self.n_eff * self.n_dims_ * ll + prior
        best = np.argmax(score, axis=1)
        loglik = score[np.arange(len(score)), best]
        post = np.exp(loglik - loglik.max())
        return post / post.sum(), best

    def identify_demonstration(self, demo: Demonstration, fraction: float = 1.0) -> Identification:
        """Identify a demonstration from the first ``fraction`` of its motion.

        The still period at its start is trimmed as in preprocessing (and, for a
        complete demonstration, the one at its end); then the first ``fraction`` of
        the motion's duration is resampled uniformly in time and identified.

        Raises:
            ValueError: ``fraction`` outside (0, 1], or a demonstration of other frames.
        """
        if not 0.0 < float(fraction) <= 1.0:
            raise ValueError(f"fraction: must lie in (0, 1], got {fraction}")
        a, b = active_span(demo.v, self.speed_threshold)
        t, poses = demo.t[a : b + 1], np.asarray(demo.poses)[a : b + 1]
        if len(t) < 2:
            t, poses = demo.t, np.asarray(demo.poses)
        end = t[0] + float(fraction) * (t[-1] - t[0])
        keep = t <= end + 1e-12
        t, poses = t[keep], poses[keep]
        if len(t) < 2:
            raise ValueError("fraction: too short a part of the motion (fewer than 2 samples)")
        grid = np.linspace(t[0], t[-1], max(len(t), 2))
        uniform = np.stack([np.interp(grid, t, poses[:, j]) for j in range(poses.shape[1])], 1)
        return self.identify(uniform, elapsed=float(t[-1] - t[0]))

    def _check_fitted(self) -> None:
        if not hasattr(self, "means_"):
            raise RuntimeError("ContextIdentifier is not fitted; call fit first")


def _shrink_means(
    means: np.ndarray,
    var: np.ndarray,
    pooled: np.ndarray,
    counts: np.ndarray,
    groups: Sequence[np.ndarray],
    floor: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Return the context means shrunk within ``groups`` and their predictive variances.

    Empirical Bayes per time and variable: the means of a group's contexts scatter
    by the effect τ² between them plus ``W / n_k`` of sampling noise (``W`` the
    pooled within-context variance); τ² is the groups' mean scatter less that
    noise. A context's mean is pulled to its group's mean by ``1 − λ_k``,
    ``λ_k = τ² / (τ² + W / n_k)``, and its predictive variance is its own variance
    plus the posterior variance of its mean ``λ_k W / n_k`` plus the floor. Where
    the contexts do not differ beyond the noise of two or three demonstrations,
    they are not told apart by those chance differences. Contexts in no group
    keep their means (variance of the mean ``var / n_k``).
    """
    out = means.copy()
    mean_var = var / counts[:, None, None]
    if groups:
        noise = pooled / counts.mean()
        between = np.mean([means[g].var(axis=0, ddof=1) for g in groups], axis=0)
        tau2 = np.maximum(between - noise, 0.0)
        for g in groups:
            centre = means[g].mean(axis=0)
            w = pooled[None] / counts[g][:, None, None]
            lam = tau2[None] / (tau2[None] + w + 1e-30)
            out[g] = centre[None] + lam * (means[g] - centre[None])
            mean_var[g] = lam * w
    return out, var + mean_var + floor


def _interp_rows(t: np.ndarray, values: np.ndarray, tq: np.ndarray) -> np.ndarray:
    """Interpolate ``values`` (K, S, M) on time ``t`` at ``tq``; shape (K, len(tq), M)."""
    i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 2)
    w = ((tq - t[i]) / (t[i + 1] - t[i]))[None, :, None]
    return values[:, i] * (1.0 - w) + values[:, i + 1] * w


def identification_accuracy(
    ident: ContextIdentifier, demos: Sequence[Demonstration], fraction: float
) -> dict[str, float]:
    """Return the accuracy of each categorical variable on ``demos`` at ``fraction``."""
    hits: dict[str, list[bool]] = {}
    for demo in demos:
        res = ident.identify_demonstration(demo, fraction)
        for name in res.categorical:
            hits.setdefault(name, []).append(res.context[name] == demo.context[name])
    return {k: float(np.mean(v)) for k, v in hits.items()}
