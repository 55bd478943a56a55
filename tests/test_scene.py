"""Drop-and-settle scenes: determinism, quality, round trips, planar, library, bad input."""

import logging

import numpy as np
import pytest

from binpick.errors import ScenarioError
from binpick.loader import load_scenario
from binpick.models.objects import NAMES, make_object
from binpick.scene.drop import generate
from binpick.scene.state import SceneState


def small(seed=3, count=3, **scene):
    return load_scenario({"seed": seed, "scene": {"objects": {"count": count, "set": "primitives"},
                                                  **scene}})


@pytest.fixture(scope="module")
def settled():
    return generate(small())


def test_same_seed_same_poses_different_seed_different(settled):
    again = generate(small())
    assert np.array_equal(settled.X_WO, again.X_WO)
    other = generate(small(seed=4))
    assert other.X_WO.shape == settled.X_WO.shape
    assert not np.allclose(other.X_WO, settled.X_WO)


def test_settled_scene_passes_quality(settled):
    q = settled.quality
    assert q.passed, q
    assert q.at_rest and q.inside_bin and not q.lost
    assert 0.0 <= q.max_penetration < 0.002
    assert settled.timings.sim_time < settled.scenario.scene.settle.timeout
    # Resting objects sit inside bin 0, below the rim plus one object size.
    from binpick.models.bins import station_bins

    bin0 = station_bins(settled.scenario.scene.bin)[0]
    p_B = bin0.to_bin_frame(settled.X_WO[:, :3, 3])
    assert np.all(p_B[:, 2] > 0) and np.all(p_B[:, 2] < bin0.rim_height)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_scene_state_round_trip_is_exact(settled, tmp_path, suffix):
    path = settled.save(tmp_path / f"scene{suffix}")
    loaded = SceneState.load(path)
    assert np.array_equal(loaded.X_WO, settled.X_WO)
    assert loaded.objects == settled.objects
    assert loaded.scenario == settled.scenario
    assert loaded.quality == settled.quality


def test_scene_file_that_is_not_a_scene_is_rejected(tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text("hello: world\n")
    with pytest.raises(ScenarioError, match="SceneState"):
        SceneState.load(path)
    with pytest.raises(ScenarioError, match="cannot be read"):
        SceneState.load(tmp_path / "missing.yaml")


def test_planar_scene_keeps_objects_in_plane():
    scenario = load_scenario("clutter_planar")
    state = generate(scenario)
    assert state.quality.passed, state.quality
    from binpick.models.bins import station_bins

    bin0 = station_bins(scenario.scene.bin)[0]
    p_B = bin0.to_bin_frame(state.X_WO[:, :3, 3])
    np.testing.assert_allclose(p_B[:, 1], 0.0, atol=1e-9)  # the plane is B's xz plane
    # The bodies only rotate about the plane normal: each body's z axis stays on it.
    from binpick.station.builder import planar_frame_pose

    z_F_W = planar_frame_pose(bin0).rotation().matrix()[:, 2]
    np.testing.assert_allclose(state.X_WO[:, :3, 2], np.tile(z_F_W, (len(state), 1)), atol=1e-9)
    assert state.q_planar.shape == (len(state), 3)


@pytest.mark.parametrize("name", NAMES)
def test_each_library_object_loads_and_simulates_without_drake_warnings(name, caplog):
    obj = make_object(name, np.random.default_rng(0))
    scenario = load_scenario({"seed": 0, "scene": {"objects": {"count": 1},
                                                   "settle": {"timeout": 0.3}}})
    with caplog.at_level(logging.WARNING):
        state = generate(scenario, objects=[obj])
    drake_warnings = [r for r in caplog.records if r.name.startswith("drake")]
    assert not drake_warnings, [r.getMessage() for r in drake_warnings]
    assert not state.quality.blew_up
    assert obj.mass > 0 and all(i > 0 for i in obj.inertia[:3])


def test_ycb_meshes_resolve_through_the_environment_variable(monkeypatch, tmp_path):
    import os

    from binpick.models.objects import YCB
    from binpick.models.resolve import ENV_VAR, resolve_url

    folder = os.environ[ENV_VAR]
    for name in YCB:
        url = make_object(name, None).visual.url
        assert str(resolve_url(url)).startswith(str(__import__("pathlib").Path(folder).resolve()))


def test_mix_weights_select_objects():
    from binpick.models.objects import draw_objects
    from binpick.spec import ObjectSelection

    sel = ObjectSelection(count=200, mix={"sphere": 3.0, "ycb": 1.0})
    names = [o.name for o in draw_objects(sel, np.random.default_rng(0))]
    share = names.count("sphere") / len(names)
    assert 0.65 < share < 0.85  # expected 0.75
    assert set(names) - {"sphere"} <= set(__import__("binpick.models.objects").models.objects.YCB)


@pytest.mark.parametrize("scene, match", [
    ({"objects": {"set": "furniture"}}, "furniture.*neither an object nor a set"),
    ({"objects": {"names": ["box", "teapot"]}}, "teapot"),
    ({"objects": {"mix": {"anvil": 1.0}}}, "anvil"),
])
def test_unknown_objects_and_sets_are_named(scene, match):
    with pytest.raises(ScenarioError, match=match):
        generate(load_scenario({"scene": scene}))


def test_more_objects_than_the_bin_holds_is_refused():
    with pytest.raises(ScenarioError, match=r"count=400.*exceeds what bin bin0 can hold"):
        generate(load_scenario({"scene": {"objects": {"count": 400, "set": "ycb"}}}))


def test_blow_up_is_a_reported_status(monkeypatch):
    from pydrake.systems.analysis import Simulator

    def explode(self, t):
        raise RuntimeError("solver failed to converge")

    monkeypatch.setattr(Simulator, "AdvanceTo", explode)
    state = generate(small())
    assert state.quality.blew_up and state.quality.status == "blew_up"
    assert "converge" in state.quality.reason


@pytest.mark.parametrize("name", sorted(p.stem for p in
                                        __import__("pathlib").Path(__file__).resolve()
                                        .parents[1].joinpath("scenarios").glob("*.yaml")))
def test_every_shipped_scenario_runs_briefly(name):
    from binpick.loader import replace_path

    scenario = replace_path(load_scenario(name), "scene.settle.timeout", 0.2)
    state = generate(scenario)
    assert len(state) == scenario.scene.objects.count
    assert not state.quality.blew_up, state.quality.reason


def test_an_object_that_spills_is_dropped_again_until_every_object_is_inside():
    import dataclasses

    from binpick.loader import replace_path

    base = replace_path(load_scenario("clutter_3d"), "scene.objects.count", 10)
    base = dataclasses.replace(base, seed=0).validate()
    without = generate(replace_path(base, "scene.settle.redrops", 0).validate())
    assert without.quality.status == "outside_bin" and without.quality.lost  # it spills
    state = generate(base)
    q = state.quality
    assert q.passed and q.inside_bin and not q.lost, q
    assert q.redropped == without.quality.lost and q.redrop_rounds >= 1
    again = generate(base)  # re-drops are drawn from the seed like everything else
    assert np.array_equal(again.X_WO, state.X_WO) and again.quality == q


def test_the_lower_object_of_a_pair_pressed_in_too_deep_is_the_one_dropped_again():
    from pydrake.math import RigidTransform

    from binpick.models.bins import station_bins
    from binpick.models.objects import ObjectSpec
    from binpick.models.shapes import Shape, solid_inertia
    from binpick.scene.drop import _squashed, build_scene_station

    scenario = load_scenario("clutter_bench")
    floor = station_bins(scenario.scene.bin)[0].X_WB

    def box(name):
        shape = Shape("box", (0.06, 0.06, 0.05))
        return ObjectSpec(name, 0.2, solid_inertia(shape, 0.2), (shape,))

    objects = [box("top"), box("apart"), box("sunk"), box("under")]
    scene = build_scene_station(scenario, objects)
    context = scene.diagram.CreateDefaultContext()
    plant_context = scene.plant.GetMyMutableContextFromRoot(context)
    # p_BO of each box: "top" 4 mm into "under", "sunk" 3 mm into the floor, "apart" resting.
    for body, p_BO in zip(scene.bodies, ([0.0, 0.0, 0.071], [0.15, 0.1, 0.025],
                                         [-0.15, -0.1, 0.022], [0.0, 0.0, 0.025])):
        scene.plant.SetFreeBodyPose(plant_context, body, floor @ RigidTransform(p_BO))
    assert _squashed(scene, context, 0.002).tolist() == [2, 3]  # "sunk", and "under", not "top"
    assert _squashed(scene, context, 0.005).tolist() == []


@pytest.mark.slow
def test_a_pile_with_an_object_pressed_in_too_deep_drops_it_again():
    import dataclasses

    from binpick.loader import replace_path

    base = replace_path(load_scenario("clutter_3d"), "scene.objects.count", 10)
    base = dataclasses.replace(base, seed=6).validate()  # the foam brick under a cracker box
    without = generate(replace_path(base, "scene.settle.redrops", 0).validate()).quality
    assert without.status == "penetration" and not without.lost, without
    q = generate(base).quality
    assert q.passed and q.redrop_rounds >= 1 and q.redropped, q


def test_redrop_positions_are_inside_above_the_pile_and_away_from_it():
    from binpick.models.bins import station_bins
    from binpick.scene.placement import redrop_positions_B

    bin_ = station_bins(load_scenario("clutter_3d").scene.bin)[0]
    occupied = np.array([[-0.1, -0.15, 0.05], [-0.1, 0.15, 0.08], [0.0, 0.0, 0.04]])
    radii = np.array([0.04, 0.03])
    p = redrop_positions_B(radii, occupied, np.full(3, 0.05), bin_, np.random.default_rng(0),
                           0.005)
    assert np.all(np.abs(p[:, :2]) <= bin_.inner_half[:2] - radii[:, None] - 0.005 + 1e-9)
    assert np.all(p[:, 2] > max(0.08 + 0.05, bin_.rim_height))
    assert p[1, 2] > p[0, 2]  # the second starts above the first
    assert p[0, 0] > 0.05  # the free side of the bin (the pile is at x <= 0)


def test_an_object_flung_out_of_the_cell_is_dropped_again_not_a_blow_up(monkeypatch):
    from pydrake.multibody.math import SpatialVelocity

    from binpick.scene import drop

    start = drop._set_start_poses

    def fling_the_first(scene, plant_context, objects, target, scenario):
        start(scene, plant_context, objects, target, scenario)
        # A contact artefact throws thin compliant parts like this: 40 m/s straight up.
        scene.plant.SetFreeBodySpatialVelocity(
            plant_context, scene.bodies[0],
            SpatialVelocity(np.zeros(3), np.array([0.0, 0.0, 40.0])))

    monkeypatch.setattr(drop, "_set_start_poses", fling_the_first)
    q = generate(small()).quality
    assert not q.blew_up and 0 in q.redropped and q.inside_bin and not q.lost, q


def _box_stack(scenario, z_top):
    """A 10 cm base box on bin 0's floor and a 5 cm box ``z_top`` m above the floor."""
    from binpick.models.bins import station_bins
    from binpick.models.objects import ObjectSpec
    from binpick.models.shapes import Shape, solid_inertia

    def box(name, size, mass):
        shape = Shape("box", size)
        return ObjectSpec(name, mass, solid_inertia(shape, mass), (shape,))

    floor = station_bins(scenario.scene.bin)[0].X_WB.GetAsMatrix4()
    X_WO = np.array([floor, floor])
    X_WO[0, 2, 3] += 0.025
    X_WO[1, 2, 3] += z_top
    return [box("base", (0.10, 0.10, 0.05), 0.3), box("top", (0.05, 0.05, 0.05), 0.1)], X_WO


def test_settle_state_lets_an_object_fall_once_its_support_is_gone():
    from binpick.scene.drop import settle_state
    from binpick.scene.state import QualityReport

    scenario = load_scenario("clutter_bench")
    # The base on the floor, the top box resting on it.
    objects, X_WO = _box_stack(scenario, 0.075)
    stack = SceneState(scenario, objects, X_WO, QualityReport(True, True, 0.0))
    resting = settle_state(stack)
    assert resting.quality.at_rest and resting.quality.passed
    assert abs(resting.X_WO[1, 2, 3] - X_WO[1, 2, 3]) < 2e-3  # a stack at rest stays put

    fallen = settle_state(stack.without([0]))  # the base carried away
    assert fallen.quality.at_rest and not fallen.quality.lost
    assert abs(fallen.X_WO[0, 2, 3] - X_WO[0, 2, 3]) < 2e-3  # on the floor now

    # A pile whose last object a push put out of the bin: nothing to settle, no error.
    empty = settle_state(stack.without([0, 1]))
    assert len(empty) == 0 and empty.quality.at_rest and not empty.quality.lost


def test_a_presettled_pile_is_judged_at_the_scenarios_own_physics(settled, monkeypatch):
    from binpick.scene import drop

    contacts = []
    build = drop.build_scene_station
    monkeypatch.setattr(drop, "build_scene_station", lambda scenario, objects, **kw: (
        contacts.append(scenario.physics.contact_model) or build(scenario, objects, **kw)))
    state = generate(small(settle={"presettle": True}))
    # The cheap fall first, then the scenario's hydroelastic settle, whose report it is.
    assert contacts == ["hydroelastic_with_fallback", "point"]
    assert state.quality.passed and state.quality.at_rest, state.quality
    assert state.timings.sim_time > 0
    assert np.array_equal(generate(small(settle={"presettle": True})).X_WO, state.X_WO)
    assert not np.allclose(state.X_WO, settled.X_WO)  # another pile, as documented


def test_presettle_is_refused_for_planar_scenes():
    with pytest.raises(ScenarioError, match="presettle"):
        load_scenario({"scene": {"planar": True, "settle": {"presettle": True}}})


def _simulating(scenario, objects, X_WO):
    """(station, initialised simulator, plant context) of ``objects`` at poses ``X_WO``."""
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator

    from binpick.scene.drop import build_scene_station

    scene = build_scene_station(scenario, objects)
    simulator = Simulator(scene.diagram)
    plant_context = scene.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    for body, X in zip(scene.bodies, X_WO):
        scene.plant.SetFreeBodyPose(plant_context, body, RigidTransform(X))
    simulator.Initialize()
    return scene, simulator, plant_context


def test_a_resting_object_sleeps_until_a_falling_one_touches_it_then_wakes():
    from binpick.scene.sleep import Sleepers

    scenario = load_scenario("clutter_bench")
    objects, X_WO = _box_stack(scenario, 0.25)  # the top box falls 17.5 cm onto the base
    scene, simulator, plant_context = _simulating(scenario, objects, X_WO)
    plant = scene.plant
    sleepers = Sleepers(scene, simulator.get_mutable_context(),
                        np.array([o.bounding_radius for o in objects]))
    seen, t = [], 0.0
    while t < 0.6:
        t += 0.02
        simulator.AdvanceTo(t)
        V = np.array([plant.EvalBodySpatialVelocityInWorld(plant_context, b).get_coeffs()
                      for b in scene.bodies])
        p_WO = np.array([plant.EvalBodyPoseInWorld(plant_context, b).translation()
                         for b in scene.bodies])
        sleepers.update(p_WO, np.linalg.norm(V[:, 3:], axis=1), 0.01, 0.06, 0.02)
        seen.append((sleepers.asleep.copy(), [j.is_locked(plant_context) for j in sleepers.joints]))
    asleep = np.array([s for s, _ in seen])
    assert all(list(s) == locked for s, locked in seen)  # asleep means its joint is locked
    first = int(np.argmax(asleep[:, 0]))
    assert asleep[first, 0] and not asleep[first, 1]  # the base sleeps while the box falls
    assert not asleep[first:, 0].all()  # and the box's landing on it wakes it
    sleepers.wake_all()
    assert not any(j.is_locked(plant_context) for j in sleepers.joints)


def test_a_slept_pile_is_judged_awake_and_repeats_by_seed():
    state = generate(small(settle={"sleep": True}))
    assert state.quality.passed and state.quality.at_rest, state.quality
    assert np.array_equal(generate(small(settle={"sleep": True})).X_WO, state.X_WO)


def test_sleeping_beside_an_object_on_the_ground_does_not_crash():
    # Drake 1.51 read out of bounds when a joint was locked while anything touched
    # geometry of the world body (the ground was one): it crashed the process.
    scenario = load_scenario("clutter_bench")
    objects, X_WO = _box_stack(scenario, 0.075)
    # The small box on the ground, far from the bins.
    X_WO[1, :3, 3] = [1.5, 1.5, 0.0249 - scenario.scene.bin.floor_thickness]
    scene, simulator, plant_context = _simulating(scenario, objects, X_WO)
    plant = scene.plant
    simulator.AdvanceTo(0.1)
    next(plant.get_joint(j) for j in plant.GetJointIndices()
         if plant.get_joint(j).child_body().index() == scene.bodies[0].index()).Lock(plant_context)
    simulator.AdvanceTo(0.2)
    p_WO = plant.EvalBodyPoseInWorld(plant_context, scene.bodies[1]).translation()
    assert np.allclose(p_WO[:2], [1.5, 1.5], atol=0.01)  # still resting on the ground


def test_sleeping_refuses_fixtures_on_the_world_body_instead_of_crashing():
    from pydrake.geometry import Box
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator

    from binpick.models.register import proximity_properties
    from binpick.scene.sleep import Sleepers
    from binpick.station.builder import StationBuilder

    scenario = load_scenario("clutter_bench")
    sb = StationBuilder(scenario)
    sb.plant.RegisterCollisionGeometry(sb.plant.world_body(), RigidTransform(), Box(1, 1, 1),
                                       "shelf", proximity_properties(scenario.physics, False))
    sb.finalize()
    scene = sb.build()
    with pytest.raises(ScenarioError, match="shelf"):
        Sleepers(scene, Simulator(scene.diagram).get_mutable_context(), np.zeros(0))


def test_sleeping_is_refused_for_planar_scenes():
    with pytest.raises(ScenarioError, match="sleep"):
        load_scenario({"scene": {"planar": True, "settle": {"sleep": True}}})
