import numpy as np
import pytest

from learning.context import ContextSchema, ContextVariable
from learning.demonstration import Demonstration, constraint_names, frame_pairs
from tests.learning.toy import SCHEMA


def test_encoding_matches_table_4_1():
    schema = ContextSchema(
        (
            ContextVariable("width", "real", "m", (0.2, 0.6)),
            ContextVariable("tilt", "categorical", categories=("yes", "no")),
            ContextVariable("arm", "categorical", categories=("right", "left")),
        )
    )
    k1 = schema.encode({"width": 0.3, "tilt": "yes", "arm": "left"})
    assert np.array_equal(k1, [0.3, 1, 0, 0, 1])
    assert schema.dim == 5
    assert schema.decode(k1) == {"width": 0.3, "tilt": "yes", "arm": "left"}
    assert ContextSchema.from_dict(schema.to_dict()) == schema


@pytest.mark.parametrize(
    "ctx, field",
    [
        ({"width": 0.9, "direction": "cw"}, "width"),
        ({"width": 0.3, "direction": "up"}, "direction"),
        ({"width": float("nan"), "direction": "cw"}, "width"),
        ({"width": 0.3}, "direction"),
        ({"width": 0.3, "direction": "cw", "speed": 1}, "speed"),
    ],
)
def test_bad_context_names_the_field(ctx, field):
    with pytest.raises(ValueError, match=field):
        SCHEMA.encode(ctx)


def make(n=5, frames=("a", "b", "c")):
    p = 3 * 6
    t = np.linspace(0, 1, n)
    return dict(
        t=t,
        q=np.zeros((n, 2)),
        v=np.zeros((n, 2)),
        frames=list(frames),
        poses=np.zeros((n, p)),
        twists=np.zeros((n, p)),
        context={"width": 0.3, "direction": "cw"},
    )


def test_pairs_and_dimension_eq_4_6():
    frames = ["base", "left", "right", "object"]
    assert frame_pairs(frames)[:3] == [("base", "left"), ("base", "right"), ("base", "object")]
    f = len(frames)
    assert len(constraint_names(frames)) == 3 * f * (f - 1)  # M = 3F!/(F-2)!


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda d: d["poses"].__setitem__((2, 3), np.nan), "poses"),
        (lambda d: d["v"].__setitem__((1, 0), np.inf), "v"),
        (lambda d: d["t"].__setitem__(3, d["t"][2]), "t"),
        (lambda d: d.__setitem__("twists", np.zeros((5, 12))), "twists"),
        (lambda d: d.__setitem__("q", np.zeros((4, 2))), "q"),
        (lambda d: d.__setitem__("context", {"width": 5.0, "direction": "cw"}), "context"),
    ],
)
def test_demonstration_validation_names_the_field(change, field):
    d = make()
    change(d)
    with pytest.raises(ValueError, match=field):
        Demonstration(**d).validate(SCHEMA)


def test_valid_demonstration_passes():
    demo = Demonstration(**make()).validate(SCHEMA)
    assert demo.pairs == [("a", "b"), ("a", "c"), ("b", "c")]
