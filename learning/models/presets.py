"""Settings the studio fits with when a request names none.

The classes' own defaults (one 50-component mixture over all constraint variables)
suit a large data set; a teaching session has a handful of demonstrations. The
presets here are the ones the chapter-4 reproductions (``experiments/chapter4``)
were run and checked with; their reports hold the comparisons behind each choice.
"""

from __future__ import annotations

__all__ = ["GMR_DEFAULTS", "PROMP_DEFAULTS", "REPRODUCTION"]

#: GMR settings of the reproductions: one DP-GMM per frame pair, the phase as an input
#: of the velocity regression, and a covariance regularization that keeps the regression
#: matrices of 12 + C dimensions estimable from a few demonstrations (see GMRPolicy).
#: One mixture over all 36 + C dimensions with a small regularization predicts, at the
#: states of an unseen demonstration, velocities off by more than the speed itself; a
#: smaller ``reg_covar`` lets regression noise through, a larger one blends distinct
#: demonstrations (the single-arm anticlockwise turns) away. Contexts are compared in the
#: metric learned from the demonstrations (``context_metric="relevance"``,
#: :mod:`learning.models.context_metric`), so that a hand ignores context entries that do
#: not change what it does.
REPRODUCTION: dict = {
    "factorize": "pair",
    "phase_input": True,
    "reg_covar": 0.2,
    "context_metric": "relevance",
}

#: hyper-parameters of a studio GMR fit (:class:`~learning.models.gmr_policy.GMRPolicy`)
GMR_DEFAULTS: dict = {
    "n_components": 10,
    "context_reg": 0.3,
    "max_iter": 200,
    "random_state": 0,
    **REPRODUCTION,
}

#: hyper-parameters of a studio ProMP fit (:class:`~learning.models.promp.ProMPPolicy`)
PROMP_DEFAULTS: dict = {"n_basis": 15, "n_components": 3, "context_reg": 0.3, "random_state": 0}
