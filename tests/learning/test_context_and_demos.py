import numpy as np
import pytest

from learning.context import ContextError, ContextSchema, ContextVariable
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


HUGE = 10**400  # a JSON integer beyond the float range


@pytest.mark.parametrize(
    "value, reason",
    [
        (HUGE, "finite"),
        (-HUGE, "finite"),
        (float("inf"), "finite"),
        (float("nan"), "finite"),
        (True, "number"),
        ("0.3", "number"),
        (None, "number"),
        (0.61, "outside"),
    ],
)
def test_bad_real_value_is_a_context_error_naming_the_field(value, reason):
    with pytest.raises(ContextError, match=reason) as info:
        SCHEMA.validate({"width": value, "direction": "cw"})
    assert info.value.field == "context.width"
    assert isinstance(info.value, ValueError)


REAL = {"name": "w", "kind": "real", "low": 0, "high": 1}
CAT = {"name": "c", "kind": "categorical", "categories": ["a", "b"]}


@pytest.mark.parametrize(
    "item, field",
    [
        (REAL | {"high": HUGE}, "context_schema.w.high"),
        (REAL | {"low": -HUGE}, "context_schema.w.low"),
        (REAL | {"high": float("inf")}, "context_schema.w.high"),
        (REAL | {"low": float("nan")}, "context_schema.w.low"),
        (REAL | {"high": 0}, "context_schema.w.high"),
        (REAL | {"low": 2}, "context_schema.w.high"),
        ({"name": "w", "kind": "real", "high": 1}, "context_schema.w.low"),
        (REAL | {"default": 2}, "context_schema.w.default"),
        (REAL | {"categories": ["a", "b"]}, "context_schema.w.categories"),
        (REAL | {"kind": "vector"}, "context_schema.w.kind"),
        (REAL | {"colour": 1}, "context_schema.w"),
        (REAL | {"name": "1w"}, "context_schema.name"),
        (CAT | {"categories": ["a", "a"]}, "context_schema.c.categories"),
        (CAT | {"categories": ["a"]}, "context_schema.c.categories"),
        (CAT | {"categories": ["a", ""]}, "context_schema.c.categories"),
        (CAT | {"low": 0}, "context_schema.c.low"),
        (CAT | {"default": "z"}, "context_schema.c.default"),
        ("w", "context_schema"),
    ],
)
def test_bad_schema_is_a_context_error_naming_the_field(item, field):
    with pytest.raises(ContextError) as info:
        ContextSchema.from_list([item])
    assert info.value.field == field


def test_schema_json_form_defaults_and_older_range_form():
    items = [
        {"name": "w", "kind": "real", "unit": "m", "low": 0.2, "high": 0.6},
        {"name": "d", "kind": "categorical", "categories": ["cw", "ccw"], "default": "ccw"},
    ]
    schema = ContextSchema.from_list(items)
    assert schema.to_list() == [
        items[0] | {"default": 0.4},
        items[1] | {"unit": ""},
    ]
    assert schema.defaults() == {"w": 0.4, "d": "ccw"}
    assert schema["w"].range == (0.2, 0.6) and (schema["w"].low, schema["w"].high) == (0.2, 0.6)
    assert ContextSchema.from_dict(schema.to_dict()) == schema
    # model files of earlier releases wrote a variable as {name, kind, unit, range, categories}
    older = {
        "variables": [
            {"name": "w", "kind": "real", "unit": "m", "range": [0.2, 0.6], "categories": []},
            {"name": "d", "kind": "categorical", "range": None, "categories": ["cw", "ccw"]},
        ]
    }
    assert ContextSchema.from_dict(older) == ContextSchema.from_list(
        items[:1] + [items[1] | {"default": "cw"}]
    )
    with pytest.raises(ContextError) as info:
        ContextSchema.from_list(items + [items[0]])
    assert info.value.field == "context_schema"
    with pytest.raises(ContextError) as info:
        schema.validate(["w", "d"])
    assert info.value.field == "context"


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
