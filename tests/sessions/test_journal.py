"""The recording journal: samples on disk within a flush period, torn rows dropped."""

import time

import numpy as np
import pytest

from sessions import InvalidInput, NotFound
from sessions.journal import (
    FLUSH_PERIOD_S,
    RecordingJournal,
    get_interrupted,
    list_interrupted,
    read_journal,
)


def test_samples_reach_the_disk_within_the_flush_period(tmp_path):
    j = RecordingJournal(tmp_path, "0123456789ab", {"w": 0.4}, "lab", nq=3, nv=2)
    rows = [(0.02 * k, np.arange(3) + k, -np.arange(2) - k) for k in range(10)]
    for t, q, v in rows:
        j.append(t, q, v)
    time.sleep(2.5 * FLUSH_PERIOD_S)
    rec = read_journal(j.path)  # read while the journal is still open, as after a crash
    assert rec.n_samples == 10 and rec.session_id == "0123456789ab" and rec.context == {"w": 0.4}
    assert np.array_equal(rec.q, np.stack([r[1] for r in rows]))
    assert np.array_equal(rec.qd, np.stack([r[2] for r in rows]))
    assert rec.duration == pytest.approx(0.18)
    assert [r.id for r in list_interrupted(tmp_path, {j.id})] == []
    assert [r.id for r in list_interrupted(tmp_path)] == [j.id]
    j.close(remove=False)
    with open(j.path, "ab") as f:  # a row torn by the crash
        f.write(b"\x00" * 13)
    assert get_interrupted(tmp_path, j.id).n_samples == 10
    j2 = RecordingJournal(tmp_path, "0123456789ab", {}, "", nq=3, nv=2)
    j2.close(remove=True)
    assert not j2.path.exists()


def test_bad_ids_and_files(tmp_path):
    with pytest.raises(InvalidInput, match="journal_id"):
        get_interrupted(tmp_path, "../etc/passwd")
    with pytest.raises(NotFound):
        get_interrupted(tmp_path, "0123456789ab")
    (tmp_path / "journal").mkdir()
    (tmp_path / "journal" / "0123456789ab.journal").write_bytes(b"not a journal\n")
    assert list_interrupted(tmp_path) == []
    with pytest.raises(InvalidInput, match="journal"):
        get_interrupted(tmp_path, "0123456789ab")
