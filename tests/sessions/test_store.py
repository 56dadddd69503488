import json
import sqlite3

import numpy as np
import pytest
from session_helpers import FRAMES, SCHEMA, make_arrays

from sessions import (
    SCHEMA_VERSION,
    Conflict,
    ContextError,
    ContextSchema,
    DemoArrays,
    InvalidInput,
    NotFound,
    SessionStore,
    read_parquet,
)
from sessions.migrations import MIGRATIONS, migrate, version


def test_context_schema_validates_and_names_fields():
    schema = ContextSchema.from_list(SCHEMA)
    assert schema.validate({"direction": "clockwise", "width": 0.4}) == {
        "width": 0.4,
        "direction": "clockwise",
    }
    assert schema.defaults() == {"width": pytest.approx(0.4), "direction": "clockwise"}
    cases = [
        ({"width": 0.6, "direction": "clockwise"}, "context.width"),
        ({"width": float("nan"), "direction": "clockwise"}, "context.width"),
        ({"width": True, "direction": "clockwise"}, "context.width"),
        ({"width": 0.4, "direction": "up"}, "context.direction"),
        ({"width": 0.4}, "context.direction"),
        ({"width": 0.4, "direction": "clockwise", "speed": 1}, "context.speed"),
    ]
    for ctx, field in cases:
        with pytest.raises(ContextError) as info:
            schema.validate(ctx)
        assert info.value.field == field
    with pytest.raises(ContextError, match="high"):
        ContextSchema.from_list([{"name": "w", "kind": "real", "low": 1, "high": 0}])
    with pytest.raises(ContextError, match="categories"):
        ContextSchema.from_list([{"name": "c", "kind": "categorical", "categories": ["a"]}])
    assert ContextSchema.from_list(schema.to_list()) == schema


def test_demo_arrays_reject_bad_input():
    good = make_arrays()
    with pytest.raises(InvalidInput, match="^t:"):
        DemoArrays(good.t[::-1], good.q, good.qd, good.pairs, good.poses, good.twists)
    q = good.q.copy()
    q[3, 1] = np.nan
    with pytest.raises(InvalidInput, match="^q:"):
        DemoArrays(good.t, q, good.qd, good.pairs, good.poses, good.twists)
    with pytest.raises(InvalidInput, match="^poses:"):
        DemoArrays(good.t, good.q, good.qd, good.pairs, good.poses[:, :2], good.twists)
    with pytest.raises(InvalidInput, match="^pairs:"):
        DemoArrays(good.t, good.q, good.qd, (("a", "a"),) * 3, good.poses, good.twists)


def test_parquet_round_trip_and_columns():
    arrays = make_arrays(n=37, nq=5, seed=3)
    back = read_parquet(arrays.to_parquet_bytes())
    assert back.equals(arrays)
    table = arrays.to_table()
    assert table.column_names[:3] == ["t", "q.0", "q.1"]
    assert "left_hand~right_hand.rz" in table.column_names
    assert "world~left_hand.wx" in table.column_names
    assert table.num_columns == 1 + 5 + 5 + 3 * 12
    np.testing.assert_array_equal(
        table.column("left_hand~right_hand.py").to_numpy(), arrays.poses[:, 2, 1]
    )
    rows = arrays.to_csv().splitlines()
    assert rows[0].split(",") == table.column_names
    assert float(rows[5].split(",")[7]) == arrays.qd[4, 1]
    assert DemoArrays.from_json(json.loads(json.dumps(arrays.to_json()))).equals(arrays)
    with pytest.raises(InvalidInput, match="file"):
        read_parquet(b"PAR1 not really")


def test_session_crud_and_demonstrations(store, session):
    assert store.list_sessions() == [session]
    a = make_arrays(seed=1)
    d = store.add_demonstration(session.id, a, {"width": 0.3, "direction": "clockwise"}, "R11")
    assert d.n_samples == 50 and d.duration == pytest.approx(1.0)
    assert store.load_demonstration(session.id, d.id).equals(a)
    d2 = store.relabel_demonstration(
        session.id, d.id, label="R12", context={"width": 0.35, "direction": "clockwise"}
    )
    assert (d2.label, d2.context["width"]) == ("R12", 0.35)
    s2 = store.update_session(session.id, name="renamed")
    assert s2.name == "renamed" and s2.robot == "dual_panda"
    store.delete_demonstration(session.id, d.id)
    assert store.list_demonstrations(session.id) == []
    assert not (store.session_dir(session.id) / d.file).exists()
    store.delete_session(session.id)
    assert store.list_sessions() == []
    with pytest.raises(NotFound):
        store.get_session(session.id)


def test_rejected_changes_store_nothing(store, session):
    a = make_arrays()
    before = sorted(p.name for p in store.data_dir.rglob("*") if p.is_file())
    for width in (9.0, 10**400, float("inf"), "0.4"):
        with pytest.raises(InvalidInput, match="context.width") as info:
            store.add_demonstration(session.id, a, {"width": width, "direction": "clockwise"})
        assert info.value.field == "context.width"
    bad_schemas = [
        ([SCHEMA[0] | {"high": 10**400}], "context_schema.width.high"),
        ([SCHEMA[0] | {"unit": "m\x00"}], "context_schema.width.unit"),
        (
            [SCHEMA[1] | {"categories": ["cw", "abc\u202egpj"]}],
            "context_schema.direction.categories.1",
        ),
    ]
    for items, field in bad_schemas:
        with pytest.raises(InvalidInput) as info:
            store.create_session("x", "panda", FRAMES, items)
        assert info.value.field == field
    with pytest.raises(InvalidInput, match="pairs"):
        store.add_demonstration(
            session.id,
            make_arrays(frames=["world", "left_hand"]),
            {"width": 0.4, "direction": "clockwise"},
        )
    with pytest.raises(InvalidInput, match="task_frames"):
        store.create_session("x", "panda", ["hand"], SCHEMA)
    with pytest.raises(Conflict):
        store.create_session("x", "panda", FRAMES, SCHEMA, session_id=session.id)
    d = store.add_demonstration(session.id, a, {"width": 0.4, "direction": "clockwise"})
    with pytest.raises(InvalidInput, match="rejects demonstration"):
        store.update_session(session.id, context_schema=[SCHEMA[0]])
    assert store.get_session(session.id).context_schema == session.schema.to_list()
    with pytest.raises(InvalidInput, match="context.direction"):
        store.relabel_demonstration(session.id, d.id, context={"width": 0.4, "direction": "x"})
    assert store.get_demonstration(session.id, d.id).context["direction"] == "clockwise"
    after = sorted(p.name for p in store.data_dir.rglob("*") if p.is_file())
    assert len(after) == len(before) + 1  # only the accepted demonstration's file


def test_models_reproductions_and_jobs(store, session):
    m = store.add_model(session.id, "GMRPolicy", b"{}", ext="json", metrics={"mae": 0.01})
    assert store.model_bytes(session.id, m.id) == b"{}"
    r = store.add_reproduction(
        session.id,
        m.id,
        {"width": 0.42, "direction": "clockwise"},
        {"t": [0.0, 1.0], "x": [[0.0], [1.0]]},
    )
    assert store.reproduction_result(session.id, r.id)["x"] == [[0.0], [1.0]]
    with pytest.raises(InvalidInput, match="result"):
        store.add_reproduction(
            session.id, m.id, {"width": 0.4, "direction": "clockwise"}, {"x": float("nan")}
        )
    job = store.create_job("fit", {"grid": {}}, session.id)
    assert job.state == "queued" and job.progress == 0.0
    job = store.update_job(job.id, state="running", progress=1.7, message="fold 3/3")
    assert (job.state, job.progress, job.started is not None) == ("running", 1.0, True)
    with pytest.raises(InvalidInput, match="state"):
        store.update_job(job.id, state="exploded")


def test_restart_keeps_everything_and_fails_interrupted_jobs(tmp_path):
    data = tmp_path / "d"
    with SessionStore(data) as s:
        sess = s.create_session("rotate", "dual_panda", FRAMES, SCHEMA)
        arrays = make_arrays(seed=5)
        demo = s.add_demonstration(sess.id, arrays, {"width": 0.5, "direction": "anticlockwise"})
        done = s.create_job("fit", {}, sess.id)
        s.update_job(done.id, state="succeeded", progress=1.0, result={"model": "m"})
        running = s.create_job("fit", {}, sess.id)
        s.update_job(running.id, state="running", progress=0.4)
        # a crash between a file write and its row leaves an unreferenced file
        (s.session_dir(sess.id) / "demos" / "0123456789ab.parquet").write_bytes(b"partial")
    with SessionStore(data) as s:
        assert s.get_session(sess.id).to_dict() | {"updated": 0} == sess.to_dict() | {"updated": 0}
        assert s.load_demonstration(sess.id, demo.id).equals(arrays)
        assert s.get_job(done.id).state == "succeeded"
        failed = s.get_job(running.id)
        assert failed.state == "failed" and "interrupted" in failed.error
        assert s.recovered_jobs == [running.id]
        assert sorted(p.name for p in (s.session_dir(sess.id) / "demos").iterdir()) == [
            f"{demo.id}.parquet"
        ]


def test_migration_from_version_1_keeps_rows(tmp_path):
    path = tmp_path / "d" / "studio.sqlite"
    path.parent.mkdir()
    conn = sqlite3.connect(path, isolation_level=None)
    migrate(conn, target=1)
    assert version(conn) == 1
    conn.execute(
        "INSERT INTO sessions VALUES ('aaaaaaaaaaaa','old','panda',?,?,'',1.0,1.0)",
        (json.dumps(["world", "hand"]), json.dumps(SCHEMA)),
    )
    conn.execute(
        "INSERT INTO demonstrations VALUES ('bbbbbbbbbbbb','aaaaaaaaaaaa','d',?,5,1.0,"
        "'demos/bbbbbbbbbbbb.parquet','x',2.0)",
        (json.dumps({"width": 0.4, "direction": "clockwise"}),),
    )
    conn.close()
    with SessionStore(tmp_path / "d") as s:
        assert s.migrated_from == 1 and SCHEMA_VERSION == len(MIGRATIONS) == 3
        assert s.get_session("aaaaaaaaaaaa").name == "old"
        rows = s._rows("SELECT source FROM demonstrations")
        assert [r[0] for r in rows] == ["recorded"]
