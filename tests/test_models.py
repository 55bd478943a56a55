"""Model resolution, the object library and bins."""

import math

import numpy as np
import pytest

from binpick.errors import ModelError, ScenarioError
from binpick.models.bins import station_bins
from binpick.models.objects import PRIMITIVES, SETS, Shape, make_object, solid_inertia
from binpick.models.resolve import ENV_VAR, resolve_url
from binpick.spec import BinSpec, PrimitiveSizes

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


def test_primitives_draw_sizes_in_range():
    rng = np.random.default_rng(1)
    sizes = PrimitiveSizes(min_size=0.03, max_size=0.05)
    for kind in PRIMITIVES:
        for _ in range(20):
            o = make_object(kind, rng, sizes)
            assert o.bounding_radius < 0.05 * math.sqrt(3)
            assert min(o.collision[0].size) >= 0.015 - 1e-12


def test_box_inertia_matches_closed_form():
    Ixx, Iyy, Izz, *_ = solid_inertia(Shape("box", (0.1, 0.2, 0.3)), 12.0)
    assert (Ixx, Iyy, Izz) == pytest.approx((0.13, 0.10, 0.05))


def test_negative_dimensions_are_refused():
    with pytest.raises(ScenarioError, match="dimensions > 0"):
        Shape("box", (0.1, -0.1, 0.1))
    with pytest.raises(ScenarioError, match="inner_size"):
        station_bins(BinSpec(inner_size=(0.3, 0.3, -0.1)))


def test_sets_cover_the_library():
    assert set(SETS["all"]) == set(SETS["ycb"]) | set(SETS["primitives"]) | {"foam_brick"}
    assert make_object("foam_brick", None).collision[0].size == (0.075, 0.05, 0.05)


def test_bin_crop_box_is_inside_walls():
    b0, b1 = station_bins(BinSpec())
    lo, hi = b0.inner_box_W()
    # bin 0 is turned 90 degrees: its inner x extent lies along W's y.
    assert hi[1] - lo[1] == pytest.approx(0.39) and hi[0] - lo[0] == pytest.approx(0.53)
    assert lo[2] == pytest.approx(0.0) and hi[2] == pytest.approx(0.195)
    assert b1.contains_xy(np.array([[0.6, 0.0, 0.1]]))[0]
    assert not b1.contains_xy(np.array([[0.0, 0.0, 0.1]]))[0]
