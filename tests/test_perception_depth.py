"""Depth image -> points: checked against Drake's DepthImageToPointCloud; bad depths dropped."""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, DepthImageToPointCloud
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ImageDepth32F

from binpick.perception.depth import back_project
from binpick.perception.synthetic import Plane, Sphere, intrinsics_for, look_at, render
from binpick.station.cameras import CameraImage


def _drake_points_W(image: CameraImage) -> np.ndarray:
    builder = DiagramBuilder()
    system = builder.AddSystem(DepthImageToPointCloud(image.intrinsics.camera_info(),
                                                      fields=BaseField.kXYZs))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    h, w = image.depth.shape
    depth = ImageDepth32F(w, h)
    depth.mutable_data[:, :, 0] = image.depth
    ctx = system.GetMyContextFromRoot(context)
    system.depth_image_input_port().FixValue(ctx, depth)
    system.camera_pose_input_port().FixValue(ctx, RigidTransform(image.X_WC))
    xyz = system.point_cloud_output_port().Eval(ctx).xyzs().T
    return xyz[np.all(np.isfinite(xyz), axis=1)]


def test_matches_drake_depth_image_to_point_cloud():
    K = intrinsics_for(160, 120)
    view = render([Sphere((0.0, 0.0, 0.06), 0.06), Plane((0, 0, 1), 0.0)],
                  look_at((0.3, -0.4, 0.6), (0, 0, 0.05)), K)
    ours = back_project(view.image)
    theirs = _drake_points_W(view.image)
    assert len(ours.p_W) == len(theirs) > 1000
    # Both keep row-major pixel order.
    np.testing.assert_allclose(ours.p_W, theirs, atol=1e-5)


def test_nan_inf_and_out_of_range_are_dropped_and_counted():
    K = intrinsics_for(8, 6)
    depth = np.full((6, 8), 0.5, dtype=np.float32)
    depth[0, 0], depth[0, 1], depth[1, 1] = np.nan, np.inf, -np.inf
    depth[2, 2], depth[3, 3] = 0.0, 5.0  # too close (Drake's 0), too far
    image = CameraImage(depth, np.eye(4), K, "cam", 0, (0.1, 3.0))
    pts = back_project(image)
    assert pts.nonfinite == 3 and pts.out_of_range == 2
    assert len(pts.p_W) == 48 - 5 and np.all(np.isfinite(pts.p_W))
    np.testing.assert_allclose(pts.p_W[:, 2], 0.5)  # identity pose: z in W is the depth


def test_stride_keeps_every_other_pixel_but_full_valid_mask():
    K = intrinsics_for(8, 6)
    image = CameraImage(np.full((6, 8), 1.0, np.float32), np.eye(4), K, "cam", 0, (0.1, 3.0))
    pts = back_project(image, stride=2)
    assert len(pts.p_W) == 12 and pts.valid.sum() == 48
    rows, cols = np.divmod(pts.pixels, 8)
    assert np.all(rows % 2 == 0) and np.all(cols % 2 == 0)
