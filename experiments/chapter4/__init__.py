"""The experiments of thesis chapter 4 on the simulated robots (``wbc-studio experiment NAME``).

Each module has ``run(out_dir, quick=False) -> {"metrics", "checks"}`` and writes
its PNG plots into ``out_dir``: ``size``, ``direction``, ``start_poses``,
``learning_curves``, ``priorities``, ``prioritization``, ``gmr_vs_promp``,
``humanoid``. :func:`~.summary.write_summary` writes the README of a full run.
"""
