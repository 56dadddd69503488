"""Models of task constraints and priorities: DP-GMM/GMR, ProMP and baselines (chapter 4)."""
