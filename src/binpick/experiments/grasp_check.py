"""Model-based checks of the grasps the point-cloud samplers plan on a known object.

The samplers (binpick.grasping) see only a cloud. Here the cloud is sampled
from a known ObjectSpec posed in W (analytic normals, hidden faces dropped),
each sampler plans on it alone, and every top-K grasp is analysed against
the true model with ``model_grasp.analyze_grasp``: are the model contacts
antipodal, in force closure, and can they hold the object's weight, and at
what squeeze? This is the check of the antipodal heuristic the issue asks
for; ``random_grasps`` gives the baseline a check must beat.

The planner's X_WG is the WSG body frame (fingers close along x, approach
along y, pads at y ~ 0.1 m). The fingers are modelled as closing along the
line through the pads' centre C (p_GC = (0, centre of the pad region's y, 0));
the contacts are where that line enters the model from either side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from scipy.spatial.transform import Rotation

from binpick.contact.model_grasp import FingerModel, GraspAnalysis, analyze_grasp
from binpick.errors import ScenarioError
from binpick.experiments.stats import Rate, wilson
from binpick.grasping.scoring import plan_grasp
from binpick.grasping.synthetic import sample_shapes_cloud, shape_pose
from binpick.models.gripper import WSG_50, WsgGeometry
from binpick.models.objects import ObjectSpec, Shape
from binpick.perception.cloud import ProcessedCloud
from binpick.spec.grasp import SAMPLERS, GraspConfig

# Resting orientations tried by ``rest_pose``: each primitive axis pointing up in turn.
_FACES = ((0.0, 0.0, 0.0), (0.5 * math.pi, 0.0, 0.0), (0.0, 0.5 * math.pi, 0.0))
RANDOM_OFFSET = 0.01  # m, half-width of the cube about Cm that random grasp lines pass through


@dataclass(frozen=True)
class PosedObject:
    """A known object model at pose X_WO (4, 4) in W, and the floor height it rests on
    (m, None in free space: then no points are dropped below a floor)."""

    name: str
    spec: ObjectSpec
    X_WO: np.ndarray
    floor_z: float | None = None

    def shapes_W(self) -> list[tuple[Shape, np.ndarray]]:
        return [(s, shape_pose(s, self.X_WO)) for s in self.spec.collision]

    @property
    def p_WCm(self) -> np.ndarray:
        return self.X_WO[:3, :3] @ np.asarray(self.spec.p_OCm) + self.X_WO[:3, 3]


def lowest_z(shape: Shape, X_WS: np.ndarray) -> float:
    """m, the lowest z in W of ``shape`` posed at X_WS (its support in -z)."""
    # Row 2 of R_WS is W's z axis in S; every kind is symmetric, so the support in -z
    # equals the support in +z.
    return float(X_WS[2, 3] - shape.support(X_WS[2, :3]))


def rest_pose(spec: ObjectSpec, face: int, yaw: float, p_xy, floor_z: float) -> np.ndarray:
    """(4, 4) X_WO with the object's ``face`` (0: O's z, 1: O's y, 2: O's x up) resting on
    the plane z = floor_z m, turned by ``yaw`` rad, its origin over p_xy (m, in W)."""
    if face not in range(len(_FACES)):
        raise ScenarioError(f"face={face}; expected 0, 1 or 2")
    R = RollPitchYaw(0.0, 0.0, yaw).ToRotationMatrix() @ RollPitchYaw(*_FACES[face]) \
        .ToRotationMatrix()
    X = RigidTransform(R, [p_xy[0], p_xy[1], 0.0]).GetAsMatrix4()
    low = min(lowest_z(s, shape_pose(s, X)) for s in spec.collision)
    X[2, 3] = floor_z - low
    return X


def rest_in_bin(name: str, spec: ObjectSpec, bin_, rng: np.random.Generator,
                margin: float = 0.08) -> PosedObject:
    """The object resting on a random face, at a random yaw and place on ``bin_``'s floor
    (a BinGeometry), at least ``margin`` m from the walls."""
    half = bin_.inner_half[:2] - margin
    if np.any(half <= 0):
        raise ScenarioError(f"margin={margin} m leaves no room in bin {bin_.name}")
    p_B = np.r_[rng.uniform(-half, half), 0.0]
    p_W = bin_.X_WB.multiply(p_B)
    floor_z = float(bin_.p_WB[2])
    face = int(rng.integers(len(_FACES)))
    X = rest_pose(spec, face, float(rng.uniform(-math.pi, math.pi)) + bin_.yaw_WB, p_W[:2],
                  floor_z)
    return PosedObject(name, spec, X, floor_z)


def contact_frame(X_WG: np.ndarray, gripper: WsgGeometry = WSG_50,
                  opening: float | None = None) -> np.ndarray:
    """(K, 4, 4) X_WC: the gripper poses X_WG (K, 4, 4) moved to the pads' centre C.

    opening: m, the finger separation command (default GraspConfig's)."""
    lo, hi = gripper.region_G(GraspConfig().opening if opening is None else opening)
    X_GC = np.eye(4)
    X_GC[1, 3] = 0.5 * (lo[1] + hi[1])
    return np.asarray(X_WG, float) @ X_GC


@dataclass(frozen=True)
class CheckedGrasp:
    """One planned (or random) grasp and the model's verdict on it.

    X_WG: (4, 4) the planner's gripper pose. cost: its planner cost (nan for random).
    analysis: ``analyze_grasp`` on the closing line through the pads' centre.
    """

    object: str
    sampler: str
    rank: int
    X_WG: np.ndarray
    cost: float
    analysis: GraspAnalysis

    def squeeze(self) -> float:
        """N, the largest finger normal force that holds the weight (nan if none does)."""
        g = self.analysis.gravity
        if g is None or not g.feasible:
            return float("nan")
        return float(np.max(np.einsum("ij,ij->i", g.forces, self.analysis.n_W)))


@dataclass(frozen=True)
class GraspCheck:
    """A sampler's plan on one object's cloud: the plan status and its checked top-K."""

    object: str
    sampler: str
    plan_status: str
    cloud_points: int
    grasps: tuple[CheckedGrasp, ...]


def tilt_normals(normals: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) unit normals tilted at random: a tangent Gaussian offset of ``sigma`` rad per
    axis (so the tilt is about Rayleigh(sigma) for small sigma), a stand-in for the error
    of estimated normals."""
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ScenarioError(f"normal_noise={sigma}; expected a finite angle >= 0 (rad)")
    g = sigma * rng.normal(size=normals.shape)
    g -= np.einsum("ij,ij->i", g, normals)[:, None] * normals
    n = normals + g
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def check_planned_grasps(obj: PosedObject, config: GraspConfig, rng: np.random.Generator,
                         fingers: FingerModel, *, samplers=SAMPLERS, bins=(),
                         points: int = 1500, normal_noise: float = 0.0,
                         gripper: WsgGeometry = WSG_50) -> list[GraspCheck]:
    """Plan with each sampler alone on a cloud of ``obj`` and check its top-K on the model.

    The cloud (about ``points`` points, analytic normals, tilted by
    ``normal_noise`` rad if > 0) is sampled once and shared by the samplers;
    faces turned to the floor and points below ``obj.floor_z`` are dropped, as
    no camera sees them. bins: BinGeometry obstacles for the planner. fingers:
    friction and soft-finger torsion used by the analysis. rng: the only source
    of randomness.
    """
    if not isinstance(rng, np.random.Generator):
        raise ScenarioError(f"rng is a {type(rng).__name__}; expected numpy.random.Generator")
    unknown = [s for s in samplers if s not in SAMPLERS]
    if unknown or not samplers:
        raise ScenarioError(f"samplers={list(samplers)}; expected names from "
                            f"{', '.join(SAMPLERS)}")
    cloud = sample_shapes_cloud(obj.shapes_W(), rng, points, floor_z=obj.floor_z)
    if normal_noise and len(cloud.xyz):
        cloud = ProcessedCloud(cloud.xyz, tilt_normals(cloud.normals, normal_noise, rng),
                               cloud.curvature)
    out = []
    for sampler in samplers:  # a few planner calls; each is vectorised
        result = plan_grasp(cloud, replace(config, samplers=(sampler,)), rng, bins=bins,
                            gripper=gripper)
        X_WC = contact_frame(result.top.X_WG, gripper, config.opening)
        grasps = tuple(
            CheckedGrasp(obj.name, sampler, k, result.top.X_WG[k], float(result.top.total[k]),
                         analyze_grasp(X_WC[k], obj.spec, obj.X_WO, fingers))
            for k in range(len(X_WC)))
        out.append(GraspCheck(obj.name, sampler, result.status, len(cloud.xyz), grasps))
    return out


def random_grasps(obj: PosedObject, count: int, rng: np.random.Generator,
                  fingers: FingerModel, offset: float = RANDOM_OFFSET) -> GraspCheck:
    """The baseline: ``count`` closing lines in uniformly random directions through random
    points within ``offset`` m (a cube) of the object's centre of mass, checked the same way."""
    if count < 0:
        raise ScenarioError(f"count={count}; expected >= 0")
    R = Rotation.random(count, random_state=rng).as_matrix() if count else np.zeros((0, 3, 3))
    X_WC = np.tile(np.eye(4), (count, 1, 1))
    X_WC[:, :3, :3] = R
    X_WC[:, :3, 3] = obj.p_WCm + rng.uniform(-offset, offset, (count, 3))
    grasps = tuple(CheckedGrasp(obj.name, "random", k, X_WC[k], float("nan"),
                                analyze_grasp(X_WC[k], obj.spec, obj.X_WO, fingers))
                   for k in range(count))
    return GraspCheck(obj.name, "random", "ok", 0, grasps)


@dataclass(frozen=True)
class CheckSummary:
    """Per sampler, over every checked grasp: rates with Wilson 95% intervals.

    plans: planner calls, no_grasp: calls that found nothing. antipodal, closure:
    model contacts antipodal / in force closure. holds: the weight is held with no
    finger pushing harder than ``max_squeeze`` N. median_epsilon: Ferrari-Canny
    (0 for grasps not in closure, misses included). median_squeeze: N, over the
    grasps that can hold the weight.
    """

    sampler: str
    plans: int
    no_grasp: int
    grasps: int
    antipodal: Rate
    closure: Rate
    holds: Rate
    median_epsilon: float
    median_squeeze: float


def summarise_checks(checks, max_squeeze: float = 40.0) -> list[CheckSummary]:
    """One CheckSummary per sampler, in order of first appearance."""
    names = list(dict.fromkeys(c.sampler for c in checks))
    out = []
    for name in names:
        cs = [c for c in checks if c.sampler == name]
        gs = [g for c in cs for g in c.grasps]
        n = len(gs)
        squeeze = np.array([g.squeeze() for g in gs])
        held = np.isfinite(squeeze) & (squeeze <= max_squeeze)
        eps = [g.analysis.epsilon for g in gs]
        out.append(CheckSummary(
            name, len(cs), sum(c.plan_status != "ok" for c in cs), n,
            wilson(sum(g.analysis.antipodal for g in gs), n),
            wilson(sum(g.analysis.force_closure for g in gs), n),
            wilson(int(held.sum()), n),
            float(np.median(eps)) if n else float("nan"),
            float(np.nanmedian(squeeze)) if np.isfinite(squeeze).any() else float("nan")))
    return out


def nearest_pair(p_WC: np.ndarray, pairs_W: np.ndarray):
    """How far each grasp's contact pair is from the nearest reference (e.g. analytic) pair.

    p_WC: (K, 2, 3) finger contacts, m, in W. pairs_W: (P, 2, 3) reference pairs.
    Returns (K,) mean contact distance (m, the better of the two orderings), (K,)
    angle (rad) between the two lines (direction-free), and (K,) index of the pair.
    """
    p_WC, pairs_W = np.asarray(p_WC, float), np.asarray(pairs_W, float)
    if p_WC.ndim != 3 or p_WC.shape[1:] != (2, 3) or pairs_W.ndim != 3 \
            or pairs_W.shape[1:] != (2, 3) or len(pairs_W) == 0:
        raise ScenarioError(f"p_WC {p_WC.shape}, pairs_W {pairs_W.shape}; expected (K, 2, 3) "
                            "and (P, 2, 3) with P >= 1")
    a, b = p_WC[:, None, 0], p_WC[:, None, 1]  # (K, 1, 3)
    c, d = pairs_W[None, :, 0], pairs_W[None, :, 1]  # (1, P, 3)
    direct = np.linalg.norm(a - c, axis=-1) + np.linalg.norm(b - d, axis=-1)
    swapped = np.linalg.norm(a - d, axis=-1) + np.linalg.norm(b - c, axis=-1)
    dist = 0.5 * np.minimum(direct, swapped)  # (K, P)
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(p_WC))
    u = (b - a)[:, 0]
    v = (d - c)[0][best]
    cos = np.abs(np.einsum("ki,ki->k", u, v)) / np.maximum(
        np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-12)
    return dist[rows, best], np.arccos(np.clip(cos, 0.0, 1.0)), best
