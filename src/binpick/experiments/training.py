"""Training the grasp-success model on labelled grasps (``binpick train``).

The labels come from ``binpick data`` folders (``experiments.labelling``). The
split is by pile seed: no pile has rows on both sides, so validation measures
piles the model never saw. The learner is LightGBM's gradient-boosted trees
on the features of ``grasping.features`` (the ``[learn]`` extra), deterministic
for a seed. The model file (``grasping.learned``) carries its card: the data,
the split, the parameters and the validation figures (ROC-AUC, Brier score,
calibration, and precision at top-1: how often the best-scored candidate of a
pile state succeeded, against the geometric cost's best on the same states).
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from binpick.errors import OutputError, ScenarioError
from binpick.experiments import dataset
from binpick.experiments.labelling import FEATURE_PREFIX
from binpick.experiments.runner import RUN_FILE, SCHEMA_VERSION_FIELD, read_run_file
from binpick.grasping.features import FEATURE_VERSION, FEATURES
from binpick.grasping.learned import MODEL_FILE, lightgbm, model_document
from binpick.io import atomic_write, write_text
from binpick.spec.grasp import GraspConfig

log = logging.getLogger(__name__)

PARAMS = {  # small trees, strong shrinkage: thousands of labels; one thread (OpenMP spins
    # when the cores are busy, e.g. with labelling running beside it)
    "objective": "binary", "learning_rate": 0.05, "num_leaves": 15, "min_data_in_leaf": 20,
    "feature_fraction": 0.9, "bagging_fraction": 0.8, "bagging_freq": 1, "lambda_l2": 1.0,
    "deterministic": True, "force_row_wise": True, "num_threads": 1, "verbose": -1,
}
MAX_TREES = 600
EARLY_STOP = 60  # trees without a better validation log-loss
CALIBRATION_BINS = 10


@dataclass(frozen=True)
class LabelledSet:
    """Feature rows (N, len(FEATURES)), labels (N,) 1 for success, each row's pile seed,
    stage and geometric rank (to group rows by pile state), and where they came from."""

    X: np.ndarray
    y: np.ndarray
    pile: np.ndarray
    stage: np.ndarray
    rank: np.ndarray
    outcome: np.ndarray
    sources: tuple[str, ...]

    def take(self, index) -> LabelledSet:
        return LabelledSet(self.X[index], self.y[index], self.pile[index], self.stage[index],
                           self.rank[index], self.outcome[index], self.sources)

    def __len__(self) -> int:
        return len(self.y)

    @property
    def state(self) -> np.ndarray:
        """(N,) one key per pile state (pile, stage): the rows one plan chose among."""
        return self.pile * 1000 + self.stage


def read_labelled(folders: list[Path]) -> LabelledSet:
    """The labelled grasps of every finished pile in ``folders`` (a run in progress can
    be read); refuses folders that are no ``binpick data`` run, of another attempt
    schema or feature version, and versions mixed across folders."""
    tables, sources = [], []
    for folder in folders:
        folder = Path(folder)
        if not (folder / RUN_FILE).is_file():
            raise OutputError(f"{str(folder)!r} holds no binpick run (no {RUN_FILE}); expected "
                              "a folder written by `binpick data`")
        settings = read_run_file(folder)
        if settings.get("sampler") != "labelling":
            raise OutputError(f"{str(folder)!r} is a {settings.get('sampler')!r} run, not "
                              "labelled grasps; expected a folder written by `binpick data`")
        found = settings.get(SCHEMA_VERSION_FIELD, 1)
        if found != dataset.SCHEMA_VERSION:
            raise dataset.version_mismatch(f"labelled grasps {str(folder)!r}", found)
        rounds = dataset.finished_rounds(folder)
        versions = {r.get("feature_version") for r in rounds.values()}
        if versions - {FEATURE_VERSION}:
            raise OutputError(
                f"{str(folder)!r} holds features of version(s) {sorted(map(str, versions))}; "
                f"this binpick computes version {FEATURE_VERSION}: label new data")
        parts = [p for p in dataset.attempt_parts(folder) if int(p.name[1:6]) in rounds]
        tables += [dataset.read_part(p) for p in parts]
        sources.append(str(folder))
    if not tables:
        raise OutputError(f"no finished pile in {', '.join(map(str, folders))}; label some "
                          "with `binpick data` first")
    table = pa.concat_tables(tables)
    terms = [dict(t) for t in table.column("cost_terms").to_pylist()]
    names = [FEATURE_PREFIX + f for f in FEATURES]
    missing = [n for n in names if n not in terms[0]]
    if missing:
        raise OutputError(f"labelled rows lack features {missing[:3]}; expected rows written "
                          "by `binpick data`")
    X = np.array([[t[n] for n in names] for t in terms], dtype=float)
    outcome = np.array(table.column("outcome").to_pylist(), dtype=object)
    return LabelledSet(
        X=X, y=(outcome == "success").astype(np.int8),
        pile=np.asarray(table.column("scene_seed").to_numpy(), np.int64),
        stage=np.array([t.get("stage", 0.0) for t in terms], dtype=int),
        rank=np.array([t.get("rank", math.nan) for t in terms]),
        outcome=outcome, sources=tuple(sources))


def split_by_pile(data: LabelledSet, validation: float, seed: int) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """(train, validation) row indices: the piles, in a seeded random order, the first
    ``validation`` fraction of them (at least one) held out."""
    piles = np.unique(data.pile)
    if len(piles) < 2:
        raise ScenarioError(f"the labelled set has {len(piles)} pile(s); a split by pile "
                            "needs at least 2")
    order = np.random.default_rng([seed, 1]).permutation(piles)
    n_val = min(max(1, round(validation * len(piles))), len(piles) - 1)
    held = np.isin(data.pile, order[:n_val])
    return np.flatnonzero(~held), np.flatnonzero(held)


def roc_auc(y: np.ndarray, p: np.ndarray) -> float:
    """The area under the ROC curve (ties count half); NaN with one class only."""
    y = np.asarray(y, bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if not n_pos or not n_neg:
        return math.nan
    order = np.argsort(p, kind="stable")
    ranks = np.empty(len(p))
    sorted_p = np.asarray(p)[order]
    # Average ranks of tied scores.
    starts = np.flatnonzero(np.r_[True, sorted_p[1:] != sorted_p[:-1]])
    ends = np.r_[starts[1:], len(p)]
    avg = 0.5 * (starts + ends - 1) + 1.0
    ranks[order] = np.repeat(avg, ends - starts)
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def calibration(y: np.ndarray, p: np.ndarray, bins: int = CALIBRATION_BINS) -> dict:
    """Per probability bin: mean predicted, observed success rate, count; and the
    expected calibration error (count-weighted mean |predicted - observed|)."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(p, edges) - 1, 0, bins - 1)
    n = np.bincount(which, minlength=bins)
    mean_p = np.bincount(which, p, bins) / np.maximum(n, 1)
    rate = np.bincount(which, y, bins) / np.maximum(n, 1)
    ece = float(np.sum(n * np.abs(mean_p - rate)) / max(len(y), 1))
    return {"predicted": mean_p.tolist(), "observed": rate.tolist(), "count": n.tolist(),
            "ece": ece}


def check_tiers(X: np.ndarray, config: GraspConfig | None = None) -> np.ndarray:
    """(N,) the demotion tier the post-checks give each feature row (N, len(FEATURES)),
    from the raw check values the features hold: 2 pitched, else 1 tilted or tight,
    else 2 when a cloud check fails, else 0 (``scoring._post_check``'s order). Labelled
    rows record a tier only for the candidates the plan checked; this gives every row
    one, offline. config: the checks' thresholds (default: GraspConfig's)."""
    config = config or GraspConfig()
    f = {name: X[:, i] for i, name in enumerate(FEATURES)}
    tilted = f["hand_tilt_cos"] < np.cos(config.max_hand_tilt)
    pitched = tilted & (f["closing_axis_z"] > np.sin(config.max_closing_tilt))
    pose = tilted | (f["clearance"] < 2 * config.pad_clearance)
    cloud = ((f["contact_alignment"] < np.cos(config.contact_angle))
             | (f["valley"] >= config.double_pick_valley)
             | (f["crease"] >= config.double_pick_crease)
             | (f["torque_arm"] > np.maximum(config.arm_tolerance,
                                             config.arm_fraction * f["half_length"])))
    return np.where(pitched, 2, np.where(pose, 1, np.where(cloud, 2, 0)))


def top1(data: LabelledSet, score: np.ndarray) -> dict:
    """Success of the best-scored row of each pile state (pile, stage): by the score
    alone, by the score within the check tiers (how the learned ranker orders), by the
    geometric cost (the lowest rank), and the best possible (any success)."""
    key = data.state
    tier = check_tiers(data.X)
    states = np.unique(key)
    picked = tiered = geometric = possible = 0
    for s in states:
        rows = np.flatnonzero(key == s)
        picked += int(data.y[rows[np.argmax(score[rows])]])
        tiered += int(data.y[rows[np.lexsort((-score[rows], tier[rows]))[0]]])
        geometric += int(data.y[rows[np.argmin(data.rank[rows])]])
        possible += int(data.y[rows].max())
    n = len(states)
    return {"states": n, "model": picked / n, "model_within_tiers": tiered / n,
            "geometric": geometric / n, "oracle": possible / n}


def roc_auc_within_states(data: LabelledSet, score: np.ndarray) -> float:
    """ROC-AUC over the pairs (success, failure) of the same pile state only: how well
    ``score`` orders the candidates a plan chooses among, which pooled ROC-AUC mixes
    with how easy each state is. NaN when no state holds both outcomes."""
    key = data.state
    concordant = pairs = 0.0
    for state in np.unique(key):
        rows = key == state
        good, bad = score[rows & (data.y == 1)], score[rows & (data.y == 0)]
        if len(good) and len(bad):
            diff = good[:, None] - bad[None, :]
            concordant += np.count_nonzero(diff > 0) + 0.5 * np.count_nonzero(diff == 0)
            pairs += diff.size
    return concordant / pairs if pairs else math.nan


def scores(data: LabelledSet, p: np.ndarray) -> dict:
    """How the success probabilities ``p`` (N,) of ``data``'s rows rank and calibrate:
    ROC-AUC (beside the geometric rank's), Brier score, calibration and ``top1``."""
    p = np.asarray(p, float)
    return {"labels": len(data), "auc": roc_auc(data.y, p),
            "auc_geometric": roc_auc(data.y, -data.rank),
            "auc_within": roc_auc_within_states(data, p),
            "auc_within_geometric": roc_auc_within_states(data, -data.rank),
            "brier": float(np.mean((p - data.y) ** 2)), "calibration": calibration(data.y, p),
            "top1": top1(data, p)}


@dataclass
class ModelCard:
    """What a model was trained on and how it scored (``model_card.json``)."""

    feature_version: int
    features: list[str]
    sources: list[str]
    seed: int
    labels: dict
    piles: dict
    params: dict
    trees: int
    train_seconds: float
    validation: dict
    curves: dict = field(default_factory=dict)
    importance: dict = field(default_factory=dict)
    lightgbm_version: str = ""

    def markdown(self) -> str:
        v = self.validation
        t1 = v["top1"]
        lines = [
            "| figure | value |", "|---|---|",
            f"| labelled grasps (train / validation) | {self.labels['train']} / "
            f"{self.labels['validation']} |",
            f"| success rate (train / validation) | {100 * self.labels['train_rate']:.1f}% / "
            f"{100 * self.labels['validation_rate']:.1f}% |",
            f"| piles (train / validation) | {self.piles['train']} / {self.piles['validation']} |",
            f"| trees | {self.trees} (trained in {self.train_seconds:.1f} s) |",
            f"| validation ROC-AUC | {v['auc']:.3f} (geometric cost: {v['auc_geometric']:.3f}) |",
            f"| validation ROC-AUC within pile states | {v['auc_within']:.3f} (geometric "
            f"cost: {v['auc_within_geometric']:.3f}) |",
            f"| validation Brier score | {v['brier']:.3f} |",
            f"| validation calibration error | {v['calibration']['ece']:.3f} |",
            f"| top-1 success over {t1['states']} pile states | model "
            f"{100 * t1['model']:.1f}% (within tiers {100 * t1['model_within_tiers']:.1f}%), "
            f"geometric {100 * t1['geometric']:.1f}%, best possible "
            f"{100 * t1['oracle']:.1f}% |",
            "| most used features | " + ", ".join(list(self.importance)[:6]) + " |",
        ]
        return "\n".join(lines) + "\n"


def train_model(data: LabelledSet, out: Path, *, seed: int = 0, validation: float = 0.2,
                limit: int | None = None) -> ModelCard:
    """Train on the labelled grasps ``data`` (``read_labelled``) and write
    ``out``/MODEL_FILE and the card (``model_card.json``, ``model_card.md``); returns
    the card."""
    lgb = lightgbm()
    train, val = split_by_pile(data, validation, seed)
    if limit is not None and limit < len(train):
        # Whole training piles in a seeded order, then the rows of the last one cut.
        order = np.random.default_rng([seed, 2]).permutation(np.unique(data.pile[train]))
        rank_of = {p: i for i, p in enumerate(order)}
        train = train[np.argsort([rank_of[p] for p in data.pile[train]], kind="stable")][:limit]
        train.sort()
    tr, va = data.take(train), data.take(val)
    if len(np.unique(tr.y)) < 2:
        only = "successes" if tr.y.all() else "failures"
        raise ScenarioError(f"the training rows hold only {only}; a success model needs both")
    params = {**PARAMS, "seed": seed}
    curves: dict = {}
    t0 = time.perf_counter()
    booster = lgb.train(
        params, lgb.Dataset(tr.X, tr.y, feature_name=list(FEATURES), free_raw_data=False),
        num_boost_round=MAX_TREES,
        valid_sets=[lgb.Dataset(tr.X, tr.y, feature_name=list(FEATURES)),
                    lgb.Dataset(va.X, va.y, feature_name=list(FEATURES))],
        valid_names=["train", "validation"],
        callbacks=[lgb.record_evaluation(curves), lgb.early_stopping(EARLY_STOP, verbose=False)])
    seconds = time.perf_counter() - t0
    trees = booster.best_iteration or booster.current_iteration()
    p = booster.predict(va.X, num_iteration=trees)
    gain = booster.feature_importance("gain", iteration=trees)
    importance = {FEATURES[i]: float(gain[i]) for i in np.argsort(gain)[::-1] if gain[i] > 0}
    card = ModelCard(
        feature_version=FEATURE_VERSION, features=list(FEATURES), sources=list(data.sources),
        seed=seed,
        labels={"train": len(tr), "validation": len(va), "train_rate": float(tr.y.mean()),
                "validation_rate": float(va.y.mean())},
        piles={"train": int(len(np.unique(tr.pile))), "validation": int(len(np.unique(va.pile))),
               "train_seeds": sorted(int(s) for s in np.unique(tr.pile)),
               "validation_seeds": sorted(int(s) for s in np.unique(va.pile))},
        params=params, trees=int(trees), train_seconds=seconds,
        validation={k: v for k, v in scores(va, p).items() if k != "labels"},
        curves={name: {k: [float(x) for x in v] for k, v in m.items()}
                for name, m in curves.items()},
        importance=importance, lightgbm_version=str(lgb.__version__))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # The model file holds no timings, so the same data and seed give the same bytes.
    document = model_document(booster.model_to_string(num_iteration=trees),
                              {k: v for k, v in asdict(card).items()
                               if k not in ("curves", "train_seconds")})
    atomic_write(out / MODEL_FILE, lambda f: f.write_text(json.dumps(document)))
    write_text(out / "model_card.json", json.dumps(asdict(card), indent=1))
    write_text(out / "model_card.md", card.markdown())
    log.info("trained %d trees on %d rows in %.1f s", trees, len(tr), seconds)
    return card
