"""Priority profiles are logged on the recording's time timeline (s), not the generation one."""

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from server.rerun_timeline import MAX_SAMPLES, TIME_TIMELINE, log_profiles


def test_profiles_sit_on_the_time_timeline_only(tmp_path):
    path = tmp_path / "job.rrd"
    rec = rr.RecordingStream("wbc-studio", recording_id="timeline-test")
    rec.set_sinks(rr.FileSink(str(path)))
    for g in range(4):  # a job's progress, as the optimize job logs it
        rec.set_time("generation", sequence=g)
        rec.log("cmaes/best", rr.Scalars(10.0 - g))
    t = np.linspace(0.0, 6.4, 200)  # s
    seed, optimized = np.sin(t) ** 2, np.cos(t) ** 2
    picked = log_profiles(
        rec, t, {"priorities/a~b/seed": seed, "priorities/a~b/optimized": optimized}
    )
    rec.flush()
    del rec
    assert picked[0] == 0 and picked[-1] == 199 and len(picked) <= MAX_SAMPLES + 2
    chunks = {}
    for ch in RrdReader(path).stream():
        # rerun escapes the "~" of a pair name in the entity path
        chunks.setdefault(ch.entity_path.replace("\\", ""), []).append(ch)
    assert {c for ch in chunks["/cmaes/best"] for c in ch.timeline_names} >= {"generation"}
    for entity, values in (("seed", seed), ("optimized", optimized)):
        rows_t, rows_v = [], []
        for ch in chunks[f"/priorities/a~b/{entity}"]:
            assert "generation" not in ch.timeline_names and TIME_TIMELINE in ch.timeline_names
            batch = ch.to_record_batch()
            names = batch.schema.names
            rows_t += batch.column(names.index(TIME_TIMELINE)).cast("int64").to_pylist()
            col = [n for n in names if n.endswith("scalars")][0]
            rows_v += [v[0] for v in batch.column(names.index(col)).to_pylist()]
        order = np.argsort(rows_t)
        # nanoseconds of the sample times, and the values logged at them
        np.testing.assert_array_equal(np.asarray(rows_t)[order], np.round(t[picked] * 1e9))
        np.testing.assert_allclose(np.asarray(rows_v)[order], values[picked], rtol=0, atol=1e-12)


def test_a_curve_of_the_wrong_length_is_refused():
    rec = rr.RecordingStream("wbc-studio", recording_id="timeline-bad")
    with pytest.raises(ValueError, match=r"priorities/x.*\(5,\)"):
        log_profiles(rec, np.arange(5.0), {"priorities/x": np.zeros(4)})
