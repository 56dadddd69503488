"""hybrid_ankle_legs in Debian's chromium: its Squat example, standing, squatting, a push.

``serve --robot hybrid_ankle_legs`` opens the page on the shipped Squat example with the
legs standing on actuation-space TSID, drawn at their simulated pose. Reproduce in the
scene squats the legs by the context's depth; a push that tips them over shows the
scene's alert with its Reset robot button, which stands them up again.
"""

import re
import time

import numpy as np
import pytest
from browser_helpers import OUT, ServedStudio, open_page, wait_for, wait_for_scene

DEPTH = 0.05  # m, the schema's default depth (S3, demonstrated)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    # the thread loop: the test pushes the simulated robot
    data = tmp_path_factory.mktemp("data")
    with ServedStudio(data, robot="hybrid_ankle_legs", loop="thread") as s:
        yield s


@pytest.fixture(scope="module")
def page(served):
    with open_page(served.url, height=760) as page:
        wait_for_scene(page, served)
        yield page


def _pelvis_height(served) -> float:
    return float(served.studio.loop.state()[1][2])


def test_the_legs_open_standing_on_their_example(page, served):
    studio = served.studio
    wait_for(lambda: "Squat" in page.locator("#session").inner_text(), timeout=30)
    wait_for(lambda: page.locator("#demos tr.demo").count() == 12, timeout=30)
    controller = page.locator("#controller")
    wait_for(lambda: "actuation_tsid" in controller.inner_text(), timeout=30)
    assert "torque mode" in controller.inner_text()
    t0 = studio.loop.state()[0]
    wait_for(lambda: studio.loop.state()[0] > t0 + 2.0, timeout=120)
    q = studio.loop.state()[1]
    assert abs(q[2] - studio.loop.robot.q0[2]) < 0.005 and not studio.loop.stats().fallen
    # the scene draws the pelvis where the simulation has it, not at the floor
    drawn = studio.scene._base.position
    wait_for(lambda: abs(studio.scene._base.position[2] - q[2]) < 0.005, timeout=10)
    assert drawn[2] > 1.0
    page.screenshot(path=OUT / "ankle-legs-standing.png")


def test_reproduce_squats_the_legs(page, served):
    studio = served.studio
    standing = _pelvis_height(served)
    frame = page.frame_locator("#scene")
    frame.get_by_role("button", name="Reproduce", exact=True).click()
    wait_for(lambda: studio.loop.playing, timeout=30)
    lowest = standing
    deadline = time.monotonic() + 240
    while studio.loop.playing and time.monotonic() < deadline:
        lowest = min(lowest, _pelvis_height(served))
        time.sleep(0.1)
    assert not studio.loop.playing
    squat = standing - _pelvis_height(served)
    print(f"squat from the page: {squat * 100:.2f} cm (lowest {(standing - lowest) * 100:.2f})")
    assert abs(squat - DEPTH) < 0.01 and not studio.loop.stats().fallen
    page.screenshot(path=OUT / "ankle-legs-squat.png")


def test_a_push_shows_the_alert_and_reset_stands_the_legs_up(page, served):
    loop = served.studio.loop
    frame = page.frame_locator("#scene")
    diverged = loop.stats().diverged
    loop.sim.apply_external_force("pelvis", [0.0, 400.0, 0.0])
    time.sleep(0.5)
    loop.sim.apply_external_force("pelvis", [0.0, 0.0, 0.0])
    # it falls, or its ankles are torn where no closed configuration exists
    wait_for(lambda: loop.stats().fallen or loop.stats().diverged > diverged, timeout=120)
    frame.get_by_text(re.compile("the robot fell|diverged")).first.wait_for(timeout=30_000)
    # the alert's own Reset robot, above the controls' one
    reset = frame.get_by_role("button", name="Reset robot", exact=True).first
    assert reset.is_visible()
    reset.scroll_into_view_if_needed()  # the panel was scrolled down to Reproduce
    page.screenshot(path=OUT / "ankle-legs-pushed.png")
    reset.click()
    wait_for(lambda: not loop.stats().fallen, timeout=30)
    t0 = loop.state()[0]
    wait_for(lambda: loop.state()[0] > t0 + 1.0, timeout=120)
    assert np.isclose(_pelvis_height(served), loop.robot.q0[2], atol=0.005)
    page.screenshot(path=OUT / "ankle-legs-reset.png")
