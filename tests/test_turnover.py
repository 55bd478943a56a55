"""The all-day run changes its objects: parking, adding and retiring (station.turnover)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from binpick.errors import ScenarioError
from binpick.experiments.clearing import clear_round
from binpick.experiments.turnover import PARKED, Turnover
from binpick.loader import load_scenario, replace_path
from binpick.models.objects import make_object
from binpick.planning.task_state import Mode
from binpick.station.builder import StationBuilder
from binpick.station.gravity_hold import add_gravity_hold


def _with(scenario, **fields):
    for path, value in fields.items():
        scenario = replace_path(scenario, path.replace("__", "."), value)
    return scenario.validate()


def test_parked_objects_stay_put_and_added_ones_land_in_the_source_bin():
    scenario = _with(load_scenario("station"), station__turnover__interval=1.0,
                     station__turnover__add=2, station__turnover__retire=1)
    rng = np.random.default_rng(0)
    objects = [make_object(n, rng) for n in ("box", "sphere", "l_box", "polyhedron")]
    sb = StationBuilder(scenario)
    sb.add_objects(objects)
    sb.finalize()
    hold = add_gravity_hold(sb.builder, sb.plant, sb.bodies)
    scene = sb.build()
    plant, bins = scene.plant, scene.bins
    sim = Simulator(scene.diagram)
    root = sim.get_mutable_context()
    ctx = plant.GetMyMutableContextFromRoot(root)
    # Objects 0 and 1 rest in bin 1 (the target); 2 and 3 are the reserve.
    for i in (0, 1):
        p = bins[1].X_WB.multiply(np.array([0.08 * (2 * i - 1), 0.0, 0.05]))
        plant.SetFreeBodyPose(ctx, scene.bodies[i], RigidTransform(p))
    radii = np.array([o.bounding_radius for o in objects])
    turnover = Turnover(scenario.station.turnover, plant, hold, scene.bodies, radii, 2, bins,
                        10, np.random.default_rng(1))
    turnover.park_reserve(root)
    sim.Initialize()
    sim.AdvanceTo(0.5)

    def positions():
        return np.array([plant.EvalBodyPoseInWorld(ctx, b).translation() for b in scene.bodies])

    # Held against gravity: not a micrometre of sag after 0.5 s.
    parked_at = positions()[2:]
    np.testing.assert_allclose(parked_at, [turnover.park_pose(i).translation() for i in (2, 3)],
                               atol=1e-9)
    assert hold.held(hold.GetMyContextFromRoot(root)).tolist() == [False, False, True, True]
    assert not turnover.due(0.5, Mode.SETTLE) and not turnover.due(1.0, Mode.PICK)
    assert turnover.due(1.0, Mode.SETTLE)
    where = np.array([1, 1, PARKED, PARKED])
    event = turnover.apply(root, where, source=0, t=1.0)
    assert len(event.retired) == 1 and event.retired[0] in (0, 1)
    assert event.added == (2, 3)  # the queue's front first
    gone = event.retired[0]
    sim.AdvanceTo(2.5)
    p = positions()
    np.testing.assert_allclose(p[gone], turnover.park_pose(gone).translation(), atol=1e-12)
    assert turnover.parked.tolist() == [i == gone for i in range(4)]
    assert hold.held(hold.GetMyContextFromRoot(root)).tolist() == turnover.parked.tolist()
    assert bins[0].contains_xy(p[[2, 3]]).all()  # dropped into bin 0 and resting there
    z = bins[0].to_bin_frame(p[[2, 3]])[:, 2]
    assert np.all((z > 0) & (z < bins[0].rim_height))
    assert turnover.next_t == pytest.approx(2.0)
    # The retired object is back in the queue; the reserve is used in turn.
    assert list(turnover.queue) == [gone]


def test_bad_turnover_fields_name_the_field():
    base = load_scenario("station")
    with pytest.raises(ScenarioError, match="station.turnover.interval"):
        _with(base, station__turnover__interval=-1.0)
    with pytest.raises(ScenarioError, match="add and retire are both 0"):
        _with(base, station__turnover__interval=5.0, station__turnover__add=0,
              station__turnover__retire=0)
    with pytest.raises(ScenarioError, match="station.turnover.objects.count"):
        _with(base, station__turnover__objects__count=0)
    with pytest.raises(ScenarioError, match="station.turnover.objects.set"):
        from binpick.scene.drop import draw_scene_objects

        bad = _with(base, station__turnover__objects__set="nonsense")
        draw_scene_objects(bad, bad.station.turnover.objects, path="station.turnover.objects")


def test_a_clearing_run_adds_and_retires_objects_and_keeps_count(tmp_path):
    scenario = _with(load_scenario("station"), scene__objects__count=3,
                     scene__objects__set="primitives", station__sim_time=26.0,
                     station__turnover__interval=8.0, station__turnover__objects__count=3)
    summary = clear_round(scenario, 0, tmp_path)
    assert summary["added"] >= 1 and summary["retired"] >= 1, summary["turnovers"]
    assert len(summary["reserve_names"]) == 3
    in_play = sum(summary["bins_at_end"]) + summary["in_hand_at_end"] + summary["lost"]
    assert in_play == 3 + summary["added"] - summary["retired"]
    for event in summary["turnovers"]:
        assert event["t"] >= 8.0 - 1e-9 and event["source"] in (0, 1)  # t sums 0.1 s steps


def test_clear_refuses_an_unknown_turnover_set_before_any_work(tmp_path):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "binpick.cli", "clear", "--turnover", "60",
                           "--turnover-set", "nonsense", "--out", str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "station.turnover.objects.set='nonsense'" in done.stderr
    assert not (tmp_path / "run").exists()


def test_an_attempt_names_the_objects_it_lost():
    from binpick.experiments.clearing import LOST, ClearOutcome, _GroundTruth
    from binpick.planning.task_state import Event, RobotView

    judge = _GroundTruth.__new__(_GroundTruth)  # the judging alone: no plant needed
    rng = np.random.default_rng(0)
    judge.objects = [make_object(n, rng) for n in ("box", "sphere", "foam_brick")]
    judge.touched, judge.X_start, judge.turnover = "", None, None
    before = np.array([0, 0, LOST])  # the brick was lost earlier
    judge.bins_of = lambda _: np.array([LOST, 0, LOST])  # the box falls between the bins
    event = Event(0, "pick", 0, 1, 0.0, 5.0, RobotView.PLACED, phase="carry")
    judged = judge.judge(event, before, None)
    assert judged.outcome is ClearOutcome.SLIP
    assert judged.reason.endswith("; left both bins: box")
    judge.bins_of = lambda _: np.array([0, 0, LOST])
    assert "left both bins" not in judge.judge(event, before, None).reason


def test_a_collision_abort_names_what_touched_what():
    from types import SimpleNamespace

    from binpick.experiments.clearing import ClearOutcome, _GroundTruth
    from binpick.planning.task_state import Event, RobotView

    names = {1: "iiwa_link_6", 2: "left_finger", 7: "bin1_body", 9: "006_mustard_bottle"}
    judge = _GroundTruth.__new__(_GroundTruth)  # the judging alone: no plant needed
    judge.plant = SimpleNamespace(get_body=lambda i: SimpleNamespace(name=lambda: names[i]))
    pairs = {(2, 9)}
    judge.contacts = SimpleNamespace(gripper={1, 2}, body_pairs=lambda _: pairs)
    judge.fixtures = {7}
    judge.objects = [make_object("box", np.random.default_rng(0))]
    judge.bodies, judge.turnover = [], None
    judge.start_attempt(None)
    judge.bins_of = lambda _: np.array([0])
    judge.watch_contacts(None, "approach")  # the finger lands on an object: no fixture
    assert judge.touched == ""
    event = Event(0, "pick", 0, 1, 0.0, 5.0, RobotView.TRACKING, phase="approach")
    judged = judge.judge(event, np.array([0]), None)
    assert judged.outcome is ClearOutcome.COLLISION_ABORT
    assert judged.reason == ("tracking error during approach "
                             "(touching: left_finger on 006_mustard_bottle)")
    pairs.update({(7, 1)})  # then link 6 meets the bin's wall: the first touch is kept
    judge.watch_contacts(None, "carry")
    pairs.clear()
    judge.watch_contacts(None, "home")
    event = Event(0, "pick", 0, 1, 0.0, 5.0, RobotView.PLACED, phase="home")
    assert judge.judge(event, np.array([0]), None).reason == (
        "the arm touched a bin or camera during carry (iiwa_link_6 on bin1_body)")


def test_an_object_resting_on_the_pile_above_the_rim_is_in_the_bin():
    # A sphere released onto a standing cracker box rests 5 cm over the rim: in the bin,
    # not lost; held that high it is in the hand.
    from types import SimpleNamespace

    from binpick.experiments.clearing import LOST, _GroundTruth
    from binpick.models.bins import station_bins

    bins = station_bins(load_scenario("station").scene.bin)
    rim_z = bins[1].p_WB[2] + bins[1].rim_height
    judge = _GroundTruth.__new__(_GroundTruth)  # the judging alone: no plant needed
    judge.bins, judge.turnover = bins, None
    over = np.r_[bins[1].p_WB[:2], rim_z + 0.05]
    judge.positions = lambda _: np.array([over, over, np.r_[0.3, -0.3, 0.03]])
    judge.contacts = SimpleNamespace(held=lambda _: {1})
    np.testing.assert_array_equal(judge.bins_of(None), [1, LOST, LOST])
