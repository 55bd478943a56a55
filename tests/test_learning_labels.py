"""Labelled grasps: candidates of one pile state tried in physics, each from the same start."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from binpick.experiments import dataset
from binpick.experiments.grasp_trial import GraspStatus, far_objects, run_grasp_trial
from binpick.experiments.labelling import (
    FEATURE_PREFIX,
    choose_candidates,
    label_grasp,
    label_round,
)
from binpick.grasping.features import FEATURES
from binpick.loader import load_scenario, replace_path, to_dict
from binpick.models.bins import station_bins
from binpick.models.gripper import WSG_50
from binpick.models.objects import ObjectSpec, Shape, solid_inertia
from binpick.scene.state import QualityReport, SceneState
from binpick.spec.learning import LabellingSpec

SCENARIO = load_scenario({"seed": 1})
CENTRE = np.array(station_bins(SCENARIO.scene.bin)[0].p_WB)  # floor-top centre of bin 0
TOP_DOWN = RotationMatrix(np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]))
BRICK = (0.04, 0.05, 0.05)  # m; x is the closing direction


def _brick(name="brick"):
    shape = Shape("box", BRICK)
    return ObjectSpec(name, 0.1, solid_inertia(shape, 0.1), (shape,))


def _state(positions):
    objects = [_brick(f"brick{i}") for i in range(len(positions))]
    X_WO = np.array([RigidTransform(np.asarray(p, float) + [0, 0, 0.5 * BRICK[2]])
                     .GetAsMatrix4() for p in positions]).reshape(-1, 4, 4)
    return SceneState(SCENARIO, objects, X_WO, QualityReport(True, True, 0.0))


def _top_down(p_bottom):
    return RigidTransform(TOP_DOWN, np.asarray(p_bottom, float)
                          + [0.0, 0.0, 0.5 * BRICK[2] + WSG_50.pad_center_y]).GetAsMatrix4()


def test_a_known_good_grasp_is_a_success_and_one_in_empty_space_a_miss_from_one_state():
    state = _state([CENTRE])
    before = state.X_WO.copy()
    good, _ = label_grasp(state, _top_down(CENTRE), SCENARIO)
    empty, _ = label_grasp(state, _top_down(CENTRE + [0.0, 0.15, 0.0]), SCENARIO)
    assert good.status is GraspStatus.SUCCESS, good.reason
    assert empty.status is GraspStatus.MISS, empty.reason
    np.testing.assert_array_equal(state.X_WO, before)  # both started from the same pile


def test_far_objects_are_frozen_and_the_outcome_indexes_the_whole_pile():
    # A brick in the far corner, the one grasped at the centre: index 1.
    far_corner = CENTRE + [0.2, 0.12, 0.0]
    state = _state([far_corner, CENTRE])
    X = _top_down(CENTRE)
    assert far_objects(state, X, 0.1, 0.5, SCENARIO.grasp.pregrasp_distance) == [0]
    assert far_objects(state, X, 0.5, 0.5, SCENARIO.grasp.pregrasp_distance) == []
    frozen, n = label_grasp(state, X, SCENARIO)
    free = run_grasp_trial(state, X, scenario=SCENARIO)
    assert n == 1
    assert frozen.status is free.status is GraspStatus.SUCCESS
    assert frozen.lifted == free.lifted == (1,)
    assert frozen.X_WO_final.shape == (2, 4, 4)
    np.testing.assert_array_equal(frozen.X_WO_final[0], state.X_WO[0])  # welded in place
    np.testing.assert_allclose(frozen.X_WO_final[1], free.X_WO_final[1], atol=2e-3)


def test_bad_frozen_indices_are_refused():
    from binpick.errors import ScenarioError

    with pytest.raises(ScenarioError, match="frozen"):
        run_grasp_trial(_state([CENTRE]), _top_down(CENTRE), scenario=SCENARIO, frozen=[3])


def test_the_choice_covers_the_top_a_spread_and_random_ranks_without_repeats():
    order = np.arange(40)
    chosen = choose_candidates(order, LabellingSpec(top=4, spread=4, random=4),
                               np.random.default_rng(0))
    ranks = [r for r, _ in chosen]
    assert ranks[:4] == [0, 1, 2, 3] and len(set(ranks)) == 12
    spread = [r for r, pick in chosen if pick == 1]
    assert spread[0] == 4 and spread[-1] == 39  # from just after the top to the last
    again = choose_candidates(order, LabellingSpec(top=4, spread=4, random=4),
                              np.random.default_rng(0))
    assert again == chosen
    few = choose_candidates(np.arange(3), LabellingSpec(top=2, spread=4, random=4),
                            np.random.default_rng(0))
    assert sorted(r for r, _ in few) == [0, 1, 2]


def test_bad_labelling_specs_name_the_field():
    from binpick.errors import ScenarioError

    with pytest.raises(ScenarioError, match="labelling.stages"):
        load_scenario({"labelling": {"stages": 0}})
    with pytest.raises(ScenarioError, match="all 0"):
        load_scenario({"labelling": {"top": 0, "spread": 0, "random": 0}})


@pytest.fixture(scope="module")
def labelled_pile(tmp_path_factory):
    scenario = load_scenario("clutter_bench")
    for path, value in (("scene.objects.count", 2), ("scene.objects.set", "primitives"),
                        ("labelling.stages", 2), ("labelling.top", 1),
                        ("labelling.spread", 1), ("labelling.random", 1)):
        scenario = replace_path(scenario, path, value)
    out = tmp_path_factory.mktemp("labels")
    summary = label_round(to_dict(scenario), 0, out)
    return scenario, out, summary


def test_a_round_writes_one_row_per_label_with_rank_and_features(labelled_pile):
    scenario, out, summary = labelled_pile
    table = dataset.consolidate(out)
    assert len(table) == summary["labels"] >= 3
    assert summary["stages"] >= 1 and summary["feature_version"] >= 1
    terms = [dict(t) for t in table.column("cost_terms").to_pylist()]
    for t in terms:
        assert all(FEATURE_PREFIX + f in t for f in FEATURES)
        assert {"rank", "stage", "pick", "frozen"} <= set(t)
    stage0 = [t for t in terms if t["stage"] == 0]
    assert [t["pick"] for t in stage0][:1] == [0.0] and stage0[0]["rank"] == 0.0
    assert set(table.column("outcome").to_pylist()) <= {s.value for s in GraspStatus}
    assert all(len(c) > 0 for c in table.column("cloud_G").to_pylist())


def test_a_round_is_deterministic(labelled_pile, tmp_path):
    scenario, out, _ = labelled_pile
    label_round(to_dict(scenario), 0, tmp_path)
    a = dataset.consolidate(out)  # not the file another test may or may not have written
    b = dataset.consolidate(tmp_path)
    assert a.column("outcome").to_pylist() == b.column("outcome").to_pylist()
    assert a.column("X_WG").to_pylist() == b.column("X_WG").to_pylist()
    assert a.column("cost_terms").to_pylist() == b.column("cost_terms").to_pylist()


def test_the_labelling_spec_round_trips_in_the_scenario():
    s = dataclasses.replace(SCENARIO, labelling=LabellingSpec(stages=2, random=0))
    again = load_scenario(to_dict(s))
    assert again.labelling == s.labelling
