"""The experiments of thesis chapter 6: WBC in the actuation space of hybrid robots.

:mod:`.hybrid` runs ``hybrid-squat``, ``hybrid-elbow`` and ``hybrid-cost``.
"""
