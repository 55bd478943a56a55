"""Static equilibrium of rigid bodies with given contacts, gravity and friction.

Bodies are indexed 0..B-1; the world (ground, fixtures) is index -1.
A contact between bodies a and b sits at p_WC with unit normal n_W
pointing from a into b: it pushes b with +f and a with -f. Equilibrium
means every body's contact wrenches cancel its weight (about its centre
of mass) with every force in its friction cone. ``solve_equilibrium``
answers with the forces (least total normal force) or a status;
``least_friction`` finds, by bisection, the smallest common mu that holds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from binpick.contact.cones import TOL, _per_contact, check_points_and_normals
from binpick.contact.forces import CONES, ForceSolution, balance_matrix, solve_contact_forces
from binpick.contact.results import SolveStatus
from binpick.contact.spatial import STANDARD_GRAVITY
from binpick.errors import ScenarioError

WORLD = -1


@dataclass(frozen=True)
class Bodies:
    """Masses (B,) kg and centres of mass p_WCm (B, 3) m, in W."""

    mass: np.ndarray
    p_WCm: np.ndarray

    def __post_init__(self):
        m = np.atleast_1d(np.asarray(self.mass, float))
        p = np.atleast_2d(np.asarray(self.p_WCm, float))
        if m.ndim != 1 or len(m) == 0:
            raise ScenarioError(f"mass has shape {m.shape}; expected (B,) with B >= 1")
        if p.shape != (len(m), 3):
            raise ScenarioError(f"p_WCm has shape {p.shape}; expected ({len(m)}, 3)")
        if not (np.all(np.isfinite(m)) and np.all(m > 0)):
            raise ScenarioError(f"mass={m.tolist()}; expected finite masses > 0 (kg)")
        if not np.all(np.isfinite(p)):
            raise ScenarioError("p_WCm has non-finite entries")
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "p_WCm", p)

    def __len__(self) -> int:
        return len(self.mass)


@dataclass(frozen=True)
class Contacts:
    """N contacts between bodies: body_a (N,), body_b (N,) (WORLD = -1), points p_WC (N, 3) m,
    unit normals n_W (N, 3) from a into b, mu (N,) >= 0, torsion (N,) m (soft finger; 0 = point).
    """

    body_a: np.ndarray
    body_b: np.ndarray
    p_WC: np.ndarray
    n_W: np.ndarray
    mu: np.ndarray
    torsion: np.ndarray = field(default=None)

    def __post_init__(self):
        a = np.atleast_1d(np.asarray(self.body_a, int))
        b = np.atleast_1d(np.asarray(self.body_b, int))
        p = np.atleast_2d(np.asarray(self.p_WC, float))
        n = np.atleast_2d(np.asarray(self.n_W, float))
        if p.size == 0:
            raise ScenarioError("no contacts; expected at least one contact")
        N = len(p)
        if p.shape != (N, 3) or n.shape != (N, 3) or a.shape != (N,) or b.shape != (N,):
            raise ScenarioError(f"contacts: p_WC {p.shape}, n_W {n.shape}, body_a {a.shape}, "
                                f"body_b {b.shape}; expected (N, 3), (N, 3), (N,), (N,)")
        check_points_and_normals(p, n)
        if np.any(a == b):
            raise ScenarioError(f"contact {int(np.flatnonzero(a == b)[0])} joins a body to "
                                "itself; expected two different bodies")
        # The same pair touching twice at one point is a duplicated contact.
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) < TOL.coincident
        same = (a[:, None] == a[None]) & (b[:, None] == b[None])
        i, j = np.nonzero(np.triu(d & same, k=1))
        if i.size:
            raise ScenarioError(f"contacts {int(i[0])} and {int(j[0])} coincide; "
                                "expected distinct contact points")
        for name, v in (("body_a", a), ("body_b", b), ("p_WC", p), ("n_W", n),
                        ("mu", _per_contact("mu", self.mu, N)),
                        ("torsion", _per_contact("torsion", 0.0 if self.torsion is None
                                                 else self.torsion, N))):
            object.__setattr__(self, name, v)

    def __len__(self) -> int:
        return len(self.p_WC)

    def with_mu(self, mu) -> Contacts:
        return Contacts(self.body_a, self.body_b, self.p_WC, self.n_W, mu, self.torsion)


@dataclass(frozen=True)
class EquilibriumResult:
    """Whether the bodies can rest, with the contact forces (N, 3) N in W if so."""

    status: SolveStatus
    forces: np.ndarray
    torsion: np.ndarray
    solver: str
    solve_time: float
    residual: float
    message: str = ""

    @property
    def in_equilibrium(self) -> bool:
        return self.status is SolveStatus.FEASIBLE


def solve_equilibrium(bodies: Bodies, contacts: Contacts, *, g_W=(0.0, 0.0, -STANDARD_GRAVITY),
                      w_ext=None, cone: str = "exact", edges: int = 8) -> EquilibriumResult:
    """Contact forces that hold every body still under gravity (and optional extra wrenches).

    w_ext: (B, 6) extra [tau, f] on each body about its centre of mass, in W.
    cone: "exact" (second-order cone) or "polyhedral" (``edges`` edges, inscribed).
    """
    if cone not in CONES:
        raise ScenarioError(f"cone={cone!r}; expected one of {', '.join(CONES)}")
    B = len(bodies)
    for name, idx in (("body_a", contacts.body_a), ("body_b", contacts.body_b)):
        if np.any((idx < WORLD) | (idx >= B)):
            raise ScenarioError(f"contacts.{name}={idx.tolist()}; expected indices in "
                                f"[-1, {B - 1}] (-1 is the world)")
    g = np.asarray(g_W, float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ScenarioError(f"g_W={g_W}; expected 3 finite numbers (m/s^2)")
    w = np.zeros((B, 6))
    w[:, 3:] = bodies.mass[:, None] * g
    if w_ext is not None:
        extra = np.asarray(w_ext, float)
        if extra.shape != (B, 6) or not np.all(np.isfinite(extra)):
            raise ScenarioError(f"w_ext has shape {extra.shape}; expected ({B}, 6) finite")
        w = w + extra
    A = balance_matrix(contacts.p_WC, contacts.n_W, contacts.body_b, contacts.body_a,
                       bodies.p_WCm)
    sol: ForceSolution = solve_contact_forces(A, -w.reshape(-1), contacts.n_W, contacts.mu,
                                              contacts.torsion, cone, edges)
    return EquilibriumResult(sol.status, sol.forces, sol.torsion, sol.solver, sol.solve_time,
                             sol.residual, sol.message)


@dataclass(frozen=True)
class LeastFriction:
    """The smallest common mu (within ``tol``) that gives equilibrium, and the forces there."""

    status: SolveStatus
    mu: float
    equilibrium: EquilibriumResult | None
    solves: int
    solve_time: float
    failed: int = 0


def least_friction(bodies: Bodies, contacts: Contacts, *, mu_max: float = 10.0,
                   tol: float = 1e-5, **kwargs) -> LeastFriction:
    """Bisect the common friction coefficient on [0, mu_max].

    INFEASIBLE if even mu_max does not hold. Feasibility is monotone in mu
    because the cones nest. A solve that fails (numerical trouble right at
    the boundary) counts as "does not hold"; ``failed`` counts them.
    """
    if not (np.isfinite(mu_max) and mu_max > 0):
        raise ScenarioError(f"mu_max={mu_max}; expected a finite value > 0")
    t0 = time.perf_counter()
    solves = failed = 0

    def holds(mu: float) -> EquilibriumResult:
        nonlocal solves, failed
        solves += 1
        r = solve_equilibrium(bodies, contacts.with_mu(mu), **kwargs)
        failed += r.status is SolveStatus.FAILED
        return r

    hi_res = holds(mu_max)
    if hi_res.status is not SolveStatus.FEASIBLE:
        return LeastFriction(hi_res.status, float("nan"), None, solves, time.perf_counter() - t0,
                             failed)
    lo_res = holds(0.0)
    if lo_res.in_equilibrium:
        return LeastFriction(SolveStatus.FEASIBLE, 0.0, lo_res, solves, time.perf_counter() - t0,
                             failed)
    lo, hi = 0.0, mu_max
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        r = holds(mid)
        lo, hi, hi_res = (lo, mid, r) if r.in_equilibrium else (mid, hi, hi_res)
    return LeastFriction(SolveStatus.FEASIBLE, hi, hi_res, solves, time.perf_counter() - t0,
                         failed)


# ------------------------------------------------------- textbook configurations


def box_on_ramp(gamma: float, mu: float, size=(0.1, 0.1, 0.05), mass: float = 1.0):
    """A box resting on a ramp tilted by gamma (rad) about W's y: four corner contacts.

    Returns (Bodies, Contacts). The ramp is the world; its normal is
    (sin gamma, 0, cos gamma) and its x axis (cos gamma, 0, -sin gamma) points down-slope.
    """
    R = np.array([[np.cos(gamma), 0, np.sin(gamma)], [0, 1, 0],
                  [-np.sin(gamma), 0, np.cos(gamma)]])
    hx, hy, hz = 0.5 * np.asarray(size, float)
    corners_R = np.array([[sx * hx, sy * hy, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
    p_RCm = np.array([0.0, 0.0, hz])
    n_W = np.tile(R[:, 2], (4, 1))
    return (Bodies([mass], (R @ p_RCm)[None]),
            Contacts(np.full(4, WORLD), np.zeros(4, int), corners_R @ R.T, n_W, mu))


def tilted_brick(gamma: float, mu: float, length: float = 0.2, height: float = 0.1,
                 mass: float = 1.0):
    """A brick of ``length`` x ``height`` on a ramp of slope gamma, on its two bottom edges'
    midpoints (contact 1 up-slope, contact 2 down-slope). (Bodies, Contacts).

    Closed form: f2z - f1z = (m g h / l) sin gamma in the ramp frame. Also
    returns R_WR (3, 3), the ramp frame's orientation, to read forces in R.
    """
    R = np.array([[np.cos(gamma), 0, np.sin(gamma)], [0, 1, 0],
                  [-np.sin(gamma), 0, np.cos(gamma)]])
    # Ramp x points down-slope (gravity's ramp-x component is +g sin gamma).
    p_R = np.array([[-0.5 * length, 0.0, 0.0], [0.5 * length, 0.0, 0.0]])
    n_W = np.tile(R[:, 2], (2, 1))
    return (Bodies([mass], (R @ [0.0, 0.0, 0.5 * height])[None]),
            Contacts(np.full(2, WORLD), np.zeros(2, int), p_R @ R.T, n_W, mu)), R


def three_sphere_stack(radius: float = 0.05, mass: float = 1.0, mu=0.5):
    """Two equal spheres touching on the ground with a third resting on both (a plane pile).

    Contacts: ground-0, ground-1, 0-1, 0-2, 1-2. Classic result: it holds iff
    mu_spheres >= 2 - sqrt 3 and mu_ground >= (2 - sqrt 3) / 3.
    """
    r = radius
    c = np.array([[-r, 0, r], [r, 0, r], [0, 0, r + np.sqrt(3) * r]])
    a = np.array([WORLD, WORLD, 0, 0, 1])
    b = np.array([0, 1, 1, 2, 2])
    p, n = [], []
    for ai, bi in zip(a, b):
        if ai == WORLD:
            p.append(c[bi] - [0, 0, r])
            n.append([0.0, 0.0, 1.0])
        else:
            d = (c[bi] - c[ai]) / np.linalg.norm(c[bi] - c[ai])
            p.append(c[ai] + r * d)
            n.append(d)
    return Bodies(np.full(3, mass), c), Contacts(a, b, np.array(p), np.array(n), mu)
