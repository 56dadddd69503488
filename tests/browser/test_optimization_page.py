"""The page's Models block: the Fit dialog's refusal, and optimize → view → apply."""

import numpy as np
import pytest
from browser_helpers import OUT, ServedStudio, open_page, wait_for


def _click(page, selector):
    # the machine is shared: a click waits for the element to settle as long as it needs
    page.locator(selector).scroll_into_view_if_needed(timeout=120_000)
    page.locator(selector).click(timeout=120_000)


@pytest.mark.timeout(900)
def test_fit_dialog_refusal_and_optimize_view_apply(tmp_path):
    with ServedStudio(tmp_path) as served:
        studio = served.studio
        sid = studio.active_session_id
        with open_page(served.url, width=1200, height=1000) as page:
            page.locator("#model-list tr.model").first.wait_for(timeout=60_000)
            (model,) = studio.store.list_models(sid)
            row = page.locator(f'#model-list tr.model[data-id="{model.id}"]')
            assert row.locator("td").nth(1).inner_text() == "gmr"
            assert row.locator('input[name="model-pick"]').is_checked()

            # Fit dialog: a bad hyper-parameter is refused by name, and no job is created
            jobs_before = studio.store.list_jobs(sid)
            _click(page, "#fit-open")
            page.locator("#fit-dialog[open]").wait_for()
            assert page.locator("#fit-kind option").all_inner_texts() == ["GMR", "PROMP"]
            n = page.locator('#fit-dialog [data-name="n_components"]')
            assert n.input_value() == "10" and n.get_attribute("title")
            n.fill("-3")
            _click(page, "#fit-submit")
            error = page.locator("#fit-error")
            wait_for(lambda: "refused" in error.inner_text(), timeout=20)
            assert "n_components" in error.inner_text() and "[1, inf)" in error.inner_text()
            assert "invalid" in n.get_attribute("class")
            assert studio.store.list_jobs(sid) == jobs_before
            page.screenshot(path=OUT / "fit-dialog-refused.png", timeout=120_000)
            # ProMP's own hyper-parameters; a wrong type named too
            page.select_option("#fit-kind", "promp")
            basis = page.locator('#fit-dialog [data-name="n_basis"]')
            assert basis.input_value() == "15"
            basis.fill("many")
            _click(page, "#fit-submit")
            wait_for(lambda: "n_basis" in error.inner_text(), timeout=20)
            assert studio.store.list_jobs(sid) == jobs_before
            # a valid choice starts the job (cancelled at once: the fit is not under test)
            page.select_option("#fit-kind", "gmr")
            page.locator('#fit-dialog [data-name="n_components"]').fill("3")
            page.fill("#fit-samples", "30")
            _click(page, "#fit-submit")
            page.locator("#fit-dialog[open]").wait_for(state="detached", timeout=20_000)
            wait_for(lambda: len(studio.store.list_jobs(sid)) == len(jobs_before) + 1)
            job = studio.store.list_jobs(sid)[0]
            assert job.kind == "fit" and job.params["hyperparameters"]["n_components"] == 3
            assert job.params["model"] == "gmr" and job.params["n_samples"] == 30
            studio.services.jobs.cancel(job.id)
            wait_for(lambda: studio.store.get_job(job.id).state == "cancelled", timeout=120)

            # Optimize with the picked model, small: 3 generations of 6
            page.fill("#opt-popsize", "6")
            page.fill("#opt-generations", "3")
            page.fill("#opt-basis", "4")
            page.fill("#opt-steps", "40")
            _click(page, "#opt-start")
            status = page.locator("#opt-submit-result")
            wait_for(lambda: "queued" in status.inner_text(), timeout=20)
            wait_for(lambda: studio.store.list_optimization_runs(sid), timeout=600, step=1.0)
            (run,) = studio.store.list_optimization_runs(sid)
            view = page.locator(f'#opt-view[data-run="{run.id}"]')
            view.wait_for(timeout=30_000)
            assert page.locator("#opt-plot path.optimized").count() == 3
            assert page.locator("#opt-plot path.initial").count() == 3
            assert page.locator("#opt-history path.best").count() == 1
            summary = page.locator("#opt-summary").inner_text()
            assert summary.startswith(f"{run.config['cost']}:") and "rollouts" in summary
            table = page.locator("#opt-costs").inner_text()
            assert "kinematic" in table and "physics" in table and "objective" in table
            comparison = run.result["comparison"]["kinematic"]
            cost = run.config["cost"]
            assert comparison["optimized"]["costs"][cost] <= comparison["initial"]["costs"][cost]
            view.scroll_into_view_if_needed()
            page.screenshot(path=OUT / "optimization-view.png", timeout=120_000)
            page.locator("#models-panel").screenshot(
                path=OUT / "optimization-panel.png", timeout=120_000
            )

            # Apply: the live weights, drawn as dots, lie on the optimized curves
            _click(page, "#opt-apply")
            result = page.locator("#opt-apply-result")
            wait_for(lambda: "playing the optimized" in result.inner_text(), timeout=30)
            assert studio.loop.playing
            dots = page.locator("#opt-plot circle.live")
            wait_for(lambda: dots.count() >= 3 * 3, timeout=120, step=0.5)
            values = dots.evaluate_all(
                "cs => cs.map(c => [+c.dataset.weight, +c.dataset.expected, +c.dataset.phase])"
            )
            w, expected, phase = np.array(values).T
            # the page reads the loop's clock and weights a few cycles apart: within 0.05
            assert np.max(np.abs(w - expected)) < 0.05, np.max(np.abs(w - expected))
            assert 0 <= phase.min() and phase.max() <= 1.05
            page.locator("#opt-plot").scroll_into_view_if_needed()
            page.screenshot(path=OUT / "optimization-applied.png", timeout=120_000)
        studio.loop.reset()
