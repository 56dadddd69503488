"""The shipped Rotate Object example: regenerated from a seed, importable by the store."""

from __future__ import annotations

import numpy as np

from learning.demonstrator.examples import rotate_object_example
from server.examples import write_archive


def test_example_archive_imports(tmp_path):
    from sessions import SessionStore, import_session

    ex = rotate_object_example(n=1, contexts=("R11", "R21"))
    assert [d["label"] for d in ex.demos] == ["R11", "R21"]
    path = write_archive(tmp_path / "ex.wbcs", ex)
    with SessionStore(tmp_path / "store") as store:
        info = import_session(store, path.read_bytes())
        demos = store.list_demonstrations(info.id)
        assert len(demos) == 2
        assert {d.label for d in demos} == {"R11", "R21"}
        arrays = store.load_demonstration(info.id, demos[0].id)
        src = next(d for d in ex.demos if d["label"] == demos[0].label)
        assert np.allclose(arrays.poses, src["poses"])
    # Same seed, same data.
    again = rotate_object_example(n=1, contexts=("R11",))
    assert np.array_equal(again.demos[0]["poses"], ex.demos[0]["poses"])
