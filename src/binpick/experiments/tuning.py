"""The simulator-tuning lab: small scenes with a target final state, and a search over
physics parameters for the ones that meet it.

``simulate(task, params)`` runs one task with ``params`` over its physics and
measures the final state against the target (an error in metres, 0 when met;
a blow-up is a status with an infinite error, never an exception). ``search``
evaluates a grid, or seeded random samples, of the task's parameters, writing
each evaluation as one JSON line the moment it ends, so a killed search
resumes where it stopped. ``sensitivity`` moves one parameter at a time from
the best set, and ``time_step_study`` runs the best set at time steps from
0.5 ms to 32 ms.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from binpick.errors import OutputError, ScenarioError
from binpick.loader import to_dict
from binpick.models.objects import primitive_object
from binpick.models.register import add_object, proximity_properties
from binpick.seeds import Stream, generator
from binpick.spec.physics import PhysicsSpec
from binpick.spec.tuning import TuneTask
from binpick.station.meshcat import add_visualizer, save_recording, start_recording
from binpick.station.physics import add_plant

# m: a body this far from the origin has left the scene (a blow-up).
WORLD_RADIUS = 5.0
FIXTURE_COLOR = np.array([0.6, 0.65, 0.7, 1.0])
EVALUATIONS = "evaluations.jsonl"
SETTINGS = "tune.json"
# s: the time steps of the time-step study.
TIME_STEPS = (0.0005, 0.001, 0.002, 0.004, 0.008, 0.016, 0.032)


@dataclass(frozen=True)
class TaskRun:
    """One simulation of a task. error: m beyond the target (0: met; inf: blew up or the
    parameters are invalid); measured: the target's quantity (the body's final position
    in the target frame, or the largest displacement of any body)."""

    params: dict
    error: float
    measured: tuple[float, ...]
    blew_up: bool = False
    reason: str = ""
    sim_time: float = 0.0
    wall_s: float = 0.0

    @property
    def met(self) -> bool:
        return self.error == 0.0

    def as_json(self) -> dict:
        return {**dataclasses.asdict(self), "error": _finite_or_none(self.error),
                "measured": [_finite_or_none(v) for v in self.measured]}

    @staticmethod
    def from_json(data: dict) -> TaskRun:
        inf = lambda v: math.inf if v is None else v  # noqa: E731
        return TaskRun(data["params"], inf(data["error"]),
                       tuple(inf(v) for v in data["measured"]), data["blew_up"],
                       data["reason"], data["sim_time"], data["wall_s"])


def _finite_or_none(v: float):
    return v if math.isfinite(v) else None


def physics_with(task: TuneTask, params: dict) -> PhysicsSpec:
    """The task's physics with ``params`` ("friction" sets both coefficients)."""
    values = dict(params)
    if "friction" in values:
        mu = float(values.pop("friction"))
        values.update(static_friction=mu, dynamic_friction=mu)
    physics = dataclasses.replace(task.physics, **values)
    physics.validate("physics")
    return physics


def _pose(placement) -> RigidTransform:
    return RigidTransform(RollPitchYaw(np.radians(placement.rpy_deg)), np.array(placement.xyz))


def simulate(task: TuneTask, params: dict, *, meshcat=None, record: str | None = None
             ) -> TaskRun:
    """Run ``task`` with ``params`` for its duration and measure the final state."""
    t0 = time.perf_counter()
    try:
        physics = physics_with(task, params)
    except ScenarioError as e:
        return TaskRun(dict(params), math.inf, (), False, f"invalid parameters: {e}")
    builder = DiagramBuilder()
    plant, scene_graph = add_plant(builder, physics)
    X_WF = {}
    for f in task.fixtures:
        X_WF[f.name] = _pose(f.pose)
        props = proximity_properties(physics, compliant=False,
                                     resolution_hint=min(f.size))
        plant.RegisterCollisionGeometry(plant.world_body(), X_WF[f.name], Box(*f.size),
                                        f.name, props)
        plant.RegisterVisualGeometry(plant.world_body(), X_WF[f.name], Box(*f.size), f.name,
                                     FIXTURE_COLOR)
    bodies = [add_object(plant, primitive_object(b.name, b.kind, b.size, b.mass), physics,
                         b.name) for b in task.bodies]
    plant.Finalize()
    if meshcat is not None:
        add_visualizer(builder, scene_graph, meshcat)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    starts = np.array([b.pose.xyz for b in task.bodies], float)
    for body, spec in zip(bodies, task.bodies):
        plant.SetFreeBodyPose(plant_context, body, _pose(spec.pose))
    simulator.Initialize()
    if meshcat is not None:
        start_recording(diagram)
    moved, t, blew_up, reason = 0.0, 0.0, False, ""
    while t < task.duration - 1e-12:
        t = min(t + task.check_period, task.duration)
        try:
            simulator.AdvanceTo(t)
        except RuntimeError as e:  # e.g. the contact solver failed to converge
            blew_up, reason = True, f"simulator failed at t={t:.2f} s: {str(e)[:160]}"
            break
        p = np.array([plant.EvalBodyPoseInWorld(plant_context, b).translation()
                      for b in bodies])
        if not np.all(np.isfinite(p)):
            blew_up, reason = True, f"non-finite state at t={t:.2f} s"
            break
        gone = np.linalg.norm(p, axis=1) > WORLD_RADIUS
        if np.any(gone):  # it fell off the fixtures: far from any target, not a blow-up
            name = task.bodies[int(np.flatnonzero(gone)[0])].name
            wall = time.perf_counter() - t0
            return TaskRun(dict(params), math.inf, (), False,
                           f"{name} left the scene at t={t:.2f} s", t, wall)
        moved = max(moved, float(np.max(np.linalg.norm(p - starts, axis=1))))
    if meshcat is not None and record:
        save_recording(diagram, meshcat, record)
    wall = time.perf_counter() - t0
    if blew_up:
        return TaskRun(dict(params), math.inf, (), True, reason, t, wall)
    target = task.target
    if target.kind == "still":
        return TaskRun(dict(params), max(0.0, moved - target.tolerance), (moved,), False, "",
                       t, wall)
    body = bodies[[b.name for b in task.bodies].index(target.body)]
    p_W = plant.EvalBodyPoseInWorld(plant_context, body).translation()
    p_F = X_WF[target.frame].inverse().multiply(p_W) if target.frame != "world" else p_W
    beyond = np.maximum(np.array(target.low) - p_F, 0.0) + np.maximum(p_F - np.array(
        target.high), 0.0)
    return TaskRun(dict(params), float(np.linalg.norm(beyond)), tuple(float(v) for v in p_F),
                   False, "", t, wall)


# ------------------------------------------------------------------ the search


def _values(task: TuneTask, p, n: int) -> list:
    if p.categorical:
        return list(p.values)
    if p.log:
        return [float(v) for v in np.geomspace(p.low, p.high, n)]
    return [float(v) for v in np.linspace(p.low, p.high, n)]


def grid_points(task: TuneTask) -> list[dict]:
    """Every combination of ``task.grid`` points per continuous parameter (and every
    value of a categorical one)."""
    axes = [_values(task, p, task.grid) for p in task.parameters]
    names = [p.name for p in task.parameters]
    return [dict(zip(names, combo)) for combo in itertools.product(*axes)]


def random_points(task: TuneTask, samples: int, seed: int) -> list[dict]:
    """``samples`` parameter sets drawn uniformly (log-uniformly for log ranges)."""
    rng = generator(seed, Stream.TUNE_SEARCH)
    points = []
    for _ in range(samples):
        point = {}
        for p in task.parameters:
            if p.categorical:
                point[p.name] = str(rng.choice(p.values))
            elif p.log:
                point[p.name] = float(np.exp(rng.uniform(np.log(p.low), np.log(p.high))))
            else:
                point[p.name] = float(rng.uniform(p.low, p.high))
        points.append(point)
    return points


def _key(params: dict) -> str:
    return json.dumps(params, sort_keys=True)


ProgressFn = Callable[[int, int, TaskRun], None]


def search(task: TuneTask, out: Path, *, method: str = "grid", samples: int = 50,
           seed: int = 0, resume: bool = False, progress: ProgressFn | None = None
           ) -> list[TaskRun]:
    """Evaluate the search's parameter sets, writing each to ``out/evaluations.jsonl`` as
    it ends; with ``resume``, the ones already there are kept and not run again. The
    evaluations, in the search's order."""
    if method not in ("grid", "random"):
        raise ScenarioError(f"method={method!r}; expected 'grid' or 'random'")
    points = grid_points(task) if method == "grid" else random_points(task, samples, seed)
    out = Path(out)
    settings = {"task": to_dict(task), "method": method, "samples": samples, "seed": seed}
    done = _prepare(out, settings, resume)
    runs = []
    with open(out / EVALUATIONS, "a") as log:
        for i, params in enumerate(points, 1):
            run = done.get(_key(params))
            if run is None:
                run = simulate(task, params)
                log.write(json.dumps(run.as_json()) + "\n")
                log.flush()
                os.fsync(log.fileno())
            runs.append(run)
            if progress is not None:
                progress(i, len(points), run)
    return runs


def _prepare(out: Path, settings: dict, resume: bool) -> dict[str, TaskRun]:
    """Create or check the search folder; the evaluations already in it, by parameters."""
    from binpick.io import write_text

    saved_file = out / SETTINGS
    if saved_file.exists() and not resume:
        raise OutputError(f"{str(out)!r} already holds a tuning run; pass --resume to "
                          "continue it, or choose another --out")
    if not (resume and saved_file.exists()):
        out.mkdir(parents=True, exist_ok=True)
        write_text(saved_file, json.dumps(settings, indent=1))
        (out / EVALUATIONS).unlink(missing_ok=True)
        return {}
    saved = json.loads(saved_file.read_text())
    if saved != json.loads(json.dumps(settings)):
        from binpick.experiments.runner import first_difference

        raise OutputError(f"{str(out)!r} was made with other settings "
                          f"({first_difference(saved, json.loads(json.dumps(settings)))}); "
                          "resume with the same task and options, or choose another --out")
    done = {}
    path = out / EVALUATIONS
    lines = path.read_text().splitlines() if path.exists() else []
    for n, line in enumerate(lines):
        try:
            run = TaskRun.from_json(json.loads(line))
        except (ValueError, KeyError, TypeError):
            if n == len(lines) - 1:  # the line a kill cut short: it is run again
                break
            raise OutputError(f"{str(path)!r} line {n + 1} is unreadable; move the file "
                              "away to start the search again") from None
        done[_key(run.params)] = run
    path.write_text("".join(json.dumps(r.as_json()) + "\n" for r in done.values()))
    return done


def best_of(task: TuneTask, runs: list[TaskRun]) -> TaskRun:
    """The run with the smallest error; among those that meet the target, the one that
    ends nearest the middle of its region (or moves least)."""
    t = task.target

    def key(r: TaskRun) -> tuple[float, float]:
        if not r.measured or math.isinf(r.error):
            return (r.error, math.inf)
        if t.kind == "still":
            return (r.error, r.measured[0])
        centre = [0.5 * (lo + hi) if math.isfinite(lo + hi) else p
                  for lo, hi, p in zip(t.low, t.high, r.measured)]
        return (r.error, float(np.linalg.norm(np.subtract(r.measured, centre))))
    return min(runs, key=key)


def sensitivity(task: TuneTask, best: dict, points: int = 7) -> dict[str, list[TaskRun]]:
    """Per searched parameter: runs with only that parameter moved across its range."""
    return {p.name: [simulate(task, {**best, p.name: v}) for v in _values(task, p, points)]
            for p in task.parameters}


def time_step_study(task: TuneTask, best: dict, steps=TIME_STEPS) -> list[TaskRun]:
    """The best parameters at each time step of ``steps`` (s)."""
    return [simulate(task, {**best, "time_step": dt}) for dt in steps]
