"""Antipodal point pairs of shapes with closed-form boundaries, by symbolic differentiation.

A boundary p(s) (a curve, s = t, or a surface, s = (u, v)) gives the
squared-distance energy E(s1, s2) = 1/2 ||p(s1) - p(s2)||^2. Its critical
points with p(s1) != p(s2) are exactly the antipodal pairs: dE/ds1 =
(p1 - p2) . dp/ds1 = 0 says the line p1 p2 is normal to the boundary at p1,
and likewise at p2. MathematicalProgram (SNOPT) minimises E subject to
grad E = 0 and E >= E_min from many starts; pydrake.symbolic differentiates
the boundary in closed form (p, dp/ds, d2p/ds2), which gives grad E and the
Hessian of E exactly, and the Hessian's eigenvalues classify each pair
(minimum, saddle, maximum of E: the maximum is the diameter).

Shapes: ``ellipse(a, b)``, ``gear(radius, amplitude, teeth)`` (polar
r = R (1 + A cos(k t))) and ``superellipsoid(a, b, c, n)``
(|x/a|^2n + |y/b|^2n + |z/c|^2n = 1, parametrised radially about a tilted
pole so no axis-aligned pair sits on the parametrisation's singularity).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pydrake.symbolic as sym
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram, SnoptSolver

from binpick.contact.results import SolveStatus
from binpick.errors import ScenarioError

KINDS = ("minimum", "saddle", "maximum", "degenerate")


@dataclass(frozen=True)
class AnalyticShape:
    """A closed-form boundary: ``point(s)`` maps parameters (dim,) of symbolic or float
    values to a point (2,) or (3,) in m; ``periods`` (dim,) wrap the parameters.
    ``opposite(s)``, when given, maps parameters to those of the point "across" the
    shape (used to start the search near antipodal pairs)."""

    name: str
    dim: int
    point: Callable
    periods: tuple[float, ...]
    bounds: tuple[tuple[float, float], ...]
    opposite: Callable | None = None


def _positive(name, v):
    if not (math.isfinite(v) and v > 0):
        raise ScenarioError(f"{name}={v}; expected a finite value > 0")


def ellipse(a: float, b: float) -> AnalyticShape:
    """x = a cos t, y = b sin t (m)."""
    _positive("a", a)
    _positive("b", b)
    cos, sin = _trig()
    return AnalyticShape(f"ellipse({a}, {b})", 1, lambda s: np.array([a * cos(s[0]),
                                                                      b * sin(s[0])]),
                         (2 * math.pi,), ((0.0, 2 * math.pi),), _half_turn)


def gear(radius: float, amplitude: float, teeth: int) -> AnalyticShape:
    """Polar curve r(t) = radius (1 + amplitude cos(teeth t)), a smooth gear (m)."""
    _positive("radius", radius)
    if not (0 <= amplitude < 1):
        raise ScenarioError(f"amplitude={amplitude}; expected 0 <= amplitude < 1")
    if teeth < 1:
        raise ScenarioError(f"teeth={teeth}; expected a positive integer")
    cos, sin = _trig()

    def point(s):
        r = radius * (1 + amplitude * cos(teeth * s[0]))
        return np.array([r * cos(s[0]), r * sin(s[0])])

    return AnalyticShape(f"gear({radius}, {amplitude}, {teeth})", 1, point, (2 * math.pi,),
                         ((0.0, 2 * math.pi),), _half_turn)


def superellipsoid(a: float, b: float, c: float, n: int = 2) -> AnalyticShape:
    """|x/a|^2n + |y/b|^2n + |z/c|^2n = 1 (m), as p(u, v) = rho(d) d for the unit direction
    d(u, v) about a tilted pole; rho = (sum (d_i / a_i)^2n)^(-1/2n)."""
    for name, v in (("a", a), ("b", b), ("c", c)):
        _positive(name, v)
    if n < 1:
        raise ScenarioError(f"n={n}; expected an integer >= 1 (n = 1 is an ellipsoid)")
    cos, sin = _trig()
    pole = np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0)  # no antipodal pair lies on it
    e1 = np.cross(pole, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    R = np.column_stack([e1, np.cross(pole, e1), pole])
    axes = np.array([a, b, c])

    def point(s):
        u, v = s
        d_local = np.array([cos(v) * cos(u), cos(v) * sin(u), sin(v)])
        d = R @ d_local
        q = sum((d[i] / axes[i]) ** (2 * n) for i in range(3))
        return d * q ** (-1.0 / (2 * n))

    # d(u + pi, -v) = -d(u, v): the point on the far side along the same line.
    return AnalyticShape(f"superellipsoid({a}, {b}, {c}, {n})", 2, point,
                         (2 * math.pi, 2 * math.pi), ((0.0, 2 * math.pi),
                                                      (-0.5 * math.pi, 0.5 * math.pi)),
                         lambda s: np.array([s[0] + math.pi, -s[1]]))


def _half_turn(s):
    return np.array([s[0] + math.pi])


def _trig():
    def cos(x):
        return sym.cos(x) if isinstance(x, sym.Variable | sym.Expression) else math.cos(x)

    def sin(x):
        return sym.sin(x) if isinstance(x, sym.Variable | sym.Expression) else math.sin(x)

    return cos, sin


@dataclass(frozen=True)
class AntipodalPair:
    """s1, s2: parameters; p1, p2: points (m); width: m; kind: Hessian class of E;
    eigenvalues of the Hessian of E (m^2 per parameter^2)."""

    s1: np.ndarray
    s2: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    width: float
    kind: str
    eigenvalues: np.ndarray


@dataclass(frozen=True)
class AntipodalResult:
    """Distinct antipodal pairs, with how many of the starts converged."""

    status: SolveStatus
    pairs: tuple[AntipodalPair, ...]
    starts: int
    converged: int
    solver: str
    solve_time: float


def _wrap(s, shape: AnalyticShape):
    return np.array([x % p for x, p in zip(s, shape.periods)])


class _Boundary:
    """p(s), dp/ds and d2p/ds2 of one boundary in closed form (pydrake.symbolic), and the
    energy E(s1, s2) = 1/2 ||p(s1) - p(s2)||^2 with its gradient and Hessian from them.

    Differentiating p of one parameter set (not E of both) keeps the expressions small:
    grad E = [J1^T d, -J2^T d] and the Hessian blocks are J1^T J1 + sum_k d_k P1_k,
    -J1^T J2 and J2^T J2 - sum_k d_k P2_k, with d = p1 - p2, J = dp/ds, P_k = d2p_k/ds2.
    """

    def __init__(self, shape: AnalyticShape):
        self.dim = shape.dim
        self.s = np.array([sym.Variable(f"s{i}") for i in range(shape.dim)])
        with np.errstate(invalid="ignore"):  # numpy probes symbolic object arrays for nan
            p = np.asarray(shape.point(self.s))
        J = sym.Jacobian(p, self.s)  # (D, dim)
        P = np.stack([sym.Jacobian(J[:, k], self.s) for k in range(self.dim)], axis=1)
        self.D = len(p)
        self._exprs = np.concatenate([p, J.reshape(-1), P.reshape(-1)])[:, None]
        self._cache: tuple[bytes, tuple] | None = None

    def local(self, s):
        """p (D,), J (D, dim), P (D, dim, dim) at parameters s (dim,)."""
        v = np.asarray(sym.Evaluate(self._exprs, dict(zip(self.s, s))), float).ravel()
        D, k = self.D, self.dim
        return v[:D], v[D:D + D * k].reshape(D, k), v[D + D * k:].reshape(D, k, k)

    def energy(self, x):
        """E, grad E (2 dim,), Hessian (2 dim, 2 dim) at x = [s1, s2] (cached on x)."""
        x = np.asarray(x, float)
        key = x.tobytes()
        if self._cache is None or self._cache[0] != key:
            (p1, J1, P1), (p2, J2, P2) = self.local(x[:self.dim]), self.local(x[self.dim:])
            d = p1 - p2
            H12 = -J1.T @ J2
            H = np.block([[J1.T @ J1 + np.einsum("k,kij->ij", d, P1), H12],
                          [H12.T, J2.T @ J2 - np.einsum("k,kij->ij", d, P2)]])
            g = np.concatenate([J1.T @ d, -J2.T @ d])
            self._cache = (key, (0.5 * float(d @ d), g, 0.5 * (H + H.T), J1, J2))
        return self._cache[1]


def _autodiff(fun):
    """A MathematicalProgram callback from fun(x) -> (value (n,), jacobian (n, len(x))):
    floats pass through; AutoDiffXd inputs get the chain rule."""

    def f(x):
        if x.dtype != object:
            return fun(x)[0]
        v, jac = fun(ExtractValue(x).ravel())
        return InitializeAutoDiff(v, jac @ ExtractGradient(x)).ravel()

    return f


def find_antipodal_pairs(shape: AnalyticShape, *, starts: int = 24, min_width: float = 0.01,
                         rng: np.random.Generator | None = None, grad_tol: float = 1e-7,
                         eig_tol: float = 1e-8, merge_tol: float = 1e-3) -> AntipodalResult:
    """Critical points of E with width >= min_width (m), from ``starts`` initial guesses.

    1D shapes use a deterministic grid of starts; surfaces draw s1 from ``rng``
    (default seed 0) and start s2 at ``shape.opposite(s1)`` (random if the shape
    has none). Pairs whose points agree within ``merge_tol`` (m, either order)
    are merged. SNOPT solves each start from callbacks that evaluate the
    closed-form derivatives (a few ms a start).
    """
    if starts < 1:
        raise ScenarioError(f"starts={starts}; expected at least 1")
    _positive("min_width", min_width)
    rng = rng or np.random.default_rng(0)
    t0 = time.perf_counter()
    boundary = _Boundary(shape)
    n = 2 * shape.dim
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n, "s")

    def cost(v):
        E, g = boundary.energy(v)[:2]
        return np.array([E]), g[None, :]

    def stationary(v):
        _, g, H = boundary.energy(v)[:3]
        return g, H

    cost_f = _autodiff(cost)
    prog.AddCost(lambda v: cost_f(v)[0], x)
    prog.AddConstraint(_autodiff(stationary), np.zeros(n), np.zeros(n), x)
    prog.AddConstraint(_autodiff(cost), [0.5 * min_width**2], [np.inf], x)
    solver = SnoptSolver()
    guesses = _starts(shape, starts, rng)
    found: list[AntipodalPair] = []
    converged = 0
    for guess in guesses:
        result = solver.Solve(prog, guess)
        if not result.is_success():
            continue
        xs = result.GetSolution(x)
        _, g, H, J1, J2 = boundary.energy(xs)
        if np.max(np.abs(g)) > grad_tol or not _regular(shape, J1, J2):
            continue
        pair = _pair(shape, xs, np.linalg.eigvalsh(H), eig_tol)
        if pair.width < min_width * (1 - 1e-6):  # the solver's feasibility tolerance
            continue
        converged += 1
        if not any(_same(pair, f, merge_tol) for f in found):
            found.append(pair)
    found.sort(key=lambda p: -p.width)
    status = SolveStatus.FEASIBLE if found else SolveStatus.FAILED
    return AntipodalResult(status, tuple(found), len(guesses), converged,
                           solver.solver_id().name(), time.perf_counter() - t0)


def _starts(shape: AnalyticShape, n: int, rng) -> list[np.ndarray]:
    if shape.dim == 1:
        k = max(2, int(math.ceil(math.sqrt(n))))
        grid = np.linspace(0, 2 * math.pi, k, endpoint=False) + 0.1
        return [np.array(p) for p in itertools.product(grid, grid) if abs(p[0] - p[1]) > 1e-9]
    lo = np.array([b[0] for b in shape.bounds])
    hi = np.array([b[1] for b in shape.bounds])
    s1 = rng.uniform(lo, hi, (n, shape.dim))
    if shape.opposite is None:
        s2 = rng.uniform(lo, hi, (n, shape.dim))
    else:
        s2 = np.array([shape.opposite(s) for s in s1])
    return list(np.hstack([s1, s2]))


def _regular(shape: AnalyticShape, J1: np.ndarray, J2: np.ndarray) -> bool:
    """False at a surface parametrisation's singular points (where dp/du x dp/dv = 0)."""
    if shape.dim == 1:
        return True
    return all(np.linalg.norm(np.cross(J[:, 0], J[:, 1])) >= 1e-6 for J in (J1, J2))


def _pair(shape: AnalyticShape, xs, eig, eig_tol) -> AntipodalPair:
    s1, s2 = _wrap(xs[:shape.dim], shape), _wrap(xs[shape.dim:], shape)
    p1 = np.array(shape.point(s1), float)
    p2 = np.array(shape.point(s2), float)
    if np.all(eig > eig_tol):
        kind = "minimum"
    elif np.all(eig < -eig_tol):
        kind = "maximum"
    elif np.any(eig > eig_tol) and np.any(eig < -eig_tol):
        kind = "saddle"
    else:
        kind = "degenerate"
    return AntipodalPair(s1, s2, p1, p2, float(np.linalg.norm(p1 - p2)), kind, eig)


def _same(a: AntipodalPair, b: AntipodalPair, tol: float) -> bool:
    direct = np.linalg.norm(a.p1 - b.p1) + np.linalg.norm(a.p2 - b.p2)
    swapped = np.linalg.norm(a.p1 - b.p2) + np.linalg.norm(a.p2 - b.p1)
    return min(direct, swapped) < 2 * tol


# ----------------------------------------------------- comparison with a cloud sampler


def sample_boundary(shape: AnalyticShape, count: int, rng: np.random.Generator):
    """(count, D) points on the boundary and (count, D) outward unit normals (by finite
    differences of the closed form), for a point-cloud comparison."""
    if shape.dim == 1:
        s = rng.uniform(0, 2 * math.pi, (count, 1))
    else:
        s = np.column_stack([rng.uniform(0, 2 * math.pi, count),
                             np.arcsin(rng.uniform(-1, 1, count))])
    h = 1e-6
    P = np.array([shape.point(si) for si in s], float)
    if shape.dim == 1:
        T = np.array([np.asarray(shape.point(si + h)) - np.asarray(shape.point(si - h))
                      for si in s]) / (2 * h)
        N = np.column_stack([T[:, 1], -T[:, 0]])
    else:
        Tu = np.array([np.asarray(shape.point(si + [h, 0])) - np.asarray(shape.point(si - [h, 0]))
                       for si in s])
        Tv = np.array([np.asarray(shape.point(si + [0, h])) - np.asarray(shape.point(si - [0, h]))
                       for si in s])
        N = np.cross(Tu, Tv)
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    N *= np.sign(np.einsum("ij,ij->i", N, P))[:, None]  # star-shaped about 0: outward
    return P, N


def cloud_antipodal_pairs(xyz: np.ndarray, normals: np.ndarray, mu: float,
                          min_width: float = 1e-3) -> np.ndarray:
    """(K, 2) index pairs i < j of a cloud whose connecting line lies within both
    friction cones (the geometric antipodal test a model-free sampler applies), vectorised."""
    d = xyz[None, :, :] - xyz[:, None, :]  # from i to j
    w = np.linalg.norm(d, axis=-1)
    u = d / np.maximum(w, 1e-12)[..., None]
    cos_lim = math.cos(math.atan(mu))
    # Finger at i pushes along u (into the object): the inward normal -n_i must align with u.
    ok_i = np.einsum("ijk,ik->ij", u, -normals) >= cos_lim
    ok_j = np.einsum("ijk,jk->ij", -u, -normals) >= cos_lim
    mask = np.triu(ok_i & ok_j & (w >= min_width), k=1)
    return np.argwhere(mask)
