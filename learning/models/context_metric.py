"""A metric on the context vector κ learned from the demonstrations (section 4.4.1).

GMR compares contexts through the κ columns of its mixture: a query context is
reproduced by the components whose κ is near it. With every κ column z-scored,
"near" weighs each encoded entry equally, whatever it does to the motion. In
Rotate Object (table 4.2) the unseen context *anticlockwise, both arms, 0.30 m*
is then as far from *clockwise, both arms, 0.30 m* (one category changed) as
from *anticlockwise, left arm, 0.50 m* (a category and the width changed), and
the model follows the clockwise demonstration of the same width.

The demonstrations themselves say which entries matter for a frame pair: the
left hand moves the same way whether the right arm holds the other end or
rests (R15 against R32), but turns the other way with the other direction (R31
against R32). :func:`fit_context_scales` finds the diagonal metric
``d²(κ_a, κ_b) = Σ_j s_j² (κ_aj − κ_bj)²`` whose distances between the training
contexts best match (non-negative least squares) the squared distances between
their mean trajectories; an entry without effect gets ``s_j = 0`` and drops
out of every comparison. Distances are measured against the spread of the
demonstrations within a context (their mean squared deviation from the
context's mean trajectory), so ``d = 1`` means two contexts differ as much as
two demonstrations of one context typically do, whatever the units of κ and of
the pose. This is the diagonal form of metric learning, and the analogue of the
length scales that automatic relevance determination fits in a Gaussian
process.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import nnls

__all__ = ["ContextScales", "fit_context_scales", "kernel_regression"]

#: a squared scale below this fraction of the largest one marks an entry as irrelevant
IRRELEVANT = 1e-6
#: κ scale of an irrelevant entry: its z-score is ~0 for every context
IRRELEVANT_SCALE = 1e6
#: relative ridge on the squared scales (selects the minimum-norm NNLS solution)
RIDGE = 1e-10


class ContextScales(NamedTuple):
    """Result of :func:`fit_context_scales`.

    Attributes:
        weights: ``s_j`` per κ entry (per unit of κ, in units of the within-context
            spread), shape (C,).
        scale: divisor per κ entry, ``1/s_j`` (``IRRELEVANT_SCALE`` where ``s_j ≈ 0``).
        residual: RMS misfit of the squared distances (units of the spread²).
        n_contexts: distinct training contexts the metric was fitted on.
        spread: mean squared deviation of a demonstration from its context's mean
            trajectory (units of ``x``², summed over the variables); 1 where no
            context has repeated demonstrations, and the distances stay in units of x.
    """

    weights: np.ndarray
    scale: np.ndarray
    residual: float
    n_contexts: int
    spread: float


def mean_trajectories(
    x: np.ndarray, kappa: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """Return the distinct contexts (K, C), their mean trajectories (K, T, M) and the spread.

    Args:
        x: poses, shape (N, M), any scaling.
        kappa: context of every sample, shape (N, C).
        t: phase of every sample, shape (N,); samples of equal phase are averaged.

    Returns:
        ``(contexts, means, spread)``: ``spread`` is the mean over samples of the squared
        deviation from their context's mean at their phase, summed over the M
        variables (0 with one demonstration per context).
    """
    keys, inv = np.unique(np.round(kappa, 9), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    grid, ti = np.unique(np.round(t, 9), return_inverse=True)
    ti = ti.reshape(-1)
    sums = np.zeros((len(keys), len(grid), x.shape[1]))
    counts = np.zeros((len(keys), len(grid), 1))
    np.add.at(sums, (inv, ti), x)
    np.add.at(counts, (inv, ti), 1.0)
    # A context sampled on another phase grid leaves gaps: compare only shared phases.
    with np.errstate(invalid="ignore"):
        means = sums / counts
    spread = float(np.mean(np.sum((x - means[inv, ti]) ** 2, axis=1)))
    return keys, means, spread


def fit_context_scales(x: np.ndarray, kappa: np.ndarray, t: np.ndarray) -> ContextScales:
    """Fit the diagonal κ metric whose distances match the trajectory distances.

    Args:
        x: poses of the training samples, shape (N, M) (z-scored: every variable counts
            alike).
        kappa: their contexts, shape (N, C).
        t: their phases, shape (N,).

    Returns:
        The scales; with fewer than two distinct contexts every entry is irrelevant.
    """
    x, kappa, t = (np.asarray(a, dtype=float) for a in (x, kappa, t))
    c = kappa.shape[1]
    keys, means, spread = mean_trajectories(x, kappa, t)
    if len(keys) < 2:
        return ContextScales(np.zeros(c), np.full(c, IRRELEVANT_SCALE), 0.0, len(keys), 1.0)
    # Without repeated demonstrations (spread numerically 0) distances stay in x units.
    unit = spread if spread > 1e-12 * max(float(np.mean(np.sum(x * x, axis=1))), 1e-300) else 1.0
    rows, rhs = [], []
    for a in range(len(keys)):
        for b in range(a + 1, len(keys)):
            diff = means[a] - means[b]
            shared = np.all(np.isfinite(diff), axis=1)
            if not shared.any():
                continue
            rows.append((keys[a] - keys[b]) ** 2)
            # Summed over the pose variables, averaged over the phase.
            rhs.append(float(np.mean(np.sum(diff[shared] ** 2, axis=1))))
    a_mat, b_vec = np.array(rows), np.array(rhs) / unit
    # Entries that always change together (the one-hot columns of a category when only
    # two of its values were demonstrated) leave NNLS a choice of vertex: it would put
    # all weight on one of them, and an unseen value would then look exactly like one of
    # the demonstrated ones. A vanishing ridge selects the minimum-norm solution, which
    # shares the weight between them.
    ridge = RIDGE * max(float(np.trace(a_mat.T @ a_mat)) / c, 1e-300)
    s2, _ = nnls(np.vstack([a_mat, np.sqrt(ridge) * np.eye(c)]), np.r_[b_vec, np.zeros(c)])
    weights = np.sqrt(s2)
    residual = float(np.sqrt(np.mean((a_mat @ s2 - b_vec) ** 2)))
    relevant = s2 > IRRELEVANT * max(float(s2.max()), 1e-300)
    weights = np.where(relevant, weights, 0.0)
    scale = np.where(relevant, 1.0 / np.maximum(weights, 1e-300), IRRELEVANT_SCALE)
    return ContextScales(weights, scale, residual, len(keys), unit)


def kernel_regression(
    query: np.ndarray, contexts: np.ndarray, targets: np.ndarray, bandwidth2: float
) -> np.ndarray:
    """Nadaraya-Watson estimate at ``query`` with a Gaussian kernel on scaled contexts.

    Args:
        query: scaled context (C,).
        contexts: scaled training contexts (N, C).
        targets: their targets (N, M).
        bandwidth2: kernel variance (scaled κ units²).

    Returns:
        The kernel-weighted mean of ``targets``, shape (M,).
    """
    d2 = np.sum((np.asarray(contexts) - np.asarray(query)) ** 2, axis=1)
    w = np.exp(-0.5 * (d2 - d2.min()) / bandwidth2)
    return w @ np.asarray(targets) / w.sum()
