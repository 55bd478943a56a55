"""Shared test set-up: the offline drake_models folder and small scenarios."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_SHARED_MODELS = ROOT.parent / "shared" / "drake_models"
if not os.environ.get("BINPICK_DRAKE_MODELS") and _SHARED_MODELS.is_dir():
    os.environ["BINPICK_DRAKE_MODELS"] = str(_SHARED_MODELS)


@pytest.fixture
def scenario_dict():
    """A small, fast 3D scenario as plain data."""
    return {"seed": 3, "scene": {"objects": {"count": 3, "set": "primitives"}}}
