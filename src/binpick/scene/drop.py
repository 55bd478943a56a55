"""Drop-and-settle clutter generation, in 3D and in the planar (x, z, theta) case.

``generate(scenario)`` draws objects, places them above the receiving bin,
simulates with MultibodyPlant until every object rests (or a timeout), and
returns a SceneState with a quality report. A blow-up is a reported status.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.analysis import Simulator

from binpick.errors import ScenarioError
from binpick.loader import replace_path
from binpick.models.bins import BinGeometry, capacity_check, station_bins
from binpick.models.objects import ObjectSpec, check_names, draw_objects
from binpick.scene.placement import (
    drop_poses_W,
    random_rotations,
    redrop_positions_B,
    staggered_positions_B,
)
from binpick.scene.sleep import Sleepers
from binpick.scene.state import QualityReport, SceneState, SceneTimings
from binpick.seeds import Stream
from binpick.spec import ObjectSelection, Scenario
from binpick.station.builder import Station, StationBuilder
from binpick.station.meshcat import save_recording, start_recording

log = logging.getLogger(__name__)

# A body farther than this from the origin (m) has left the world.
WORLD_RADIUS = 5.0
# Lever arm (m) that turns angular speed into a comparable surface speed.
ROTATION_LEVER = 0.05

# N per metre of drawn contact-force arrow: a 0.4 kg box's weight draws as 8 cm.
CONTACT_ARROW_SCALE = 50.0
# The presettle (scene.settle.presettle), as overrides of the scenario: point contact,
# whose step costs about a quarter of a hydroelastic one, with SAP's dissipation time
# raised to 0.2 s so the pile stops bouncing, run until every object is under 0.05 m/s:
# near enough to rest that the scenario's own physics finishes in a few tenths of a second.
PRESETTLE = {"physics.contact_model": "point", "physics.relaxation_time": 0.2,
             "scene.settle.speed_threshold": 0.05}

ProgressFn = Callable[[float, float], None]


def build_scene_station(scenario: Scenario, objects: list[ObjectSpec], *,
                        meshcat=None) -> Station:
    """The station of a drop: both bins, the ground and ``objects`` (free or planar),
    drawn in ``meshcat`` with contact forces when given."""
    sb = StationBuilder(scenario)
    sb.add_objects(objects)
    sb.finalize()
    if meshcat is not None:
        sb.add_meshcat(meshcat, contact_arrows=CONTACT_ARROW_SCALE, look_into=sb.receiving_bin)
    return sb.build()


def draw_scene_objects(scenario: Scenario, selection: ObjectSelection | None = None,
                       stream: Stream = Stream.OBJECTS,
                       path: str = "scene.objects") -> list[ObjectSpec]:
    """The scenario's objects (or ``selection``'s, named ``path`` in errors), drawn from
    its seed's ``stream``, with the scene's sizes and the physics' mass overrides."""
    spec, physics = scenario.scene, scenario.physics
    check_names(physics.masses, "physics.masses")

    def mass_of(o: ObjectSpec) -> float:
        return physics.masses.get(o.name, o.mass) * physics.mass_scale

    return draw_objects(selection or spec.objects, scenario.rng(stream), spec.primitives,
                        mass_of, spec.families, path)


def generate(scenario: Scenario, *, meshcat=None, record: str | None = None,
             progress: ProgressFn | None = None,
             objects: list[ObjectSpec] | None = None) -> SceneState:
    """Drop the scenario's objects into its bin and simulate them to rest.

    meshcat: show the fall live; with ``record`` (a path), also write an HTML replay.
    progress(t, timeout) is called as simulated time advances (seconds).
    ``objects`` overrides the drawn objects (used by tests and benchmarks).
    """
    t0 = time.perf_counter()
    scenario.validate()
    spec = scenario.scene
    objects = draw_scene_objects(scenario) if objects is None else list(objects)
    target = station_bins(spec.bin)[spec.bin_index]
    capacity_check(target, sum(o.volume for o in objects), len(objects))

    scene = build_scene_station(scenario, objects, meshcat=meshcat)
    simulator = Simulator(scene.diagram)
    context = simulator.get_mutable_context()
    plant_context = scene.plant.GetMyMutableContextFromRoot(context)
    pre_sim = 0.0
    if spec.settle.presettle:  # Meshcat then shows the pile from its presettled state on
        x, pre = _presettle(scenario, objects, target, progress)
        pre_sim = pre.sim_time
        scene.plant.SetPositionsAndVelocities(plant_context, x)
    else:
        _set_start_poses(scene, plant_context, objects, target, scenario)
    simulator.Initialize()
    if meshcat is not None:
        start_recording(scene.diagram)
    build_wall = time.perf_counter() - t0

    t1 = time.perf_counter()
    settle = _simulate_to_rest(simulator, scene, plant_context, scenario, progress, objects)
    redropped: set[int] = set()
    rounds = 0
    rng = scenario.rng(Stream.REDROP)
    while not settle.blew_up and rounds < spec.settle.redrops:
        outside = _outside(scene, plant_context, target)
        squashed = np.setdiff1d(_squashed(scene, context, spec.max_penetration), outside)
        if not len(outside) and not len(squashed):
            break
        rounds += 1
        which = np.union1d(outside, squashed)
        redropped |= {int(i) for i in which}
        why = [f"{objects[i].name} (outside the bin)" for i in outside] + [
            f"{objects[i].name} (pressed in over {1e3 * spec.max_penetration:g} mm)"
            for i in squashed]
        log.info("scene seed=%d: re-dropping %s, round %d", scenario.seed, ", ".join(why),
                 rounds)
        _redrop(scene, plant_context, objects, which, target, scenario, rng)
        settle = _simulate_to_rest(simulator, scene, plant_context, scenario, progress, objects)
    simulate_wall = time.perf_counter() - t1
    if meshcat is not None and record:
        save_recording(scene.diagram, meshcat, record)

    X_WO = _body_poses(scene.plant, plant_context, scene.bodies)
    quality = dataclasses.replace(
        _quality(scene, context, target, X_WO, settle, spec.max_penetration),
        redropped=tuple(sorted(redropped)), redrop_rounds=rounds)
    q_planar = (np.array([j.get_translation(plant_context).tolist()
                          + [j.get_rotation(plant_context)] for j in scene.planar_joints])
                if spec.planar else None)
    log.info("scene seed=%d: %d objects, %s in %.2f s wall (%.2f s simulated)", scenario.seed,
             len(objects), quality.status, simulate_wall, settle.sim_time)
    return SceneState(
        scenario=scenario, objects=objects, X_WO=X_WO, quality=quality, q_planar=q_planar,
        timings=SceneTimings(build_wall, simulate_wall,
                             pre_sim + simulator.get_context().get_time()),
    )


def _presettle(scenario: Scenario, objects: list[ObjectSpec], target: BinGeometry,
               progress: ProgressFn | None) -> tuple[np.ndarray, _Settle]:
    """(positions and velocities, how it ended) of ``objects`` dropped from their start
    poses and brought near rest under the presettle's cheap contact (PRESETTLE).

    Whatever state it ends in, blow-ups included, the scenario's own physics takes it
    from there: that settle, with its re-drops, is the one the quality report judges.
    """
    rough = scenario
    for path, value in PRESETTLE.items():
        rough = replace_path(rough, path, value)
    scene = build_scene_station(rough, objects)
    simulator = Simulator(scene.diagram)
    plant_context = scene.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    _set_start_poses(scene, plant_context, objects, target, scenario)
    start = scene.plant.GetPositionsAndVelocities(plant_context)
    simulator.Initialize()
    settle = _simulate_to_rest(simulator, scene, plant_context, rough, progress, objects)
    if settle.blew_up:  # a solver failure or a non-finite state (_simulate_to_rest)
        log.info("scene seed=%d: the presettle failed (%s); settling from the drop poses",
                 scenario.seed, settle.reason)
        return start, settle
    return scene.plant.GetPositionsAndVelocities(plant_context), settle


def settle_state(state: SceneState, scenario: Scenario | None = None) -> SceneState:
    """``state``'s objects simulated from their poses, at rest, until they rest again.

    A pile a trial has just disturbed is not a pile a camera would see: an object that
    leant on the one lifted away still stands in the trial's last frame, and falls only
    once the next trial begins. Settling first makes every perception see a physical
    pile. Objects are not re-dropped: one that falls out is in ``quality.lost``.
    """
    t0 = time.perf_counter()
    scenario = scenario or state.scenario
    spec = scenario.scene
    if spec.planar:
        raise ScenarioError("scene.planar=True: settle_state handles 3D scenes only")
    target = station_bins(spec.bin)[spec.bin_index]
    scene = build_scene_station(scenario, state.objects)
    simulator = Simulator(scene.diagram)
    context = simulator.get_mutable_context()
    plant_context = scene.plant.GetMyMutableContextFromRoot(context)
    for body, X_WO in zip(scene.bodies, np.asarray(state.X_WO, float)):
        scene.plant.SetFreeBodyPose(plant_context, body, RigidTransform(X_WO))
    simulator.Initialize()
    build_wall = time.perf_counter() - t0
    t1 = time.perf_counter()
    settle = _simulate_to_rest(simulator, scene, plant_context, scenario, None,
                              state.objects)
    X_WO = _body_poses(scene.plant, plant_context, scene.bodies)
    quality = _quality(scene, context, target, X_WO, settle, spec.max_penetration)
    return dataclasses.replace(
        state, X_WO=X_WO, quality=quality, q_planar=None,
        timings=SceneTimings(build_wall, time.perf_counter() - t1, settle.sim_time))


def _body_poses(plant, plant_context, bodies) -> np.ndarray:
    """(N, 4, 4) X_WO of ``bodies`` ((0, 4, 4) for none)."""
    return np.array([plant.EvalBodyPoseInWorld(plant_context, b).GetAsMatrix4()
                     for b in bodies]).reshape(-1, 4, 4)


def _set_start_poses(scene: Station, plant_context, objects, target: BinGeometry,
                     scenario: Scenario) -> None:
    rng = scenario.rng(Stream.DROP_POSES)
    radii = np.array([o.bounding_radius for o in objects])
    gap = scenario.scene.drop_gap
    if scenario.scene.planar:
        # Planar frame F: x along B's x, y along B's z; theta about F's z.
        p_B = staggered_positions_B(radii, target, rng, gap, planar=True)
        thetas = rng.uniform(-math.pi, math.pi, len(objects))
        for joint, p, theta in zip(scene.planar_joints, p_B, thetas):
            joint.set_pose(plant_context, np.array([p[0], p[2]]), float(theta))
        return
    for body, X_WO in zip(scene.bodies, drop_poses_W(radii, target, rng, gap)):
        scene.plant.SetFreeBodyPose(plant_context, body, X_WO)


@dataclass
class _Settle:
    at_rest: bool
    sim_time: float
    max_speed: float
    blew_up: bool = False
    reason: str = ""


def _simulate_to_rest(simulator: Simulator, scene: Station, plant_context,
                      scenario: Scenario, progress: ProgressFn | None,
                      objects: list[ObjectSpec]) -> _Settle:
    """Simulate from the context's time until every object rests, for at most the
    settle timeout. With ``scene.settle.sleep``, resting objects sleep until all do;
    then all wake, and only a rest of the whole pile awake counts. However it ends, it
    leaves every object awake."""
    settle = scenario.scene.settle
    t0 = simulator.get_context().get_time()
    if not scene.bodies:  # an emptied pile (its last object pushed out) rests already
        return _Settle(True, t0, 0.0)
    sleepers = (Sleepers(scene, simulator.get_mutable_context(),
                         np.array([o.bounding_radius for o in objects]))
                if settle.sleep else None)
    try:
        return _run_to_rest(simulator, scene, plant_context, settle, progress, sleepers)
    finally:
        if sleepers is not None:
            sleepers.wake_all()


def _run_to_rest(simulator: Simulator, scene: Station, plant_context, settle,
                 progress: ProgressFn | None, sleepers: Sleepers | None) -> _Settle:
    plant = scene.plant
    t0 = simulator.get_context().get_time()
    t, rest_since, speed = t0, None, math.inf
    while t < t0 + settle.timeout - 1e-12:
        t = min(t + settle.check_period, t0 + settle.timeout)
        try:
            simulator.AdvanceTo(t)
        except RuntimeError as e:  # e.g. the contact solver failed to converge
            return _Settle(False, t, math.inf, True, f"simulator failed: {str(e)[:200]}")
        if progress is not None:
            progress(t - t0, settle.timeout)
        state = plant.GetPositionsAndVelocities(plant_context)
        if not np.all(np.isfinite(state)):
            return _Settle(False, t, math.inf, True, "non-finite state")
        p_WO = _body_poses(plant, plant_context, scene.bodies)[:, :3, 3]
        if np.any(np.linalg.norm(p_WO, axis=1) > WORLD_RADIUS):
            # Flung out of the cell (a contact artefact of thin compliant parts): not a
            # broken simulation. It is outside the bin, so the caller drops it again.
            return _Settle(False, t, math.inf, False, "an object was flung out of the cell")
        V = np.array([plant.EvalBodySpatialVelocityInWorld(plant_context, b).get_coeffs()
                      for b in scene.bodies])
        speeds = np.maximum(np.linalg.norm(V[:, 3:], axis=1),
                            ROTATION_LEVER * np.linalg.norm(V[:, :3], axis=1))
        speed = float(speeds.max())
        if sleepers is not None:
            sleepers.update(p_WO, speeds, settle.speed_threshold, settle.hold_time,
                            settle.check_period)
            if sleepers.all_asleep:  # the rest that counts starts with all awake
                sleepers.wake_all()
                sleepers = None
            continue
        if speed < settle.speed_threshold:
            rest_since = t if rest_since is None else rest_since
            if t - rest_since >= settle.hold_time - 1e-12:
                return _Settle(True, t, speed)
        else:
            rest_since = None
    return _Settle(False, t, speed)


def _inside(target: BinGeometry, p_WO: np.ndarray) -> np.ndarray:
    """(N,) bool: each object's origin is within the bin's inner walls, above its floor."""
    return target.contains_xy(p_WO) & (target.to_bin_frame(p_WO)[:, 2] > 0.0)


def _outside(scene: Station, plant_context, target: BinGeometry) -> np.ndarray:
    p_WO = _body_poses(scene.plant, plant_context, scene.bodies)[:, :3, 3]
    return np.flatnonzero(~_inside(target, p_WO))


def _redrop(scene: Station, plant_context, objects: list[ObjectSpec], which: np.ndarray,
            target: BinGeometry, scenario: Scenario, rng: np.random.Generator) -> None:
    """Start objects ``which`` again, at rest, above the freest part of ``target``."""
    radii = np.array([o.bounding_radius for o in objects])
    stay = np.setdiff1d(np.arange(len(objects)), which)
    drop_over_free_space(scene.plant, plant_context, scene.bodies, radii, which, stay, target,
                         rng, scenario.scene.drop_gap,
                         scene.planar_joints if scenario.scene.planar else None)


def drop_over_free_space(plant, plant_context, bodies, radii: np.ndarray, which: np.ndarray,
                         occupied: np.ndarray, target: BinGeometry, rng: np.random.Generator,
                         gap: float, planar_joints=None) -> None:
    """Start ``bodies[which]`` at rest, with random orientations, over the freest part of
    ``target`` and above ``bodies[occupied]`` (index arrays; radii (N,) m, each body's
    bounding radius). planar_joints: each body's PlanarJoint in a planar scene."""
    p_WO = _body_poses(plant, plant_context, bodies)[:, :3, 3]
    p_B = redrop_positions_B(radii[which], target.to_bin_frame(p_WO[occupied]),
                             radii[occupied], target, rng, gap, planar_joints is not None)
    if planar_joints is not None:
        for i, p, theta in zip(which, p_B, rng.uniform(-math.pi, math.pi, len(which))):
            joint = planar_joints[i]
            joint.set_pose(plant_context, np.array([p[0], p[2]]), float(theta))
            joint.set_translational_velocity(plant_context, np.zeros(2))
            joint.set_angular_velocity(plant_context, 0.0)
        return
    for i, p, R in zip(which, p_B, random_rotations(len(which), rng)):
        body = bodies[i]
        plant.SetFreeBodyPose(plant_context, body, target.X_WB.multiply(RigidTransform(R, p)))
        plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity.Zero())


def _quality(scene: Station, context, target: BinGeometry, X_WO: np.ndarray,
             settle: _Settle, max_penetration: float) -> QualityReport:
    p_WO = X_WO[:, :3, 3]
    if settle.blew_up:
        return QualityReport(False, False, math.inf, tuple(range(len(p_WO))), True,
                             settle.max_speed, settle.reason, max_penetration)
    inside = _inside(target, p_WO)
    depth = max_penetration_depth(scene, context)
    return QualityReport(
        at_rest=settle.at_rest, inside_bin=bool(inside.all()), max_penetration=depth,
        lost=tuple(int(i) for i in np.flatnonzero(~inside)), blew_up=False,
        max_speed=settle.max_speed, max_penetration_allowed=max_penetration,
    )


def _squashed(scene: Station, context, max_penetration: float) -> np.ndarray:
    """Indices of the objects pressed into something deeper than ``max_penetration`` (m).

    Of each such pair the lower object is taken: it carries the weight that presses
    them together, and dropped again it lands on top of the pile, where nothing does.
    An object pressed into the bin or the ground is taken itself.
    """
    query, pairs = _penetrations(scene, context)
    deep = [p for p in pairs if p.depth > max_penetration]
    if not deep:
        return np.zeros(0, np.int64)
    inspector = query.inspector()
    plant = scene.plant
    object_of = {body.index(): i for i, body in enumerate(scene.bodies)}
    z_W = _body_poses(plant, plant.GetMyContextFromRoot(context), scene.bodies)[:, 2, 3]

    def index(geometry_id) -> int | None:
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
        return object_of.get(body.index())

    taken: set[int] = set()
    for pair in deep:
        ends = [i for i in (index(pair.id_A), index(pair.id_B)) if i is not None]
        taken.update(sorted(ends, key=lambda i: z_W[i])[:1])
    return np.array(sorted(taken), np.int64)


def _penetrations(scene: Station, context):
    """SceneGraph's query object and its point-pair penetrations, every geometry pair."""
    sg_context = scene.scene_graph.GetMyContextFromRoot(context)
    query = scene.scene_graph.get_query_output_port().Eval(sg_context)
    return query, query.ComputePointPairPenetration()


def max_penetration_depth(scene: Station, context) -> float:
    """m, the deepest penetration among all geometry pairs, from SceneGraph."""
    return max((p.depth for p in _penetrations(scene, context)[1]), default=0.0)
