"""WsgGeometry matches drake_models' WSG 50 SDF, and frame G is that SDF's body frame."""

import dataclasses

import numpy as np
import pytest
from pydrake.geometry import Box, SceneGraph, Sphere
from pydrake.multibody.plant import MultibodyPlant

from binpick.contact.model_grasp import FingerModel
from binpick.errors import ScenarioError
from binpick.grasping.scoring import plan_grasp
from binpick.models.gripper import BODY_LINK, SDF_URL, WSG_50, WsgGeometry
from binpick.models.resolve import make_parser
from binpick.perception.cloud import ProcessedCloud
from binpick.spec.grasp import GraspConfig


@pytest.fixture(scope="module")
def wsg():
    plant = MultibodyPlant(0.0)
    sg = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(sg)
    make_parser(plant).AddModels(url=SDF_URL)
    plant.Finalize()
    return plant, sg


def _geometry_in_body(plant, sg, separation):
    """(name, shape, X_BG) of every finger collision geometry, in the body frame."""
    ctx = plant.CreateDefaultContext()
    plant.GetJointByName("left_finger_sliding_joint").set_translation(ctx, -0.5 * separation)
    plant.GetJointByName("right_finger_sliding_joint").set_translation(ctx, 0.5 * separation)
    X_WB = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(BODY_LINK))
    inspector = sg.model_inspector()
    out = []
    for name in (BODY_LINK, "left_finger", "right_finger"):
        body = plant.GetBodyByName(name)
        X_BF = X_WB.inverse() @ plant.EvalBodyPoseInWorld(ctx, body)
        for gid in plant.GetCollisionGeometriesForBody(body):
            out.append((name, inspector.GetShape(gid), X_BF @ inspector.GetPoseInFrame(gid)))
    return out


@pytest.mark.parametrize("separation", [0.0, 0.05, 0.107])
def test_boxes_match_the_sdf(wsg, separation):
    plant, sg = wsg
    centres, half = WSG_50.boxes_G(separation)
    geoms = _geometry_in_body(plant, sg, separation)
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
    assert 2 * inner == pytest.approx(WSG_50.pad_width(separation), abs=1e-7)
    ys = [p[1] for p, _ in tips]
    assert min(ys) - 0.001 == pytest.approx(WSG_50.tip_y_range[0], abs=1e-6)
    assert max(ys) + 0.001 == pytest.approx(WSG_50.tip_y_range[1], abs=1e-6)


def test_joint_limits_match_the_sdf(wsg):
    plant, _ = wsg
    right = plant.GetJointByName("right_finger_sliding_joint")
    assert right.position_upper_limits()[0] == pytest.approx(WSG_50.finger_travel)
    assert WSG_50.max_separation == pytest.approx(0.11)
    # The open pads: the separation limit plus the closed pad-to-pad width.
    assert WSG_50.max_pad_width == pytest.approx(WSG_50.max_separation + WSG_50.min_pad_width)


def test_default_opening_fits_the_gripper():
    # Specs know no models, so GraspConfig's default opening (a separation) is tied to
    # the WSG 50's limit here and by the grasping layer's check.
    opening = GraspConfig().opening
    assert 0 < opening <= WSG_50.max_separation
    too_wide = dataclasses.replace(GraspConfig(), opening=WSG_50.max_separation + 1e-4)
    with pytest.raises(ScenarioError, match="maximum separation"):
        plan_grasp(ProcessedCloud.empty_cloud("ok"), too_wide, np.random.default_rng(0))
    assert plan_grasp(ProcessedCloud.empty_cloud("ok"), GraspConfig(),
                      np.random.default_rng(0)).status == "empty_cloud"


def test_contact_model_fingers_are_the_wsg():
    assert FingerModel().max_separation == WSG_50.max_separation


def test_invalid_geometry_raises():
    with pytest.raises(ScenarioError, match="finger_size"):
        WsgGeometry(finger_size=(0.012, -0.08, 0.02)).validate()
    with pytest.raises(ScenarioError, match="tip_y_range"):
        WsgGeometry(tip_y_range=(0.2, 0.1)).validate()
    WSG_50.validate()
