"""Learning task constraints and priorities from demonstrations (thesis chapters 4 and 5).

Modules (chapter 4):

- ``so3``: log/exp maps and continuous rotation-vector trajectories (4.3-4.5).
- ``context``: context variables (real, categorical) and the encoding κ (4.4.1).
- ``demonstration``: recorded demonstrations of relative poses/twists (4.4, 4.6).
- ``recorder``: sampling a running robot model with pinocchio.
- ``preprocessing``: trimming, resampling, continuity, z-scoring (4.4.2, 6.2.3).
- ``models``: DP-GMM/GMR (Algorithm 1), ProMP (4.6) and the baselines (4.5.4).
- ``selection``: grid search with leave-one-context-out cross-validation.
- ``persistence``: model files with arrays and JSON only.
"""
