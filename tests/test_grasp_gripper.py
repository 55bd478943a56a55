"""WsgGeometry matches drake_models' WSG 50 SDF, and frame G is that SDF's body frame."""

import numpy as np
import pytest
from pydrake.geometry import Box, SceneGraph, Sphere
from pydrake.multibody.plant import MultibodyPlant

from binpick.errors import ScenarioError
from binpick.models.gripper import BODY_LINK, SDF_URL, WSG_50, WsgGeometry
from binpick.models.resolve import make_parser


@pytest.fixture(scope="module")
def wsg():
    plant = MultibodyPlant(0.0)
    sg = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(sg)
    make_parser(plant).AddModels(url=SDF_URL)
    plant.Finalize()
    return plant, sg


def _geometry_in_body(plant, sg, command):
    """(name, shape, X_BG) of every finger collision geometry, in the body frame."""
    ctx = plant.CreateDefaultContext()
    plant.GetJointByName("left_finger_sliding_joint").set_translation(ctx, -0.5 * command)
    plant.GetJointByName("right_finger_sliding_joint").set_translation(ctx, 0.5 * command)
    X_WB = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(BODY_LINK))
    inspector = sg.model_inspector()
    out = []
    for name in (BODY_LINK, "left_finger", "right_finger"):
        body = plant.GetBodyByName(name)
        X_BF = X_WB.inverse() @ plant.EvalBodyPoseInWorld(ctx, body)
        for gid in plant.GetCollisionGeometriesForBody(body):
            out.append((name, inspector.GetShape(gid), X_BF @ inspector.GetPoseInFrame(gid)))
    return out


@pytest.mark.parametrize("command", [0.0, 0.05, 0.107])
def test_boxes_match_the_sdf(wsg, command):
    plant, sg = wsg
    centres, half = WSG_50.boxes_G(command)
    geoms = _geometry_in_body(plant, sg, command)
    boxes = {name: (shape, X) for name, shape, X in geoms if isinstance(shape, Box)}
    for row, name in enumerate((BODY_LINK, "left_finger", "right_finger")):
        shape, X = boxes[name]
        np.testing.assert_allclose(X.translation(), centres[row], atol=1e-7)
        size = np.abs(X.rotation().matrix()) @ np.array([shape.width(), shape.depth(),
                                                         shape.height()])
        np.testing.assert_allclose(size, 2 * half[row], atol=1e-7)  # the SDF turns by 3.141592
    # The tip spheres bound the graspable width; the fingers point along +y of G.
    tips = [(X.translation(), s.radius()) for _, s, X in geoms if isinstance(s, Sphere)]
    inner = min(abs(p[0]) - r for p, r in tips)
    assert 2 * inner == pytest.approx(WSG_50.tip_gap(command), abs=1e-7)
    ys = [p[1] for p, _ in tips]
    assert min(ys) - 0.001 == pytest.approx(WSG_50.tip_y_range[0], abs=1e-6)
    assert max(ys) + 0.001 == pytest.approx(WSG_50.tip_y_range[1], abs=1e-6)


def test_joint_limits_match_the_sdf(wsg):
    plant, _ = wsg
    right = plant.GetJointByName("right_finger_sliding_joint")
    assert right.position_upper_limits()[0] == pytest.approx(WSG_50.finger_travel)
    assert WSG_50.max_command == pytest.approx(0.11)


def test_invalid_geometry_raises():
    with pytest.raises(ScenarioError, match="finger_size"):
        WsgGeometry(finger_size=(0.012, -0.08, 0.02)).validate()
    with pytest.raises(ScenarioError, match="tip_y_range"):
        WsgGeometry(tip_y_range=(0.2, 0.1)).validate()
    WSG_50.validate()
