"""The page's model pick and the 3D panel's picker are one choice kept by the server."""

from browser_helpers import OUT, open_page, wait_for

from tests.server.studio_helpers import store_later_copy


def test_the_page_radio_and_the_scene_picker_follow_each_other(served):
    studio = served.studio
    sid = studio.active_session_id
    [first] = studio.store.list_models(sid)
    # a second model of the session: the same fitted file, stored later
    second = store_later_copy(studio, sid, first)
    scene = studio.scene

    def scene_pick():
        return scene._model_options.get(scene._model_pick.value)

    with open_page(served.url) as page:

        def radio(model):
            row = page.locator(f'#model-list tr.model[data-id="{model.id}"]')
            return row.locator('input[name="model-pick"]')

        wait_for(lambda: page.locator("#model-list tr.model").count() == 2, timeout=120)
        wait_for(lambda: radio(second).is_checked(), timeout=30)  # the newest, by default
        assert scene_pick() == second.id

        radio(first).check(timeout=60_000)  # the page picks: the server and the panel follow
        wait_for(lambda: studio.services.models.active(sid).model.id == first.id, timeout=30)
        assert studio.services.models.active(sid).chosen
        wait_for(lambda: scene_pick() == first.id, timeout=30)
        assert scene._latest_model()[1].id == first.id  # what the panel's Reproduce uses

        labels = {v: k for k, v in scene._model_options.items()}
        scene._model_pick.value = labels[second.id]  # the panel picks: the page follows
        wait_for(lambda: radio(second).is_checked(), timeout=30)
        assert not radio(first).is_checked()
        page.locator("#models-panel").screenshot(path=OUT / "model-pick.png")
