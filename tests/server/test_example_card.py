"""The shipped Rotate Object example's model carries its model card."""

import numpy as np
import pytest

from learning.evaluation import ModelCard, loco_errors
from server.examples import _example_data, add_example_cards
from server.learn import model_from_bytes
from server.studio import example_archives
from sessions import SessionStore, import_session


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    archive = next(p for p in example_archives() if p.name == "rotate_object.wbcs")
    store = SessionStore(tmp_path_factory.mktemp("store"))
    # The import checks every file's SHA-256: the card lives in the manifest's model row.
    session = import_session(store, archive.read_bytes())
    yield store, session.id
    store.close()


def test_the_example_model_has_a_card_that_beats_the_baselines(example):
    store, sid = example
    (info,) = store.list_models(sid)
    card = ModelCard.from_dict(info.metrics["card"])
    assert card.n_demonstrations == 20 and card.n_contexts == 10
    assert len(card.per_context) == 10 and not card.flags
    assert info.metrics["loco_mae"] == pytest.approx(card.score)
    assert card.score == pytest.approx(np.mean([s.position_mae for s in card.per_context]))
    # The recommended default must beat both baselines on held-out contexts.
    assert 0.0 < card.score < min(card.baselines.values()) and card.score < 0.015
    assert set(card.per_pair) == {"base-left_hand", "base-right_hand", "left_hand-right_hand"}


def test_the_card_is_the_leave_one_context_out_score_of_the_shipped_data(example):
    store, sid = example
    (info,) = store.list_models(sid)
    card = ModelCard.from_dict(info.metrics["card"])
    model = model_from_bytes(store.model_bytes(sid, info.id))
    data, ids = _example_data(store, sid)
    assert ids == info.demonstrations
    # Independent of the stored card: two folds refitted here from the archive's data.
    groups = data.context_groups()[:2]
    direct = loco_errors(model, data, groups)
    for mine, stored in zip(direct, card.per_context[:2], strict=True):
        assert mine.context == stored.context
        assert mine.position_mae == pytest.approx(stored.position_mae, rel=1e-6)
    # A model that has its card is left alone.
    assert add_example_cards(store, sid) == 0
