"""The landing page as a new user sees it: first-steps guide, explained figures, Cancel a job."""

import httpx
import pytest
from browser_helpers import OUT, open_page, wait_for


@pytest.mark.timeout(600)
def test_guide_figures_and_cancel_a_job(served):
    studio = served.studio
    sid = studio.active_session_id
    with open_page(served.url, width=1200, height=800) as page:
        guide = page.locator("#guide")
        guide.wait_for()
        for step in ("Take control", "Record", "Fit", "Reproduce"):
            assert step in guide.inner_text()
        assert "more than one period late" in page.locator("#health").get_attribute("title")
        for control in ("#scene-pick", "#solver-pick", "#switch-controller"):
            assert page.locator(control).get_attribute("title")
        # a fit job, cancelled from the page
        r = httpx.post(
            served.url + f"api/sessions/{sid}/models/fit",
            # a grid long enough to be still running when the click lands, also on
            # an idle machine (a four-value grid could end before the screenshot did)
            json={"model": "gmr", "grid": {"n_components": [3, 5, 8, 10, 12, 15, 20, 25, 30]}},
            headers={"x-wbc-studio": "1"},
        )
        assert r.status_code == 202, r.text
        jid = r.json()["id"]
        button = page.locator("#jobs button.cancel")
        button.first.wait_for(timeout=60_000)
        page.screenshot(path=OUT / "manage-job-running.png", timeout=120_000)
        # The running job's row re-renders its progress a few times a second, so the
        # button is never "stable" for Playwright; a person's click lands all the same.
        button.first.click(force=True)
        wait_for(lambda: studio.store.get_job(jid).state == "cancelled", timeout=120)
        wait_for(lambda: "cancelled" in page.locator("#jobs").inner_text(), timeout=10)
        assert page.locator("#jobs button.cancel").count() == 0
        assert len(studio.store.list_models(sid)) == 1  # nothing stored by the cancelled fit
        page.screenshot(path=OUT / "manage-job-cancelled.png", timeout=120_000)
