"""An executed reproduction follows its prediction on the live dual_panda.

The example session's model is reproduced for a demonstrated and an unseen context
and executed on the live loop (stepped here, no thread), starting from the default
posture. At the end the executed relative pose of every frame pair is within 1 cm
and 0.05 rad of the predicted end; along the motion the RMS stays small.
"""

import numpy as np
import pinocchio as pin
import pytest

from learning.recorder import RelativeKinematics
from server.config import StudioConfig
from server.services.reproduce import near_start
from server.studio import Studio

END_POSITION, END_ROTATION = 0.01, 0.05  # m, rad
RMS_POSITION, RMS_ROTATION = 0.02, 0.08  # m, rad


def _se3(row: np.ndarray) -> pin.SE3:
    return pin.SE3(pin.exp3(row[3:]), row[:3])


def _errors(executed: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Position (m) and rotation (rad) error per pair, shape (pairs, 2)."""
    out = []
    for a, b in zip(executed.reshape(-1, 6), predicted.reshape(-1, 6), strict=True):
        ma, mb = _se3(a), _se3(b)
        out.append(
            (
                np.linalg.norm(ma.translation - mb.translation),
                np.linalg.norm(pin.log3(ma.rotation.T @ mb.rotation)),
            )
        )
    return np.array(out)


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    st = Studio(StudioConfig(data_dir=tmp_path_factory.mktemp("store"), viser=False, rerun=False))
    yield st
    st.stop()


def _execute(st: Studio, context: dict) -> tuple[dict, np.ndarray, np.ndarray]:
    """Execute a reproduction from the default posture; errors along it and at its end."""
    sid = st.active_session_id
    session = st.store.get_session(sid)
    model = st.store.list_models(sid)[0]
    st.loop.reset()
    rep = st.services.reproduction.reproduce(sid, model.id, context, execute=True, store=False)
    x = np.asarray(rep["x"])
    times = np.asarray(rep["t"]) / rep["t"][-1] * rep["duration_s"] + rep["approach_s"]
    kin = RelativeKinematics(st.loop.robot, session.task_frames)
    t0 = st.loop.sim.time
    along = []
    for _ in range(int(30 * st.loop.rate_hz)):  # the trajectory ends by itself
        if not st.loop.playing:
            break
        st.loop.cycle()
        elapsed = st.loop.sim.time - t0
        if elapsed >= times[0]:
            _, q, v = st.loop.state()
            k = min(int(np.searchsorted(times, elapsed)), len(times) - 1)
            along.append(_errors(kin.compute(q, v).poses, x[k]))
    assert not st.loop.playing
    _, q, v = st.loop.state()
    return rep, np.array(along), _errors(kin.compute(q, v).poses, x[-1])


def assert_end_and_rms(end, along, end_bound, rms_bound) -> np.ndarray:
    """Assert every pair's end error and RMS error along the motion under their bounds.

    Args:
        end: (pairs, 2) position (m) and rotation (rad) errors at the end.
        along: (samples, pairs, 2) the same errors along the motion.
        end_bound: (m, rad) bounds of ``end``.
        rms_bound: (m, rad) bounds of the RMS of ``along``.

    Returns:
        The (pairs, 2) RMS errors.
    """
    assert np.all(end[:, 0] < end_bound[0]), end
    assert np.all(end[:, 1] < end_bound[1]), end
    rms = np.sqrt((along**2).mean(axis=0))
    assert np.all(rms[:, 0] < rms_bound[0]), rms
    assert np.all(rms[:, 1] < rms_bound[1]), rms
    return rms


@pytest.mark.parametrize("width", [0.30, 0.33], ids=["demonstrated", "unseen"])
def test_executed_reproduction_ends_at_its_prediction(studio, width):
    demonstrated = {
        d.context["width"] for d in studio.store.list_demonstrations(studio.active_session_id)
    }
    assert (width in demonstrated) == (width == 0.30)
    rep, along, end = _execute(studio, {"width": width, "direction": "cw", "arms": "both"})
    # the default posture is far from the demonstrated starts: the robot moved there first
    assert rep["start"] == "predicted" and rep["approach_s"] > 1.0
    assert_end_and_rms(end, along, (END_POSITION, END_ROTATION), (RMS_POSITION, RMS_ROTATION))


def test_near_start_tolerance():
    x = np.zeros(18)
    y = x.copy()
    y[0] = 0.04
    assert near_start(x, y)
    y[0] = 0.06
    assert not near_start(x, y)
    y[0], y[3] = 0.0, 0.3
    assert not near_start(x, y)
