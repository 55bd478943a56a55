"""Model resolution, the object library and bins (shape geometry: test_shapes.py)."""

import numpy as np
import pytest
from pydrake.geometry import CalcVolume
from pydrake.math import RollPitchYaw
from pydrake.multibody.tree import CalcSpatialInertia

from binpick.errors import ModelError, ScenarioError
from binpick.models.bins import station_bins
from binpick.models.objects import NAMES, PRIMITIVES, SETS, YCB, library, make_object
from binpick.models.resolve import ENV_VAR, resolve_url
from binpick.models.shapes import Shape
from binpick.spec import BinSpec, PhysicsSpec, PrimitiveSizes

URL = "package://drake_models/ycb/meshes/003_cracker_box_textured.gltf"


def test_missing_models_folder_names_variable(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "nowhere"))
    with pytest.raises(ModelError, match=ENV_VAR):
        resolve_url(URL)


def test_broken_models_folder_names_variable_and_url(monkeypatch, tmp_path):
    (tmp_path / "package.xml").write_text("<package><name>drake_models</name></package>")
    monkeypatch.setenv(ENV_VAR, str(tmp_path))
    with pytest.raises(ModelError, match=rf"{ENV_VAR}.*broken.*package://drake_models/"):
        resolve_url(URL)


def test_missing_file_in_good_folder_names_url():
    with pytest.raises(ModelError, match="ycb/meshes/999_nothing.gltf"):
        resolve_url("package://drake_models/ycb/meshes/999_nothing.gltf")


def _solid_inertia_in_O(spec):
    """(3, 3) inertia about O's origin of the collision shapes as one uniform solid of
    spec.mass (shape overlaps counted twice), in O."""
    total = sum(s.volume for s in spec.collision)
    I_O = np.zeros((3, 3))
    for s in spec.collision:
        m = spec.mass * s.volume / total
        R = RollPitchYaw(*s.rpy_OS).ToRotationMatrix().matrix()
        M_S = CalcSpatialInertia(s.drake_shape(), m / s.volume)  # about S's origin
        I_Scm = M_S.Shift(M_S.get_com()).CalcRotationalInertia()  # about its centroid
        p = np.array(s.p_OS) + R @ M_S.get_com()  # the centroid in O (mesh slabs sit off S)
        I_O += R @ I_Scm.CopyToFullMatrix3() @ R.T + m * (p @ p * np.eye(3) - np.outer(p, p))
    return I_O


def test_primitives_draw_their_overall_sizes_from_the_range():
    # 2 lo > hi, so a radius drawn where a diameter is meant (or the reverse) falls outside.
    lo, hi = 0.03, 0.05
    sizes = PrimitiveSizes(min_size=lo, max_size=hi)
    rng = np.random.default_rng(1)
    for kind in PRIMITIVES:
        widths = []
        for _ in range(40):
            o = make_object(kind, rng, sizes)
            (shape,) = o.collision
            w = np.array([2 * shape.support(e) for e in np.eye(3)])  # measured, not read
            top = max(hi, w[0] + lo / 2) if kind == "capsule" else hi  # straight part >= lo/2
            assert np.all(w >= lo - 1e-12) and np.all(w[:2] <= hi + 1e-12) and w[2] <= top + 1e-12
            np.testing.assert_allclose(o.inertia, CalcSpatialInertia(
                shape.drake_shape(), sizes.density).CalcRotationalInertia()
                .CopyToFullMatrix3()[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]], rtol=1e-12, atol=0)
            assert o.mass == pytest.approx(sizes.density * CalcVolume(shape.drake_shape()))
            widths.append(w[0])
        assert min(widths) < lo + 0.3 * (hi - lo) and max(widths) > hi - 0.3 * (hi - lo)


def test_same_seed_same_primitive_and_unknown_names_are_named():
    a = make_object("capsule", np.random.default_rng(4))
    assert a == make_object("capsule", np.random.default_rng(4))
    assert a != make_object("capsule", np.random.default_rng(5))
    with pytest.raises(ScenarioError, match=r"'toaster'.*003_cracker_box.*ellipsoid"):
        make_object("toaster", np.random.default_rng(0))


@pytest.mark.parametrize("name", YCB)
def test_ycb_inertia_agrees_with_its_collision_geometry(name):
    # The published inertia and the project's collision shapes come from different places;
    # if a shape were turned (a can along the wrong axis) or misplaced, they would disagree.
    # A turned shape is off by a factor of 3 or more; the mustard's solid scan is 0.67 of
    # its published inertia about its long axis (the real bottle's mass sits in its wall).
    o = make_object(name, None)
    ratio = np.diag(_solid_inertia_in_O(o)) / np.array(o.inertia[:3])
    assert np.all((ratio > 0.65) & (ratio < 1.1)), ratio


@pytest.mark.parametrize("name", YCB)
def test_ycb_collision_surface_is_the_surface_the_cameras_see(name):
    # The cameras render the visual mesh and the fingers meet the collision shapes: where
    # they part, a grasp planned on the cloud closes on air or runs into an unseen corner
    # (the SDF's mustard box stood 25 mm proud of the scan). Both ways, in mm.
    from scipy.spatial import cKDTree

    from binpick.models.camera_mesh import read_gltf_triangles

    o = make_object(name, None)
    rng = np.random.default_rng(0)
    V, F = read_gltf_triangles(resolve_url(o.visual.url))
    R_OV = RollPitchYaw(*o.visual.rpy_OV).ToRotationMatrix().matrix()
    t = (V @ R_OV.T + o.visual.p_OV)[F]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    k = rng.choice(len(F), 100_000, p=area / area.sum())
    u, v = rng.uniform(size=(2, len(k)))
    u, v = np.where(u + v > 1, 1 - u, u), np.where(u + v > 1, 1 - v, v)
    seen = t[k, 0] + u[:, None] * (t[k, 1] - t[k, 0]) + v[:, None] * (t[k, 2] - t[k, 0])
    parts, turns = [], [RollPitchYaw(*s.rpy_OS).ToRotationMatrix().matrix() for s in o.collision]
    for s, R in zip(o.collision, turns):
        p_S, _ = s.sample_surface(int(4e6 * s.surface_area), rng)
        parts.append(p_S @ R.T + s.p_OS)
    touched = np.concatenate(parts)
    inner = np.zeros(len(touched), dtype=bool)  # faces where overlapping pieces meet
    for s, R in zip(o.collision, turns):
        inner |= s.contains((touched - s.p_OS) @ R, shrink=5e-4, strict=True)
    touched = touched[~inner]
    for a, b in ((touched, seen), (seen, touched)):
        d = 1e3 * cKDTree(b).query(a)[0]
        assert np.percentile(d, 95) < 6.0 and d.max() < 9.0, (np.percentile(d, 95), d.max())


@pytest.mark.parametrize("name", NAMES)
def test_bounding_radius_contains_every_collision_shape(name):
    o = make_object(name, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    reach = []
    for s in o.collision:
        p_S, _ = s.sample_surface(5000, rng)
        R = RollPitchYaw(*s.rpy_OS).ToRotationMatrix().matrix()
        reach.append(np.linalg.norm(p_S @ R.T + s.p_OS, axis=1).max())
    assert max(reach) <= o.bounding_radius + 1e-12
    # And not loose: the bound adds each shape's own sphere to its offset, so a ring's
    # turned flat segments (corners short of their spheres) reach 89% of it.
    assert max(reach) > (0.85 if name == "ring" else 0.9) * o.bounding_radius


def test_foam_brick_is_a_soft_28_gram_solid_box():
    brick = make_object("foam_brick", None)
    assert brick.mass == pytest.approx(0.028)
    np.testing.assert_allclose(np.diag(_solid_inertia_in_O(brick)), brick.inertia[:3], rtol=1e-12)
    assert brick.hydroelastic_modulus < PhysicsSpec().hydroelastic_modulus  # softer than cardboard


def test_bad_dimensions_are_refused():
    with pytest.raises(ScenarioError, match="dimensions > 0"):
        Shape("box", (0.1, -0.1, 0.1))
    with pytest.raises(ScenarioError, match="inner_size"):
        station_bins(BinSpec(inner_size=(0.3, 0.3, -0.1)))


def test_sets_cover_the_library_and_every_name_is_documented():
    assert set(SETS["all"]) == set(SETS["ycb"]) | set(SETS["primitives"]) | {"foam_brick"}
    # The procedural families are their own set, outside "all".
    assert set(NAMES) == set(SETS["all"]) | set(SETS["families"]) and len(NAMES) == len(set(NAMES))
    entries = library()
    assert [e.name for e in entries] == list(NAMES)
    assert all(e.sets and e.description for e in entries)


def test_bin_crop_box_is_inside_walls():
    b0, b1 = station_bins(BinSpec())
    lo, hi = b0.inner_box_W()
    # bin 0 is turned 90 degrees: its inner x extent lies along W's y.
    assert hi[1] - lo[1] == pytest.approx(0.39) and hi[0] - lo[0] == pytest.approx(0.53)
    assert lo[2] == pytest.approx(0.0) and hi[2] == pytest.approx(0.195)
    assert b1.contains_xy(np.array([[0.6, 0.0, 0.1]]))[0]
    assert not b1.contains_xy(np.array([[0.0, 0.0, 0.1]]))[0]
