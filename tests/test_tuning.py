"""The simulator-tuning lab: shipped tasks, the search, resuming, and bad input."""

import json

import pytest

from binpick.cli import main
from binpick.errors import OutputError, ScenarioError
from binpick.experiments.tuning import EVALUATIONS, best_of, search, simulate
from binpick.loader import load_task, task_names

WRONG = {"ramp_slide": {"friction": 0.0},  # slides off the end of the floor
         "stack_of_three": {"hydroelastic_modulus": 1e4},  # too soft: sinks and sways
         "tilted_plate": {"friction": 0.1}}  # below tan 15 deg: slides off the plate


@pytest.mark.parametrize("name", ["ramp_slide", "stack_of_three", "tilted_plate"])
def test_each_shipped_task_is_met_by_its_known_good_parameters_and_not_by_wrong_ones(name):
    assert name in task_names()
    task = load_task(name)
    good = simulate(task, task.known_good)
    assert good.met, good
    bad = simulate(task, {**task.known_good, **WRONG[name]})
    assert not bad.met and bad.error > 0.0, bad


SMALL = """
name: small
duration: 0.3
fixtures: [{name: floor, size: [1, 1, 0.1], pose: {xyz: [0, 0, -0.05]}}]
bodies: [{name: cube, kind: box, size: [0.05, 0.05, 0.05], mass: 0.1,
          pose: {xyz: [0, 0, 0.03]}}]
target: {kind: region, body: cube, low: [-0.01, -0.01, 0.0], high: [0.01, 0.01, 0.05]}
parameters:
  - {name: friction, low: 0.2, high: 0.8}
  - {name: relaxation_time, low: 0.01, high: 0.1, log: true}
grid: 2
"""


def _small(tmp_path, text=SMALL):
    path = tmp_path / "small.yaml"
    path.write_text(text)
    return load_task(path)


def test_a_random_search_is_deterministic_by_seed_and_resumes(tmp_path):
    task = _small(tmp_path)
    a = search(task, tmp_path / "a", method="random", samples=4, seed=3)
    b = search(task, tmp_path / "b", method="random", samples=4, seed=3)
    assert [r.params for r in a] == [r.params for r in b]
    assert [r.error for r in a] == [r.error for r in b]
    c = search(task, tmp_path / "c", method="random", samples=4, seed=4)
    assert [r.params for r in c] != [r.params for r in a]
    # Killed after two evaluations, the last line cut short: a resume redoes only the rest.
    lines = (tmp_path / "a" / EVALUATIONS).read_text().splitlines()
    (tmp_path / "a" / EVALUATIONS).write_text("\n".join(lines[:2]) + "\n" + lines[2][:20])
    ran = []
    again = search(task, tmp_path / "a", method="random", samples=4, seed=3, resume=True,
                   progress=lambda d, n, r: ran.append(r.wall_s))
    assert [r.params for r in again] == [r.params for r in a]
    assert ran[:2] == [r.wall_s for r in a[:2]]  # the first two were read back, not re-run
    assert len((tmp_path / "a" / EVALUATIONS).read_text().splitlines()) == 4
    with pytest.raises(OutputError, match="already holds a tuning run"):
        search(task, tmp_path / "a", method="random", samples=4, seed=3)
    with pytest.raises(OutputError, match="seed: 3 in the folder, 5 now"):
        search(task, tmp_path / "a", method="random", samples=4, seed=5, resume=True)


def test_the_grid_and_the_best(tmp_path):
    task = _small(tmp_path)
    runs = search(task, tmp_path / "g")
    assert len(runs) == 4 and all(r.met for r in runs)  # a resting cube is in its region
    best = best_of(task, runs)
    assert best.met and best in runs


@pytest.mark.parametrize("change, match", [
    ("{name: stiffness, low: 1, high: 2}", "parameters\\[0\\].name='stiffness'"),
    ("{name: friction, low: 0.8, high: 0.2}", "low=0.8 > high=0.2"),
    ("{name: time_step, low: 0.0, high: 0.01}", "time step > 0"),
    ("{name: contact_model, values: [soft]}", "expected some of hydroelastic"),
])
def test_bad_parameters_are_named(tmp_path, change, match):
    text = SMALL.replace("  - {name: friction, low: 0.2, high: 0.8}", f"  - {change}")
    with pytest.raises(ScenarioError, match=match):
        _small(tmp_path, text)


def test_bad_tasks_are_named(tmp_path):
    with pytest.raises(ScenarioError, match="body='ghost'"):
        _small(tmp_path, SMALL.replace("body: cube", "body: ghost"))
    no_bodies = SMALL.replace("bodies: [{name: cube, kind: box, size: [0.05, 0.05, 0.05], "
                              "mass: 0.1,\n          pose: {xyz: [0, 0, 0.03]}}]", "bodies: []")
    with pytest.raises(ScenarioError, match="at least one free body"):
        _small(tmp_path, no_bodies.replace("kind: region, body: cube,", "kind: still,"))
    with pytest.raises(ScenarioError, match="unknown key"):
        _small(tmp_path, SMALL + "speed: 3\n")
    with pytest.raises(ScenarioError, match="not found"):
        load_task("no_such_task")


def test_an_unreachable_target_ends_with_the_best_found_and_says_so(tmp_path, capsys):
    text = SMALL.replace("low: [-0.01, -0.01, 0.0], high: [0.01, 0.01, 0.05]",
                         "low: [0.5, 0.5, 0.0], high: [0.6, 0.6, 0.05]")
    path = tmp_path / "far.yaml"
    path.write_text(text)
    out = tmp_path / "far"
    assert main(["tune", str(path), "--out", str(out)]) == 1
    said = capsys.readouterr().out
    assert "target not met: the best found ends" in said
    report = (out / "report.md").read_text()
    assert "does not meet the target" in report and (out / "time_step.png").exists()
    assert json.loads((out / "tune.json").read_text())["method"] == "grid"
    assert main(["tune"]) == 2 and "needs a TASK" in capsys.readouterr().err
