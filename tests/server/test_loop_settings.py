"""The settings both live loops (thread and process) are made with."""

import math

import pytest

from server.live import LiveLoop, LoopSettings


@pytest.mark.parametrize("rate", [0.0, 0.5, 1000.5, math.nan, math.inf])
def test_a_rate_outside_1_to_1000_hz_is_refused(rate):
    with pytest.raises(ValueError, match=r"^rate_hz must be in \[1, 1000\]"):
        LoopSettings(rate_hz=rate)


def test_the_loop_runs_with_its_settings(panda):
    loop = LiveLoop(panda, ["hand"], LoopSettings(rate_hz=125, stall_s=2.0))
    assert (loop.rate_hz, loop.root, loop.stall_s) == (125.0, "world", 2.0)
    assert loop.period == pytest.approx(1.0 / 125.0, abs=1e-15)
