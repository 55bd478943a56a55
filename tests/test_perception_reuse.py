"""One camera diagram serves a shrinking pile: parked objects vanish from the images."""

import dataclasses

import numpy as np

from binpick.perception.render import build_rendered_scene
from test_perception_pipeline import _scenario, _state


def test_show_only_renders_like_a_fresh_scene_without_the_parked_objects():
    state = _state(_scenario())
    rendered = build_rendered_scene(state)
    rendered.show_only([1], state.X_WO[[1]])
    reused = [im.depth for im in rendered.capture(0)]
    alone = dataclasses.replace(state, objects=[state.objects[1]], X_WO=state.X_WO[[1]])
    fresh = [im.depth for im in build_rendered_scene(alone).capture(0)]
    for a, b in zip(reused, fresh):
        np.testing.assert_array_equal(a, b)
    # and the parked object really was in view before
    rendered.show_only([0, 1], state.X_WO)
    assert any(not np.array_equal(a.depth, b) for a, b in zip(rendered.capture(0), fresh))
