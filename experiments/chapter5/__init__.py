"""The experiments of thesis chapter 5: GA over WBC parameters and CMA-ES over priorities.

:mod:`.scenarios` builds the simulated task set-ups; :mod:`.optimization` runs
``avoidance`` and ``priority-functions``.
"""
