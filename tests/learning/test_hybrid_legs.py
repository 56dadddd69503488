"""The Squat on the closed-loop legs, demonstrated with actuation-space TSID in torque mode."""

import numpy as np
import pinocchio as pin
import pytest

from learning.demonstrator import family
from learning.demonstrator.hybrid_legs import HybridLegsDemonstrator, HybridLegsSquat
from learning.demonstrator.runner import context_seed
from wbc.actuation import ActuationModel, ClosedLoopSimulation
from wbc.actuation.torque_loop import ActuationTorqueLoop

NAME = "squat@hybrid_ankle_legs"


@pytest.fixture(scope="module")
def demonstrator():
    return HybridLegsDemonstrator(family(NAME))


def test_the_deepest_squat_reaches_its_depth_standing_on_its_feet(demonstrator):
    dem = demonstrator
    assert isinstance(dem.family, HybridLegsSquat)
    assert isinstance(dem.wbc.model, ActuationModel) and isinstance(dem.sim, ClosedLoopSimulation)
    assert dem.wbc.spec.scene.type == "actuation_tsid"
    r = dem.perform("S5", context_seed(0, NAME, "S5", 0))
    assert isinstance(dem.loop, ActuationTorqueLoop)
    z = r.demo.poses[:, 2]  # world → pelvis, its height
    depth = float(z[0] - z[-1])
    print(
        f"S5: depth {depth * 100:.2f} cm of {dem.family.context('S5')['depth'] * 100:.0f}, CoM "
        f"margin {r.com_margin * 100:.2f} cm, foot slip {r.foot_slip * 1e3:.2f} mm"
    )
    assert abs(depth - dem.family.context("S5")["depth"]) < 5e-3
    assert r.com_margin > 0.05 and r.foot_slip < 5e-3
    assert r.fallbacks == 0 and dem.loop.unclosed_cycles == 0
    assert dem.loop.max_mapping_residual < 1e-9 and dem.sim.step_violation < 1e-5
    # the ankle actuators stayed inside their strokes
    lo, hi = dem.robot.position_limits
    u = r.demo.q[:, dem.robot.actuated_q]
    assert np.all(u >= lo - 1e-4) and np.all(u <= hi + 1e-4)


def test_a_squat_starts_standing_and_needs_closed_loop_legs(demonstrator):
    lower = demonstrator.home["pelvis"] * pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.05]))
    with pytest.raises(ValueError, match="starts from the standing pelvis"):
        demonstrator.reach({"pelvis": lower})
    for robot in ("hybrid_elbow_arm", "g1"):
        with pytest.raises(ValueError, match="not a floating-base hybrid robot"):
            HybridLegsSquat(robot)
