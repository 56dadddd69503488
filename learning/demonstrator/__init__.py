"""Scripted demonstrator: a virtual teacher that performs tasks through the WBC in simulation.

``generate(family, contexts, n=10, seed=0)`` returns ``n`` recorded
demonstrations per context (thesis: D = 10), from the cache when they exist
(:mod:`.cache`), otherwise performed by :class:`~.runner.Demonstrator` in worker
processes. Families: :data:`FAMILIES`.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import as_completed

from ..demonstration import Demonstration
from ..lifetime import worker_pool
from .base import TaskFamily
from .cache import load_cached, store

__all__ = ["FAMILIES", "family", "generate"]


def _families() -> dict[str, type[TaskFamily]]:
    from .dual_arm import Assembly, HumanRobotCollaboration, RotateObject
    from .humanoid import PlaceObject, RotatePanel, WipeWhiteboard

    return {
        c.name: c
        for c in (
            RotateObject,
            HumanRobotCollaboration,
            Assembly,
            RotatePanel,
            WipeWhiteboard,
            PlaceObject,
        )
    }


#: names of the task families (their classes are imported on first use)
FAMILIES = (
    "rotate_object",
    "hrc_carry",
    "assembly",
    "rotate_panel",
    "wipe_whiteboard",
    "place_object",
)


def family(name: str) -> TaskFamily:
    """Return the task family ``name``.

    Arm families carry their robot: ``place_object@ur5`` (:mod:`.arm`; on a closed-loop
    arm, :mod:`.hybrid_arm`); so do the
    humanoid families on another humanoid than g1: ``rotate_panel@talos``
    (:mod:`.humanoid_scaled`); the squat its legs: ``squat@hybrid_ankle_legs``
    (:mod:`.hybrid_legs`).

    Raises:
        KeyError: unknown family; the message lists the known ones.
    """
    if "@" in name:
        from .humanoid_scaled import HUMANOID_FAMILIES, humanoid_family

        if name.partition("@")[0] in HUMANOID_FAMILIES:
            return humanoid_family(name)
        if name.partition("@")[0] == "squat":  # legs on closed-loop ankles (:mod:`.hybrid_legs`)
            from .hybrid_legs import HybridLegsSquat

            return HybridLegsSquat(name.partition("@")[2])
        from .hybrid_arm import hybrid_arm_family, is_hybrid_arm

        if is_hybrid_arm(name.partition("@")[2]):
            return hybrid_arm_family(name)
        from .arm import arm_family

        return arm_family(name)
    fams = _families()
    if name not in fams:
        raise KeyError(f"family: unknown task family {name!r}; known: {sorted(fams)}")
    return fams[name]()


def _perform(name: str, context: str, seed: int, start: int, n: int) -> list[Demonstration]:
    from .hybrid_arm import HybridArmDemonstrator, HybridArmPlaceObject, HybridArmWipe
    from .hybrid_legs import HybridLegsDemonstrator, HybridLegsSquat
    from .runner import Demonstrator, context_seed

    fam = family(name)
    # a closed-loop robot is demonstrated by the actuation-space controller the studio runs
    hybrid = isinstance(fam, HybridArmPlaceObject | HybridArmWipe)
    if isinstance(fam, HybridLegsSquat):
        dem = HybridLegsDemonstrator(fam)
    else:
        dem = HybridArmDemonstrator(fam) if hybrid else Demonstrator(fam)
    return [
        dem.perform(context, context_seed(seed, name, context, i)).demo for i in range(start, n)
    ]


def generate(
    name: str,
    contexts: Sequence[str] | None = None,
    n: int = 10,
    seed: int = 0,
    n_jobs: int = 2,
    use_cache: bool = True,
) -> dict[str, list[Demonstration]]:
    """Return ``n`` demonstrations per context of family ``name``, generating what is missing.

    Args:
        name: task family (see :data:`FAMILIES`).
        contexts: context ids (default: all of the family).
        n: demonstrations per context.
        seed: master seed; demonstration ``i`` of a context depends only on
            ``(seed, family, context, i)``.
        n_jobs: worker processes for the missing demonstrations.
        use_cache: read and extend the on-disk cache.

    Raises:
        KeyError: unknown family or context.
        ValueError: ``n < 1``.
    """
    if int(n) < 1:
        raise ValueError(f"n: need at least one demonstration per context, got {n}")
    fam = family(name)
    contexts = list(fam.contexts) if contexts is None else list(contexts)
    for c in contexts:
        fam.context(c)
    have = {c: (load_cached(name, c, seed) if use_cache else []) for c in contexts}
    missing = [(c, len(have[c])) for c in contexts if len(have[c]) < n]
    if missing:

        def keep(c: str, demos: list[Demonstration]) -> None:
            have[c] = have[c] + demos
            if use_cache:
                store(name, c, seed, have[c])

        if n_jobs > 1 and len(missing) > 1:
            with worker_pool(min(n_jobs, len(missing))) as pool:  # die with this process
                futs = {pool.submit(_perform, name, c, seed, k, n): c for c, k in missing}
                for f in as_completed(futs):
                    keep(futs[f], f.result())
        else:
            for c, k in missing:
                keep(c, _perform(name, c, seed, k, n))
    return {c: have[c][:n] for c in contexts}
