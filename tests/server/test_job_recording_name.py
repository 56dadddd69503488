"""A job's rerun recording is named by job kind and session (not by a timestamp)."""

import queue
import threading

import rerun as rr

from server.jobs import JobContext, JobRunner


class _Store:
    class _Session:
        name = "Rotate Object (example)"

    def get_session(self, sid):
        if sid != "s1":
            raise KeyError(sid)
        return self._Session()


class _Job:
    def __init__(self, kind, session_id, jid):
        self.kind, self.session_id, self.id = kind, session_id, jid


def test_recording_name_has_kind_session_and_id(tmp_path):
    runner = JobRunner.__new__(JobRunner)  # only the naming helper, no processes
    runner.store = _Store()
    assert runner._recording_name(_Job("fit", "s1", "ab12")) == (
        "fit · Rotate Object (example) · ab12"
    )
    assert runner._recording_name(_Job("optimize", "gone", "cd34")) == "optimize · cd34"
    assert runner._recording_name(_Job("experiment", None, "ef56")) == "experiment · ef56"


def test_the_name_is_written_into_the_rrd(tmp_path):
    path = tmp_path / "job.rrd"
    name = "fit · Rotate Object (example) · ab12"
    ctx = JobContext("ab12", queue.Queue(), threading.Event(), path, tmp_path, name)
    rec = ctx.rerun()
    for k in range(5):
        rec.set_time("step", sequence=k)
        rec.log("score", rr.Scalars(float(k)))
    ctx.close()
    data = path.read_bytes()
    # the recording-name property is in the file (stored in pieces by rerun's encoding)
    assert data.startswith(b"RRF") and b"Rotate Object (example)" in data
