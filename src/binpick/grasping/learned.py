"""The learned grasp ranker's model file: reading it, checking it, predicting with it.

A model file is JSON (``FORMAT``): what it predicts, the feature version and
names it was trained on (``grasping.features``), its training record, and the
gradient-boosted trees as LightGBM's own text format (no pickle: a model file is
data, never code). ``binpick train`` writes one; ``grasp.model`` names it (the
file, or the folder holding ``MODEL_FILE``).

LightGBM is the optional ``[learn]`` extra, imported only here and only when a
model is loaded.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binpick.errors import ModelError
from binpick.grasping.features import FEATURE_VERSION, FEATURES

FORMAT = "binpick.grasp_model/1"
MODEL_FILE = "grasp_model.json"
LEARN_EXTRA = "pip install 'binpick[learn]' (LightGBM)"


def lightgbm():
    """The lightgbm module, or a ModelError saying how to install it."""
    try:
        import lightgbm as lgb
    except ImportError:
        raise ModelError(f"the learned ranker needs LightGBM: {LEARN_EXTRA}") from None
    return lgb


@dataclass(frozen=True)
class GraspModel:
    """A loaded model: ``predict(features)`` gives each candidate's success probability.

    path: where it was read from. info: the file's training record (``binpick train``).
    """

    path: Path
    booster: object
    info: dict

    def predict(self, features: np.ndarray) -> np.ndarray:
        """(K,) probability of success of K candidates' feature rows (K, len(FEATURES))."""
        features = np.asarray(features, float)
        if features.ndim != 2 or features.shape[1] != len(FEATURES):
            raise ModelError(f"features have shape {features.shape}; expected (K, "
                             f"{len(FEATURES)}) for feature version {FEATURE_VERSION}")
        if not len(features):
            return np.zeros(0)
        return np.asarray(self.booster.predict(features, num_threads=1), float)


def shipped_model() -> Path:
    """The model that ships with binpick (``trained/``; its card says how it was made)."""
    return Path(__file__).resolve().parent / "trained" / MODEL_FILE


def model_path(path: str | Path) -> Path:
    """The model file ``path`` names: itself, or ``MODEL_FILE`` inside a folder."""
    path = Path(path).expanduser()
    return path / MODEL_FILE if path.is_dir() else path


def model_document(booster_text: str, info: dict) -> dict:
    """The JSON document of a model file (``binpick train`` writes it)."""
    return {"format": FORMAT, "predicts": "P(success) of a grasp candidate",
            "feature_version": FEATURE_VERSION, "features": list(FEATURES),
            "info": info, "lightgbm_model": booster_text}


_CACHE: dict[tuple[str, int, int], GraspModel] = {}


def load_model(path: str | Path) -> GraspModel:
    """Read and check a model file; ModelError naming it if it is missing, corrupt, of
    another format or trained on another feature version. Loaded models are cached by
    path, size and modification time (a plan loads it once, not per call)."""
    file = model_path(path)
    try:
        stat = file.stat()
    except OSError:
        raise ModelError(f"grasp model {str(file)!r} does not exist; train one with "
                         "`binpick train --data DIR --out FOLDER`, or set grasp.ranker: "
                         "geometric") from None
    key = (str(file.resolve()), stat.st_size, stat.st_mtime_ns)
    if key in _CACHE:
        return _CACHE[key]
    try:
        doc = json.loads(file.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise ModelError(f"grasp model {str(file)!r} is not a readable JSON model file "
                         f"({type(e).__name__}: {str(e)[:120]})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise ModelError(f"grasp model {str(file)!r} has format {found!r}; expected {FORMAT!r}")
    if doc.get("feature_version") != FEATURE_VERSION or doc.get("features") != list(FEATURES):
        raise ModelError(
            f"grasp model {str(file)!r} was trained on feature version "
            f"{doc.get('feature_version')!r}; this binpick computes version {FEATURE_VERSION} "
            f"({len(FEATURES)} features): label new data with `binpick data` and retrain")
    text = doc.get("lightgbm_model")
    if not isinstance(text, str) or not text:
        raise ModelError(f"grasp model {str(file)!r} holds no trees (lightgbm_model)")
    lgb = lightgbm()
    try:
        booster = lgb.Booster(model_str=text)
    except Exception as e:  # LightGBM raises its own error type for a damaged model
        raise ModelError(f"grasp model {str(file)!r} has damaged trees: {str(e)[:160]}") from None
    if booster.num_feature() != len(FEATURES):
        raise ModelError(f"grasp model {str(file)!r} expects {booster.num_feature()} features; "
                         f"expected {len(FEATURES)}")
    model = GraspModel(file, booster, dict(doc.get("info") or {}))
    _CACHE.clear()  # one model at a time is the common case; never grow without bound
    _CACHE[key] = model
    return model
