"""The judge's ground truth for "too wide to grasp as it lies" (experiments.rest_width)."""

import numpy as np
import pytest

from binpick.experiments.grasp_check import rest_pose
from binpick.experiments.rest_width import narrowest_width, too_wide
from binpick.models.gripper import WSG_50
from binpick.models.objects import make_object, primitive_object

OPENING = WSG_50.pad_width(WSG_50.max_separation)


def _cracker():
    return make_object("003_cracker_box", np.random.default_rng(0))


@pytest.mark.parametrize("yaw", [0.0, 0.5, 2.0])
def test_a_flat_cracker_box_is_as_wide_as_its_narrower_side_whichever_way_it_turns(yaw):
    spec = _cracker()
    size = sorted(spec.collision[0].size)  # 0.066, 0.158, 0.207
    flat = rest_pose(spec, 0, yaw, (0.1, -0.2), 0.0)  # O's z (66 mm) up
    assert narrowest_width(spec, flat) == pytest.approx(size[1], rel=1e-3)
    on_side = rest_pose(spec, 2, yaw, (0.1, -0.2), 0.0)  # 66 mm across, lying on its side
    assert narrowest_width(spec, on_side) == pytest.approx(size[0], rel=1e-3)
    assert too_wide([spec, spec], np.stack([flat, on_side]), OPENING) == (0,)


def test_small_and_multi_shape_objects_fit_the_hand():
    sphere = primitive_object("sphere", "sphere", (0.02,), 0.05)
    mustard = make_object("006_mustard_bottle", np.random.default_rng(0))
    assert len(mustard.collision) > 1
    X = np.stack([rest_pose(o, 1, 0.3, (0.0, 0.0), 0.0) for o in (sphere, mustard)])
    assert narrowest_width(sphere, X[0]) == pytest.approx(0.04)
    assert 0.03 < narrowest_width(mustard, X[1]) < OPENING
    assert too_wide([sphere, mustard], X, OPENING) == ()
