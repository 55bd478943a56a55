"""`binpick train`, `binpick data` and `--ranker learned` from the command line."""

import json
import subprocess
import sys

import pytest

from _labelled_sets import labelled_folder

pytest.importorskip("lightgbm")


def _binpick(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "binpick.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_train_writes_the_model_its_card_and_the_figure(tmp_path):
    data = labelled_folder(tmp_path / "data", piles=6, per_pile=30)
    done = _binpick("train", "--data", str(data), "--out", str(tmp_path / "model"),
                    "--validation", "0.34")
    assert done.returncode == 0, done.stderr
    assert "validation ROC-AUC" in done.stdout
    for name in ("grasp_model.json", "model_card.json", "model_card.md", "training.png"):
        assert (tmp_path / "model" / name).stat().st_size > 0
    card = json.loads((tmp_path / "model" / "model_card.json").read_text())
    assert card["piles"]["validation"] == 2 and card["labels"]["validation"] == 60


def test_train_refuses_what_is_not_labelled_data(tmp_path):
    done = _binpick("train", "--data", str(tmp_path), "--out", str(tmp_path / "m"))
    assert done.returncode == 2 and "no binpick run" in done.stderr
    done = _binpick("train", "--data", str(tmp_path), "--validation", "1.5")
    assert done.returncode == 2 and "--validation" in done.stderr


def test_a_missing_model_is_named_before_any_round_runs(tmp_path):
    missing = tmp_path / "nothing"
    done = _binpick("bench", "--rounds", "1", "--ranker", "learned", "--model", str(missing),
                    "--out", str(tmp_path / "out"), timeout=60)
    assert done.returncode == 2 and "does not exist" in done.stderr and "nothing" in done.stderr
    assert not (tmp_path / "out").exists()


def test_data_refuses_impossible_counts(tmp_path):
    done = _binpick("data", "--piles", "1", "--top", "0", "--spread", "0", "--random", "0",
                    "--out", str(tmp_path / "d"), timeout=60)
    assert done.returncode == 2 and "all 0" in done.stderr
