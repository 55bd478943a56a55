"""Synthetic labelled-grasp folders in the layout `binpick data` writes."""

import json
from pathlib import Path

import numpy as np

from binpick.experiments import dataset
from binpick.experiments.labelling import FEATURE_PREFIX
from binpick.experiments.runner import SCHEMA_VERSION_FIELD
from binpick.grasping.features import FEATURE_VERSION, FEATURES


def labelled_folder(out: Path, piles: int = 12, per_pile: int = 40, seed: int = 0,
                    schema_version: int = dataset.SCHEMA_VERSION,
                    feature_version: int = FEATURE_VERSION) -> Path:
    """Rows whose success follows contact_alignment (above 0.5, with 10% of labels
    flipped), in a folder with run.json, attempt parts and round markers."""
    rng = np.random.default_rng(seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "run.json").write_text(json.dumps({"scenario": {}, "rounds": piles,
                                              "sampler": "labelling", "code_version": "",
                                              SCHEMA_VERSION_FIELD: schema_version}))
    a = FEATURES.index("contact_alignment")
    for pile in range(piles):
        X = rng.uniform(0.0, 1.0, size=(per_pile, len(FEATURES)))
        success = (X[:, a] > 0.5) ^ (rng.uniform(size=per_pile) < 0.1)
        for i in range(per_pile):
            terms = {FEATURE_PREFIX + f: float(v) for f, v in zip(FEATURES, X[i])}
            terms.update(rank=float(i), stage=float(i % 2), pick=0.0)
            row = dataset.attempt_row(
                scene_seed=1000 + pile, round=pile, attempt=i, sampler="antipodal",
                objects_before=5, X_WG=np.eye(4), cost=float(i), cost_terms=terms,
                outcome="success" if success[i] else "slip", reason="", target="",
                target_size=0.0, X_OG=np.full((4, 4), np.nan), lifted=[], lifted_names=[],
                finger_width=0.0, perceive_wall_s=0.0, select_wall_s=0.0, execute_wall_s=0.0,
                sim_time_s=0.0, cloud_G=np.zeros((0, 6)))
            dataset.write_attempt(out, row)
        dataset.write_round_marker(out, pile, {"round": pile, "labels": per_pile,
                                               "feature_version": feature_version})
    return out
