"""The Rotate Object example data set, regenerated from a seed.

:func:`rotate_object_example` returns what a session of the studio needs — name,
robot, task frames, context schema (the session store's list format) and the
demonstrations as plain arrays — without importing the session store (learning
does not depend on sessions). The studio's shipped example
``sessions/examples/rotate_object.wbcs`` (demonstrations plus a fitted model) is
rebuilt from it by ``wbc-studio make-examples`` (:mod:`server.examples`); a bare
archive of demonstrations comes from :func:`server.examples.write_archive`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from . import family, generate
from .dual_arm import RotateObject

__all__ = ["ARM_EXAMPLES", "ExampleSession", "family_example", "rotate_object_example"]

#: the contexts of the example: both arms, all widths, both directions (R11…R25)
EXAMPLE_CONTEXTS = ("R11", "R12", "R13", "R14", "R15", "R21", "R22", "R23", "R24", "R25")


@dataclass
class ExampleSession:
    """A session's content in plain data.

    Attributes:
        name: display name.
        robot: catalog robot.
        task_frames: recorded task frames.
        context_schema: variables in the session store's list format.
        description: free text.
        demos: per demonstration a dict with ``t, q, qd`` (arrays), ``pairs``,
            ``poses``, ``twists`` (N, P, 6), ``context`` and ``label``.
    """

    name: str
    robot: str
    task_frames: list[str]
    context_schema: list[dict[str, Any]]
    description: str
    demos: list[dict[str, Any]] = field(default_factory=list)


def _demos(name: str, contexts: Sequence[str], n: int, seed: int, stride: int) -> list[dict]:
    by_ctx = generate(name, contexts, n=n, seed=seed)
    demos = []
    for c in contexts:
        for d in by_ctx[c]:
            sl = slice(0, None, int(stride))
            p = len(d.pairs)
            demos.append(
                {
                    "t": d.t[sl],
                    "q": d.q[sl],
                    "qd": d.v[sl],
                    "pairs": d.pairs,
                    "poses": d.poses[sl].reshape(-1, p, 6),
                    "twists": d.twists[sl].reshape(-1, p, 6),
                    "context": dict(d.context),
                    "label": c,
                }
            )
    return demos


#: the example sessions of the arms added by spec files: family -> contexts taught
#: (every other table height and both sides; the ones left out are unseen contexts)
ARM_EXAMPLES = {
    "place_object@ur5": ("P11", "P13", "P15", "P21", "P23", "P25"),
    "wipe@ur5": ("W11", "W13", "W15", "W21", "W31"),
    "place_object@so_arm": ("P11", "P13", "P15", "P21", "P23", "P25"),
    "place_object@dual_ur5": ("P11", "P13", "P15", "P21", "P23", "P25"),
    "place_object@panda": ("P11", "P13", "P15", "P21", "P23", "P25"),
    # a closed-loop elbow, demonstrated in actuation space (:mod:`.hybrid_arm`)
    "place_object@hybrid_elbow_arm": ("P11", "P13", "P15", "P21", "P23", "P25"),
    # legs on closed-loop ankles, standing on actuation-space TSID (:mod:`.hybrid_legs`);
    # shipped with the arms' examples, seeded for their robot alike
    "squat@hybrid_ankle_legs": ("S1", "S3", "S5"),
}


def family_example(name: str, contexts: Sequence[str], n: int = 2, seed: int = 0, stride: int = 4):
    """Return an example session of any task family: ``n`` demonstrations per context.

    Args:
        name: task family (``place_object@ur5`` for an arm family).
        contexts: context ids taught.
        n: demonstrations per context.
        seed: master seed of the demonstrator.
        stride: keep every ``stride``-th recorded sample.
    """
    fam = family(name)
    shown = ", ".join(contexts)
    return ExampleSession(
        name=f"{name.replace('_', ' ').title().replace('@', ' on ')} (example)",
        robot=fam.robot_name,
        task_frames=list(fam.frames),
        context_schema=fam.schema.to_list(),
        description=(
            f"{type(fam).__doc__.splitlines()[0]} Contexts {shown}: "
            + "; ".join(f"{c} {fam.descriptions[c]}" for c in contexts)
            + f". {n} demonstrations per context by the scripted demonstrator through the "
            f"WBC in simulation (seed {seed})."
        ),
        demos=_demos(name, contexts, n, seed, stride),
    )


def rotate_object_example(
    n: int = 10, seed: int = 0, contexts: Sequence[str] = EXAMPLE_CONTEXTS, stride: int = 2
) -> ExampleSession:
    """Return the Rotate Object example: ``n`` demonstrations per context from ``seed``.

    Args:
        n: demonstrations per context (thesis D = 10).
        seed: master seed of the demonstrator.
        contexts: context ids of table 4.2.
        stride: keep every ``stride``-th recorded sample (the recordings run at the
            250 Hz control rate; 125 Hz is plenty for S = 200 after resampling).
    """
    fam = RotateObject()
    demos = _demos(fam.name, contexts, n, seed, stride)
    return ExampleSession(
        name="Rotate Object (example)",
        robot=fam.robot_name,
        task_frames=list(fam.frames),
        context_schema=fam.schema.to_list(),
        description=(
            "Rotate Object (thesis table 4.2, R11–R25): both hands carry a box of width "
            "0.30–0.50 m from a random start to a goal and turn it by 90° about the forward "
            f"axis, clockwise or anticlockwise. {n} demonstrations per context, performed by "
            f"the scripted demonstrator through the WBC in simulation (seed {seed})."
        ),
        demos=demos,
    )
