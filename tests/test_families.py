"""Procedural shape families: seeded objects within their parameter ranges."""

import numpy as np
import pytest

from binpick.errors import ScenarioError
from binpick.loader import load_scenario, replace_path
from binpick.models.families import (
    BOX_FAMILIES,
    FAMILIES,
    HULL_FAMILIES,
    RING_SEGMENTS,
    family_boxes,
    hull_shape,
)
from binpick.models.objects import SETS, draw_objects, make_object
from binpick.spec import FamilySizes, ObjectSelection

SIZES = FamilySizes()


@pytest.mark.parametrize("name", FAMILIES)
def test_a_family_is_deterministic_by_seed(name):
    a = make_object(name, np.random.default_rng(5))
    b = make_object(name, np.random.default_rng(5))
    assert a == b
    assert make_object(name, np.random.default_rng(6)) != a


@pytest.mark.parametrize("name", BOX_FAMILIES)
def test_a_box_family_stays_in_its_ranges(name):
    narrow = FamilySizes(arm=(0.06, 0.07), width=(0.03, 0.031), height=(0.025, 0.026),
                         ring_radius=(0.04, 0.045))
    for seed in range(20):
        _, params = family_boxes(name, narrow, np.random.default_rng(seed))
        for key, value in params.items():
            lo, hi = {"arm_a": narrow.arm, "arm_b": narrow.arm, "width": narrow.width,
                      "height": narrow.height, "radius": narrow.ring_radius}[key]
            assert lo <= value <= hi, (key, value)


@pytest.mark.parametrize("name", BOX_FAMILIES)
def test_mass_and_inertia_follow_the_boxes(name):
    obj = make_object(name, np.random.default_rng(2))
    boxes, _ = family_boxes(name, SIZES, np.random.default_rng(2))
    volume = sum(float(np.prod(size)) for size, _, _ in boxes)
    assert obj.mass == pytest.approx(SIZES.density * volume)
    # The shapes are posed about the centre of mass: their volume-weighted mean is 0.
    p = np.array([s.p_OS for s in obj.collision])
    v = np.array([s.volume for s in obj.collision])
    np.testing.assert_allclose((v[:, None] * p).sum(axis=0), 0.0, atol=1e-12)
    obj.validate(name)  # a real body: triangle inequality and positive moments
    # A flat plate: the moment about its normal is the sum of the other two.
    Ixx, Iyy, Izz = obj.inertia[:3]
    h = obj.collision[0].size[2]
    assert Izz == pytest.approx(Ixx + Iyy - obj.mass * h ** 2 / 6, rel=1e-9)


@pytest.mark.parametrize("name", HULL_FAMILIES)
def test_a_convex_family_stays_in_its_ranges_and_is_posed_at_its_centroid(name):
    narrow = FamilySizes(extent=(0.05, 0.06), exponent=(0.5, 0.7), vertices=(10, 12))
    for seed in range(10):
        shape, params = hull_shape(name, narrow, np.random.default_rng(seed))
        for key in ("a", "b", "c"):
            assert 0.025 <= params[key] <= 0.03
        if name == "superquadric":
            assert 0.5 <= params["e1"] <= 0.7 and 0.5 <= params["e2"] <= 0.7
        else:
            assert 10 <= params["vertices"] <= 12 and len(shape.geometry.points) == \
                params["vertices"]
        assert np.all(2 * shape.half_extents <= 0.06 + 1e-12)
    obj = make_object(name, np.random.default_rng(3))
    (posed,) = obj.collision
    assert obj.mass == pytest.approx(SIZES.density * posed.volume)
    # The hull's centre of volume is the object frame's origin (the centre of mass).
    np.testing.assert_allclose(np.asarray(posed.p_OS) + posed.geometry.centroid, 0.0,
                               atol=1e-12)
    obj.validate(name)


def test_a_ring_is_closed_round_an_open_hole():
    boxes, params = family_boxes("ring", SIZES, np.random.default_rng(0))
    assert len(boxes) == RING_SEGMENTS
    inner = params["radius"] - params["width"] / 2
    for size, centre, _ in boxes:
        # The segment's inner face touches the inner circle; its ends meet the neighbours'.
        assert np.linalg.norm(centre[:2]) - size[0] / 2 == pytest.approx(inner)
        assert size[1] == pytest.approx(2 * inner * np.tan(np.pi / RING_SEGMENTS))
    assert inner > 0


def test_families_are_a_set_of_their_own_and_all_is_unchanged():
    assert SETS["families"] == FAMILIES
    assert not set(FAMILIES) & set(SETS["all"])
    objects = draw_objects(ObjectSelection(count=6, set="families"), np.random.default_rng(1))
    assert {o.name for o in objects} <= set(FAMILIES)


def test_bad_family_ranges_name_the_field():
    base = load_scenario({})
    with pytest.raises(ScenarioError, match="scene.families.arm"):
        replace_path(base, "scene.families.arm", (0.1, 0.05)).validate()
    with pytest.raises(ScenarioError, match="hole"):
        replace_path(base, "scene.families.width", (0.2, 0.3)).validate()
    with pytest.raises(ScenarioError, match="scene.families.exponent.*convex"):
        replace_path(base, "scene.families.exponent", (0.5, 3.0)).validate()
    with pytest.raises(ScenarioError, match="scene.families.vertices"):
        replace_path(base, "scene.families.vertices", (2, 10)).validate()
    with pytest.raises(ScenarioError, match="scene.families.extent"):
        replace_path(base, "scene.families.extent", (0.0, 0.1)).validate()
    s = load_scenario("scene: {families: {arm: [0.04, 0.05]}}")
    assert s.scene.families.arm == (0.04, 0.05)


def test_a_pile_of_family_objects_settles_inside_the_bin():
    from binpick.scene.drop import generate

    scenario = replace_path(replace_path(load_scenario("clutter_3d"), "scene.objects.names",
                                         list(FAMILIES)), "scene.objects.count", 5)
    state = generate(scenario)
    assert set(HULL_FAMILIES) <= {o.name for o in state.objects} <= set(FAMILIES)
    q = state.quality
    assert q.at_rest and q.inside_bin and not q.lost, q
    assert q.max_penetration < 2e-3
