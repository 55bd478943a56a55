"""The grasp-success model: training, its file, and ranking with it."""

import dataclasses
import json

import numpy as np
import pytest

from _grasp_helpers import CFG, box_grid_cloud
from _labelled_sets import labelled_folder
from binpick.errors import ModelError, OutputError
from binpick.experiments.dataset import SchemaVersionError
from binpick.grasping.cost import GraspScene
from binpick.grasping.features import FEATURES, grasp_features
from binpick.grasping.learned import FORMAT, MODEL_FILE, load_model
from binpick.grasping.scoring import plan_grasp

pytest.importorskip("lightgbm")

from binpick.experiments.training import (  # noqa: E402
    read_labelled,
    roc_auc,
    scores,
    split_by_pile,
    train_model,
)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    base = tmp_path_factory.mktemp("learn")
    data = labelled_folder(base / "data")
    card = train_model(read_labelled([data]), base / "model", seed=3)
    return base, data, card


def test_training_on_a_tiny_set_learns_the_rule_and_writes_its_card(trained):
    base, _, card = trained
    assert card.validation["auc"] > 0.8  # labels follow contact_alignment, 10% flipped
    assert card.labels["train"] + card.labels["validation"] == 12 * 40
    assert not set(card.piles["train_seeds"]) & set(card.piles["validation_seeds"])
    assert next(iter(card.importance)) == "contact_alignment"
    assert (base / "model" / "model_card.md").read_text().startswith("| figure |")
    model = load_model(base / "model")
    assert model.path.name == MODEL_FILE
    X = np.full((2, len(FEATURES)), 0.5)
    X[:, FEATURES.index("contact_alignment")] = [0.1, 0.9]
    p = model.predict(X)
    assert p[1] > 0.7 > 0.3 > p[0]


def test_training_reproduces_bit_for_bit_with_the_same_seed(trained, tmp_path):
    base, data, _ = trained
    train_model(read_labelled([data]), tmp_path / "again", seed=3)
    assert (tmp_path / "again" / MODEL_FILE).read_bytes() == \
        (base / "model" / MODEL_FILE).read_bytes()


def test_a_model_is_scored_on_other_labels_as_on_its_validation_piles(trained):
    base, data, card = trained
    labelled = read_labelled([data])
    s = scores(labelled, load_model(base / "model").predict(labelled.X))
    assert s["labels"] == len(labelled) and s["auc"] > 0.8 and s["auc_within"] > 0.8
    assert abs(s["auc_within_geometric"] - 0.5) < 0.15  # the rank is the row's index here
    assert s["top1"]["states"] == 12 * 2  # two stages a pile
    assert s["top1"]["model_within_tiers"] > s["top1"]["geometric"]  # the rank is noise here
    assert set(s) - {"labels"} == set(card.validation)


def test_the_split_is_by_pile_and_seeded(trained):
    _, data, _ = trained
    labelled = read_labelled([data])
    train, val = split_by_pile(labelled, 0.25, seed=1)
    assert not set(labelled.pile[train]) & set(labelled.pile[val])
    assert len(np.unique(labelled.pile[val])) == 3
    again = split_by_pile(labelled, 0.25, seed=1)
    np.testing.assert_array_equal(again[1], val)


def test_the_training_figure_is_written(trained, tmp_path):
    from binpick.viz.learning import save_training_figure

    _, _, card = trained
    path = save_training_figure(card, tmp_path / "training.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_roc_auc_within_states_counts_only_pairs_of_the_same_state():
    from binpick.experiments.training import LabelledSet, roc_auc_within_states

    # Two states: each ordered right by the score, but state 1's scores all sit above
    # state 0's, so the pooled AUC sees a failure of state 1 above a success of state 0.
    y = np.array([0, 1, 0, 1])
    score = np.array([0.1, 0.2, 0.8, 0.9])
    data = LabelledSet(np.zeros((4, len(FEATURES))), y, np.array([5, 5, 6, 6]),
                       np.zeros(4, int), np.arange(4.0), np.array(["x"] * 4, object), ())
    assert roc_auc_within_states(data, score) == 1.0
    assert roc_auc(y, score) == 0.75
    assert np.isnan(roc_auc_within_states(data.take(np.array([0, 2])), score[[0, 2]]))


def test_roc_auc_matches_its_definition():
    assert roc_auc(np.array([0, 0, 1, 1]), np.array([0.1, 0.2, 0.3, 0.4])) == 1.0
    assert roc_auc(np.array([1, 1, 0, 0]), np.array([0.1, 0.2, 0.3, 0.4])) == 0.0
    assert roc_auc(np.array([0, 1]), np.array([0.5, 0.5])) == 0.5
    assert np.isnan(roc_auc(np.array([1, 1]), np.array([0.1, 0.2])))


def test_missing_corrupt_and_foreign_model_files_are_named(trained, tmp_path):
    base, _, _ = trained
    with pytest.raises(ModelError, match="does not exist"):
        load_model(tmp_path / "nothing.json")
    bad = tmp_path / "corrupt.json"
    bad.write_text("{not json")
    with pytest.raises(ModelError, match="corrupt.json.*not a readable JSON"):
        load_model(bad)
    doc = json.loads((base / "model" / MODEL_FILE).read_text())
    for name, change, match in (("format.json", {"format": "other/1"}, "format 'other/1'"),
                                ("old.json", {"feature_version": 0}, "feature version 0"),
                                ("empty.json", {"lightgbm_model": ""}, "no trees"),
                                ("damaged.json", {"lightgbm_model": "tree\nnonsense"},
                                 "damaged trees")):
        path = tmp_path / name
        path.write_text(json.dumps({**doc, **change}))
        with pytest.raises(ModelError, match=match) as e:
            load_model(path)
        assert name in str(e.value)
    assert doc["format"] == FORMAT


def test_data_of_another_schema_or_feature_version_is_refused(tmp_path):
    with pytest.raises(SchemaVersionError, match="schema version 2"):
        read_labelled([labelled_folder(tmp_path / "v2", piles=2, per_pile=2,
                                       schema_version=2)])
    with pytest.raises(OutputError, match="features of version"):
        read_labelled([labelled_folder(tmp_path / "f0", piles=2, per_pile=2,
                                       feature_version=0)])
    with pytest.raises(OutputError, match="no binpick run"):
        read_labelled([tmp_path])
    run = tmp_path / "bench"
    labelled_folder(run, piles=1, per_pile=1)
    doc = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps({**doc, "sampler": "antipodal"}))
    with pytest.raises(OutputError, match="not labelled grasps"):
        read_labelled([run])


def test_the_learned_ranker_returns_only_grasps_the_geometric_checks_keep(trained):
    base, _, _ = trained
    cloud = box_grid_cloud((0.05, 0.12, 0.06), center=(0.0, 0.0, 0.03))
    learned = dataclasses.replace(CFG, ranker="learned", model=str(base / "model"),
                                  rank_pool=30)
    plan_l = plan_grasp(cloud, learned, np.random.default_rng(0))
    plan_g = plan_grasp(cloud, CFG, np.random.default_rng(0))
    assert plan_l.ok and len(plan_l.top) == CFG.top_k
    assert np.all(np.isfinite(plan_l.top.total))
    assert np.all(np.isfinite(plan_l.top_p_success)) and np.all(np.isnan(plan_g.top_p_success))
    # Every grasp it returns is one the geometric checks found feasible, at its tier.
    feasible = plan_g.candidates.X_WG[plan_g.candidates.finite]
    for X in plan_l.top.X_WG:
        assert np.min(np.abs(feasible - X).reshape(len(feasible), -1).max(axis=1)) < 1e-12
    assert np.all(np.diff(plan_l.top.tier) >= 0)  # the tiers' order stays
    tier = plan_l.top.tier
    p = plan_l.top_p_success
    for t in np.unique(tier):  # within a tier, by the model's probability
        assert np.all(np.diff(p[tier == t]) <= 1e-12)
    feats = grasp_features(plan_l.top, GraspScene.build(cloud), learned)
    np.testing.assert_allclose(load_model(base / "model").predict(feats), p)


def test_the_learned_ranker_without_a_model_is_a_clear_error(tmp_path):
    from binpick.errors import ScenarioError

    with pytest.raises(ScenarioError, match="grasp.model"):
        dataclasses.replace(CFG, ranker="learned").validate()
    with pytest.raises(ScenarioError, match="grasp.ranker"):
        dataclasses.replace(CFG, ranker="magic").validate()
    cloud = box_grid_cloud((0.05, 0.12, 0.06), center=(0.0, 0.0, 0.03))
    with pytest.raises(ModelError, match="does not exist"):
        plan_grasp(cloud, dataclasses.replace(CFG, ranker="learned",
                                              model=str(tmp_path / "none")),
                   np.random.default_rng(0))


def test_the_shipped_model_loads_and_ranks_a_plan():
    from binpick.grasping.learned import shipped_model

    model = load_model(shipped_model())
    assert model.info["feature_version"] == model.info.get("feature_version", -1) >= 1
    assert model.info["piles"]["train"] > 0 and model.info["labels"]["train"] > 0
    cloud = box_grid_cloud((0.05, 0.12, 0.06), center=(0.0, 0.0, 0.03))
    plan = plan_grasp(cloud, dataclasses.replace(CFG, ranker="learned",
                                                 model=str(shipped_model())),
                      np.random.default_rng(0))
    assert plan.ok and np.all((plan.top_p_success > 0) & (plan.top_p_success < 1))
    assert shipped_model().stat().st_size < 5e6  # a few MB at most in the repository


def test_the_learned_ranker_drops_grasps_the_model_expects_to_fail(trained):
    base, _, _ = trained
    cloud = box_grid_cloud((0.05, 0.12, 0.06), center=(0.0, 0.0, 0.03))
    config = dataclasses.replace(CFG, ranker="learned", model=str(base / "model"))
    keep_all = plan_grasp(cloud, dataclasses.replace(config, min_p_success=0.0),
                          np.random.default_rng(0))
    p_all = keep_all.top_p_success
    threshold = float(np.median(p_all))  # between the plan's own scores
    some = plan_grasp(cloud, dataclasses.replace(config, min_p_success=threshold),
                      np.random.default_rng(0))
    assert np.all(some.top_p_success >= threshold) and 0 < len(some.top) <= len(keep_all.top)
    assert p_all.max() < 0.999999
    none = plan_grasp(cloud, dataclasses.replace(config, min_p_success=0.999999),
                      np.random.default_rng(0))
    assert not none.ok and str(none.status) == "no_grasp"
