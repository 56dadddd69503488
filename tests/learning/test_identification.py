"""Which context this is: identification of partial demonstrations."""

import numpy as np
import pytest

from learning.identification import ContextIdentifier
from learning.preprocessing import prepare
from tests.learning.toy import SCHEMA, make_set


@pytest.fixture(scope="module")
def toy_identifier():
    data = prepare(
        make_set([0.3, 0.4, 0.5], per_context=6, seed=0, start_spread=0.01), SCHEMA, n_samples=100
    )
    # The toy's demonstrations all last 3 s (no timing spread), and early in the motion
    # a wider context at a smaller phase looks like a narrower one: the phase prior
    # is what tells them apart.
    return ContextIdentifier(timing_spread=0.05).fit(data, SCHEMA)


@pytest.mark.parametrize("fraction", [0.5, 1.0])
def test_held_out_toy_demonstrations_are_identified(toy_identifier, fraction):
    held = make_set([0.3, 0.4, 0.5], per_context=3, seed=7, start_spread=0.01)
    width_errors = []
    for demo in held:
        res = toy_identifier.identify_demonstration(demo, fraction)
        assert res.context["direction"] == demo.context["direction"]
        assert res.categorical["direction"][demo.context["direction"]] > 0.9
        width_errors.append(abs(res.real["width"].mean - demo.context["width"]))
        assert sum(res.posterior.values()) == pytest.approx(1.0)
        assert not res.novel, res.novelty
        assert abs(res.phase - fraction) < 0.1
    # Half-way the widths 0.1 m apart differ by 0.2 rad of turn: at most one of the 18 is
    # taken for its neighbour; with the whole motion none is.
    width_errors = np.array(width_errors)
    assert np.mean(width_errors < 0.02) >= (1.0 if fraction == 1.0 else 0.9), width_errors


def test_a_motion_of_no_demonstrated_context_is_novel(toy_identifier):
    demo = make_set([0.4], directions=("cw",), per_context=1, seed=9, start_spread=0.01)[0]
    normal = toy_identifier.identify_demonstration(demo)
    assert not normal.novel, normal.novelty
    demo.poses = demo.poses.copy()
    demo.poses[:, :3] += np.linspace(0, 1, len(demo.t))[:, None] * [0.0, 0.0, 0.15]
    odd = toy_identifier.identify_demonstration(demo)
    assert odd.novel and odd.novelty > 5 * normal.novelty, (odd.novelty, normal.novelty)


def test_bad_input_names_the_field(toy_identifier):
    demo = make_set([0.4], directions=("cw",), per_context=1, seed=9)[0]
    with pytest.raises(ValueError, match="fraction"):
        toy_identifier.identify_demonstration(demo, 0.0)
    with pytest.raises(ValueError, match="poses"):
        toy_identifier.identify(np.zeros((5, 4)))
    with pytest.raises(ValueError, match="poses"):
        toy_identifier.identify(np.full((5, 6), np.nan))
    with pytest.raises(RuntimeError, match="not fitted"):
        ContextIdentifier().identify(np.zeros((5, 6)))


def test_identifies_a_scripted_demonstration_generated_for_its_context(tmp_path):
    """Train on the shipped example (scripted Rotate Object), identify a fresh one."""
    from learning.demonstrator import family
    from learning.demonstrator.runner import Demonstrator, context_seed
    from server.learn import to_demonstration
    from server.studio import example_archives
    from sessions import SessionStore, import_session

    archive = next(p for p in example_archives() if p.name == "rotate_object.wbcs")
    with SessionStore(tmp_path / "store") as store:
        session = import_session(store, archive.read_bytes())
        schema = session.schema
        demos = [
            to_demonstration(
                store.load_demonstration(session.id, d.id), session.task_frames, d.context, d.label
            )
            for d in store.list_demonstrations(session.id)
        ]
    ident = ContextIdentifier().fit(prepare(demos, schema, 100), schema)
    fam = family("rotate_object")
    # A seed no example demonstration used; R23: 0.40 m, anticlockwise, both arms.
    demo = Demonstrator(fam).perform("R23", context_seed(123, "rotate_object", "R23", 0)).demo
    res = ident.identify_demonstration(demo, 0.5)
    assert res.context["direction"] == "acw" and res.context["arms"] == "both"
    assert res.categorical["direction"]["acw"] > 0.9
    assert abs(res.real["width"].mean - 0.40) < 0.02, res.real
    assert not res.novel, res.novelty
