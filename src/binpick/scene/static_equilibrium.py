"""Static equilibrium with Drake's StaticEquilibriumProblem, and how it compares with physics.

``solve_static_equilibrium`` wraps
``pydrake.multibody.optimization.StaticEquilibriumProblem`` for any
MultibodyPlant diagram whose collision pairs Drake's AutoDiffXd signed
distance supports (spheres against spheres, boxes and half spaces). It
converts the diagram to AutoDiffXd, relaxes complementarity to
``0 <= phi(q) * f_n <= tol``, keeps every free body's quaternion unit, and
minimises ``||q - q0||^2`` so the answer stays near a random initial sample
q0. Friction comes from the geometries' proximity properties.

Sphere piles (``sphere_pile``): the same spheres and bin as
``binpick.scene.drop.generate`` (or a ground plane), so the two ways of
making clutter can be compared on identical input (benchmarks/bench_contact.py).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import HalfSpace
from pydrake.math import RigidTransform
from pydrake.multibody.optimization import StaticEquilibriumProblem
from pydrake.multibody.tree import QuaternionFloatingJoint
from pydrake.solvers import IpoptSolver, SnoptSolver
from pydrake.systems.analysis import Simulator

from binpick.contact.equilibrium import (
    WORLD,
    Bodies,
    Contacts,
    EquilibriumResult,
    solve_equilibrium,
)
from binpick.contact.results import SolveStatus, status_of
from binpick.errors import ScenarioError
from binpick.loader import load_scenario
from binpick.models.register import free_joint, proximity_properties
from binpick.scene.drop import draw_scene_objects
from binpick.station.builder import StationBuilder

log = logging.getLogger(__name__)

SOLVERS = ("snopt", "ipopt")
# N per metre of drawn contact-force arrow in the sphere piles' viewer.
CONTACT_ARROWS = 10.0


@dataclass(frozen=True)
class EquilibriumTolerances:
    """complementarity: N m, the bound on phi * f_n. quaternion_weight: cost weight on
    quaternion entries relative to 1/m^2 on positions."""

    complementarity: float = 1e-6
    quaternion_weight: float = 1e-3


@dataclass(frozen=True)
class ContactWrenchW:
    """One solved contact: body indices (plant BodyIndex ints), point p_WC (3,) m and the
    spatial force [tau, f] (6,) on body B at the contact point, in W."""

    body_a: int
    body_b: int
    p_WC: np.ndarray
    F_Cb_W: np.ndarray


@dataclass(frozen=True)
class DrakeEquilibriumResult:
    """status, q (nq,) (the solver's last iterate, even on failure), contact wrenches with
    |f| above 1e-9 N, solver name, solve_time (s wall, solve only) and setup_time (s)."""

    status: SolveStatus
    q: np.ndarray
    wrenches: tuple[ContactWrenchW, ...]
    solver: str
    solve_time: float
    setup_time: float
    message: str = ""

    @property
    def success(self) -> bool:
        return self.status is SolveStatus.FEASIBLE


def solve_static_equilibrium(diagram, plant, q0: np.ndarray, *, ignored_pairs=(),
                             solver: str = "snopt",
                             tol: EquilibriumTolerances | None = None) -> DrakeEquilibriumResult:
    """A static equilibrium q near ``q0`` of ``plant`` (in the double ``diagram``)."""
    tol = tol or EquilibriumTolerances()
    if solver not in SOLVERS:
        raise ScenarioError(f"solver={solver!r}; expected one of {', '.join(SOLVERS)}")
    q0 = np.asarray(q0, float)
    if q0.shape != (plant.num_positions(),) or not np.all(np.isfinite(q0)):
        raise ScenarioError(f"q0 has shape {q0.shape}; expected ({plant.num_positions()},) "
                            "finite")
    t0 = time.perf_counter()
    diagram_ad = diagram.ToAutoDiffXd()
    plant_ad = diagram_ad.GetSubsystemByName(plant.get_name())
    context_ad = diagram_ad.CreateDefaultContext()
    plant_context_ad = plant_ad.GetMyMutableContextFromRoot(context_ad)
    problem = StaticEquilibriumProblem(plant_ad, plant_context_ad, set(ignored_pairs))
    problem.UpdateComplementarityTolerance(tol.complementarity)
    prog = problem.get_mutable_prog()
    q = problem.q_vars()
    weights = np.ones(len(q))
    free_joints = [plant.get_joint(j) for j in plant.GetJointIndices()
                   if plant.get_joint(j).type_name() == QuaternionFloatingJoint.kTypeName]
    for joint in free_joints:
        start = joint.position_start()
        quat = q[start:start + 4]
        with np.errstate(invalid="ignore"):  # numpy probes symbolic object arrays for nan
            prog.AddConstraint(quat.dot(quat) == 1.0)
        weights[start:start + 4] = tol.quaternion_weight
    prog.AddQuadraticErrorCost(np.diag(weights), q0, q)
    prog.SetInitialGuess(q, q0)
    setup = time.perf_counter() - t0
    impl = SnoptSolver() if solver == "snopt" else IpoptSolver()
    t1 = time.perf_counter()
    if not impl.available():
        return DrakeEquilibriumResult(SolveStatus.FAILED, q0, (), solver, 0.0, setup,
                                      f"{solver} is not available in this Drake build")
    result = impl.Solve(prog)
    solve_time = time.perf_counter() - t1
    status = status_of(result)
    q_sol = result.GetSolution(q)
    wrenches = []
    for w in problem.GetContactWrenchSolution(result):
        F = np.array(w.F_Cb_W.get_coeffs(), float)
        if np.linalg.norm(F[3:]) > 1e-9:
            wrenches.append(ContactWrenchW(int(w.bodyA_index), int(w.bodyB_index),
                                           np.array(w.p_WCb_W, float).reshape(3), F))
    log.info("static equilibrium: %s by %s in %.3f s", status.value,
             impl.solver_id().name(), solve_time)
    return DrakeEquilibriumResult(status, q_sol, tuple(wrenches), impl.solver_id().name(),
                                  solve_time, setup, str(result.get_solution_result()))


# ------------------------------------------------------------------ sphere piles


@dataclass
class SpherePile:
    """A built sphere pile: the double diagram, plant, free bodies, radii (m), masses (kg),
    the ignored geometry pairs and the region (lo, hi) (3,) m in W that initial samples fill."""

    diagram: object
    plant: object
    scene_graph: object
    bodies: list
    radii: np.ndarray
    masses: np.ndarray
    ignored_pairs: tuple
    region: tuple[np.ndarray, np.ndarray]
    scenario: object
    objects: list


def sphere_scenario(count: int, mu: float, seed: int = 0, extra: dict | None = None):
    """A Scenario of ``count`` library spheres with friction ``mu`` (static = dynamic)."""
    if count <= 0:
        raise ScenarioError(f"spheres={count}; expected a positive number of spheres")
    if not (math.isfinite(mu) and mu >= 0):
        raise ScenarioError(f"mu={mu}; expected a friction coefficient >= 0")
    data = {"seed": seed, "scene": {"objects": {"count": count, "set": "sphere"}},
            "physics": {"static_friction": mu, "dynamic_friction": mu}}
    for key, value in (extra or {}).items():
        data.setdefault(key, {}).update(value)
    return load_scenario(data)


def sphere_pile(scenario, *, container: str = "bin", meshcat=None) -> SpherePile:
    """The scenario's spheres in its receiving bin ("bin", as drop-and-settle uses) or on
    a ground half space at z = 0 ("ground"). Spheres ignore the other bin's geometry."""
    objects = draw_scene_objects(scenario)
    if any(o.collision[0].kind != "sphere" or len(o.collision) != 1 for o in objects):
        raise ScenarioError("sphere_pile needs scene.objects.set='sphere'; got "
                            f"{sorted({o.name for o in objects})}")
    radii = np.array([o.collision[0].size[0] for o in objects])
    masses = np.array([o.mass for o in objects])
    if container == "bin":
        sb = StationBuilder(scenario)
        bodies = sb.add_objects(objects)
        target = sb.receiving_bin
        other = sb.bins[1 - scenario.scene.bin_index]
        region = target.inner_box_W()
    elif container == "ground":
        sb = StationBuilder(scenario, bins=False, ground=False)
        sb.plant.RegisterCollisionGeometry(sb.plant.world_body(), RigidTransform(), HalfSpace(),
                                           "ground", proximity_properties(scenario.physics, False))
        bodies = sb.add_objects(objects, names=[f"sphere{i:02d}" for i in range(len(objects))])
        side = 2.0 * float(radii.sum())
        region = (np.array([-side / 2, -side / 2, 0.0]), np.array([side / 2, side / 2, side]))
        other = None
    else:
        raise ScenarioError(f"container={container!r}; expected 'bin' or 'ground'")
    sb.finalize()
    if meshcat is not None:
        sb.add_meshcat(meshcat, contact_arrows=CONTACT_ARROWS)
    station = sb.build()
    plant, scene_graph, diagram = station.plant, station.scene_graph, station.diagram
    ignored = []
    if other is not None:
        walls = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"{other.name}_body"))
        for body in bodies:
            ignored += [(g, w) for g in plant.GetCollisionGeometriesForBody(body) for w in walls]
    return SpherePile(diagram, plant, scene_graph, bodies, radii, masses, tuple(ignored),
                      (np.asarray(region[0]), np.asarray(region[1])), scenario, objects)


def random_initial_q(pile: SpherePile, rng: np.random.Generator,
                     layer_height: float | None = None) -> np.ndarray:
    """q0: identity orientations, centres uniform in the region above its floor (may overlap).

    layer_height: m, the band of centre heights above r (default one mean diameter).
    """
    lo, hi = pile.region
    r = pile.radii[:, None]
    band = 2.0 * float(pile.radii.mean()) if layer_height is None else layer_height
    p = rng.uniform(lo + r, np.maximum(hi - r, lo + r))
    p[:, 2] = lo[2] + pile.radii + rng.uniform(0.0, band, len(pile.radii))
    return poses_to_q(pile, p)


def poses_to_q(pile: SpherePile, p_WO: np.ndarray, quat_WO: np.ndarray | None = None):
    """(nq,) plant positions with sphere centres p_WO (N, 3) and quaternions (N, 4) wxyz."""
    q = np.zeros(pile.plant.num_positions())
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(pile.bodies), 1)) if quat_WO is None else quat_WO
    for body, p, w in zip(pile.bodies, p_WO, quat):
        start = free_joint(pile.plant, body).position_start()
        q[start:start + 4], q[start + 4:start + 7] = w, p
    return q


def centres(pile: SpherePile, q: np.ndarray) -> np.ndarray:
    """(N, 3) m, sphere centres in W for plant positions q."""
    idx = np.array([free_joint(pile.plant, b).position_start() for b in pile.bodies])
    return np.asarray(q)[idx[:, None] + np.arange(4, 7)]


def solve_pile(pile: SpherePile, q0: np.ndarray, **kwargs) -> DrakeEquilibriumResult:
    """StaticEquilibriumProblem on the pile, near q0."""
    return solve_static_equilibrium(pile.diagram, pile.plant, q0,
                                    ignored_pairs=pile.ignored_pairs, **kwargs)


def max_penetration(pile: SpherePile, q: np.ndarray) -> float:
    """m, the deepest point-pair penetration at q (SceneGraph query, double plant)."""
    context = pile.diagram.CreateDefaultContext()
    pile.plant.SetPositions(pile.plant.GetMyMutableContextFromRoot(context), q)
    query = pile.scene_graph.get_query_output_port().Eval(
        pile.scene_graph.GetMyContextFromRoot(context))
    return max((p.depth for p in query.ComputePointPairPenetration()), default=0.0)


@dataclass(frozen=True)
class Drift:
    """How far the spheres' centres moved (m) after ``duration`` s of physics from rest."""

    max_displacement: float
    displacement: np.ndarray
    blew_up: bool
    wall_time: float


def simulate_drift(pile: SpherePile, q: np.ndarray, duration: float = 1.0) -> Drift:
    """Release the pile at q with zero velocity and measure how far each sphere moves."""
    t0 = time.perf_counter()
    simulator = Simulator(pile.diagram)
    context = simulator.get_mutable_context()
    plant_context = pile.plant.GetMyMutableContextFromRoot(context)
    pile.plant.SetPositions(plant_context, q)
    start = centres(pile, q)
    try:
        simulator.AdvanceTo(duration)
    except RuntimeError as e:
        log.warning("drift simulation failed: %s", str(e)[:200])
        return Drift(math.inf, np.full(len(pile.bodies), np.inf), True, time.perf_counter() - t0)
    end = centres(pile, pile.plant.GetPositions(plant_context))
    d = np.linalg.norm(end - start, axis=1)
    blew = not np.all(np.isfinite(d))
    return Drift(float(np.max(d)) if not blew else math.inf, d, blew, time.perf_counter() - t0)


def verify_equilibrium(pile: SpherePile, q: np.ndarray, gap_tol: float = 1e-3):
    """Independent check of a configuration: take every geometry pair within ``gap_tol`` (m)
    as a point contact (SceneGraph witness points and normal), friction from the scenario,
    and ask ``equilibrium.solve_equilibrium`` (exact cones) for forces that hold every sphere.

    Returns (EquilibriumResult, Contacts or None when no pair is that close).
    """
    context = pile.diagram.CreateDefaultContext()
    pile.plant.SetPositions(pile.plant.GetMyMutableContextFromRoot(context), q)
    query = pile.scene_graph.get_query_output_port().Eval(
        pile.scene_graph.GetMyContextFromRoot(context))
    inspector = query.inspector()
    ours = {int(b.index()): i for i, b in enumerate(pile.bodies)}

    def index_of(geometry_id) -> int:
        body = pile.plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
        return ours.get(int(body.index()), WORLD)

    a, b, p, n = [], [], [], []
    for pair in query.ComputeSignedDistancePairwiseClosestPoints(gap_tol):
        ia, ib = index_of(pair.id_A), index_of(pair.id_B)
        if ia == ib:
            continue
        X_WA = query.GetPoseInWorld(pair.id_A)
        X_WB = query.GetPoseInWorld(pair.id_B)
        p_WCa, p_WCb = X_WA.multiply(pair.p_ACa), X_WB.multiply(pair.p_BCb)
        a.append(ia)
        b.append(ib)
        p.append(0.5 * (p_WCa + p_WCb))
        n.append(-np.asarray(pair.nhat_BA_W))  # from A into B
    bodies = Bodies(pile.masses, centres(pile, q))
    if not a:
        return EquilibriumResult(SolveStatus.INFEASIBLE, np.zeros((0, 3)), np.zeros(0), "none",
                                 0.0, float("nan"), "no contacts within gap_tol"), None
    contacts = Contacts(a, b, np.array(p), np.array(n), pile.scenario.physics.static_friction)
    return solve_equilibrium(bodies, contacts), contacts
