"""The arm families on the closed-loop elbow arm, demonstrated in actuation space."""

import numpy as np
import pytest

from learning.demonstrator import family
from learning.demonstrator.hybrid_arm import (
    HybridArmDemonstrator,
    HybridArmPlaceObject,
    hybrid_arm_family,
)
from learning.demonstrator.runner import context_seed
from wbc.actuation import ActuationModel, ClosedLoopSimulation
from wbc.actuation.loop import ActuationLoop

NAME = "place_object@hybrid_elbow_arm"


def test_the_family_of_a_closed_loop_arm_is_demonstrated_by_its_actuation_controller():
    fam = family(NAME)
    assert isinstance(fam, HybridArmPlaceObject)
    dem = HybridArmDemonstrator(fam)
    assert isinstance(dem.wbc.model, ActuationModel)
    assert isinstance(dem.sim, ClosedLoopSimulation)
    assert dem.wbc.spec.scene.type == "actuation_velocity"
    # the lowest table on the right: the hardest reach of the family
    r = dem.perform("P25", context_seed(0, NAME, "P25", 0))
    assert isinstance(dem.loop, ActuationLoop)
    print(f"P25: tracking {r.tracking_error * 100:.2f} cm, goal {r.goal_error[0] * 100:.2f} cm")
    assert r.tracking_error < 0.01
    assert r.goal_error[0] < 0.01  # the box ends on the table (m)
    assert r.fallbacks == 0 and dem.loop.unclosed_cycles == 0
    assert np.isfinite(r.demo.q).all()


def test_a_serial_arm_is_refused():
    with pytest.raises(ValueError, match="not a fixed-base hybrid arm"):
        hybrid_arm_family("place_object@ur5")
    with pytest.raises(KeyError, match="unknown arm family"):
        hybrid_arm_family("juggle@hybrid_elbow_arm")
