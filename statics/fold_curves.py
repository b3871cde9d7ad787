"""Two-parameter continuation of folds: the curve of saddle-nodes of G(X; λ, μ) = 0 in the (μ, λ) plane.

λ is the parameter of the one-parameter run that found the fold, μ the second parameter (both entries
of p = (O_c, γ, κ20a), ``statics.rod.PARAMS``; γ in radians, κ20a in units of 1/length). A fold of the
branch in λ is a point where G_X (the collocation Jacobian, ``Collocation.jacobian``) has a one-
dimensional null space and G_λ is not in its range. It is followed by the minimally extended system of
Govaerts (*Numerical methods for bifurcations of dynamical equilibria*, SIAM 2000, §4.3):

    G(X; λ, μ) = 0,        g(X; λ, μ) = 0,

where the test function g is the last component of the solution of the bordered system

    M [v; g] = [0; 1],     M = [[G_X, b], [cᵀ, 0]],

with bordering vectors b, c chosen so that M is nonsingular (b ≈ the left null vector, c ≈ the right
one; here both are updated to the normalized w and v of the last point of the curve). g vanishes
exactly where G_X is singular. Its derivatives follow from the left solution Mᵀ [w; g] = [0; 1]:
for any variable z of G, ∂g/∂z = −wᵀ (∂G_X/∂z) v. So

    g_X = −wᵀ G_XX[v, ·] = −(∂/∂h G_X(X + h v)) ᵀ w,     g_λ = −wᵀ (∂G_λ/∂X) v,   g_μ likewise,

with the directional derivatives by central differences: G_X at X ± h v (``Collocation.jacobian``, the
exact sparse Jacobian) and G_λ, G_μ (``Collocation.param_derivative``) at X ± h v. Step h: every term of
the closed-rod equations (S4) and of the clamp conditions (S7) is at most quadratic in the unknowns
(y, μ_HM) and linear in p, so G_X and G_λ are affine in X and the central difference is exact for any h;
h is set to 10⁻³ (1 + max|X|) / max|v| so that rounding, ~ε_mach max|G_X| / (h max|v|), stays near
10⁻¹³ relative, and a problem that is not quadratic would still get an O(h²) ≈ 10⁻⁶ relative error.
These derivatives enter only the Newton matrix: the points of the curve solve G = 0, g = 0 to the
Newton tolerance whatever h is.

The unknowns u = (X, λ, μ) are continued by pseudo-arclength: Newton on (G, g, ⟨t0, u − u0⟩ − ds) with
⟨·,·⟩ the continuation's weighted inner product (``Continuer.W`` on X, 1 on λ and μ). Each Newton step
is solved by block elimination with one sparse LU of M (nonsingular at the fold, unlike G_X): four
solves with M and a 3 × 3 system on (cᵀ dX, dλ, dμ); the left solve for w uses the same factors.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.linalg import splu

from statics.collocation import Collocation
from statics.continuation import adapt_step

if TYPE_CHECKING:
    from statics.continuation import Point
    from statics.route import RodStatics


@dataclass
class CurveSettings:
    """Step control of a fold curve. ``ds`` is in the weighted norm of (X, λ, μ); ``dmu_max`` and
    ``dlam_max`` cap the change of μ and λ per step relative to max(1, |μ|) and max(1, |λ|) (γ in
    radians). A curve whose accepted steps stay below ``ds_stall`` for ``stall_steps`` points in a row
    stops as "stalled": at a point of codimension 2, such as a branch-point curve meeting the fold
    curve of its branch (G_X then has two null vectors and the bordered matrix is singular), the
    steps shrink towards ds_min without ending."""

    ds: float = 0.02
    ds_min: float = 1e-6
    ds_max: float = 0.1
    dmu_max: float = 0.05
    dlam_max: float = 0.05
    max_steps: int = 200
    newton_tol: float = 1e-10
    max_newton: int = 10
    max_turn: float = 0.3
    ds_stall: float = 1e-4
    stall_steps: int = 3


@dataclass
class CurvePoint:
    """One point of a curve of special points: X the collocation unknowns, lam and mu the two
    parameters, t the unit tangent (len(X) + 2,), v the null vector of G_X (cᵀ v = 1), g the test
    function (≈ 0), energy ε; beta the unfolding unknown of a branch-point curve
    (``statics.branch_curves``; 0 on a fold curve)."""

    X: NDArray
    lam: float
    mu: float
    t: NDArray
    v: NDArray
    g: float
    energy: float
    beta: float = 0.0


@dataclass
class FoldCurve:
    """The folds (``kind`` "fold") or branch points ("branch") of one branch as μ changes."""

    curve: int
    kind: str
    lam_param: str
    mu_param: str
    points: list[CurvePoint] = field(default_factory=list)
    stop_reason: str = ""
    wall_s: float = 0.0


class FoldSystem:
    """The extended system (G, g) of ``col``'s problem in parameters p[k_lam] = λ, p[k_mu] = μ about the
    base parameters ``p``; ``weights`` (len col.size) is the X part of the continuation's inner product
    and ``energy`` (X → ε) is attached to every point."""

    kind = "fold"

    def __init__(self, col: Collocation, p: NDArray, k_lam: int, k_mu: int, weights: NDArray,
                 energy: Callable[[NDArray], float], settings: CurveSettings | None = None,
                 progress: Callable[[str], None] | None = None):
        if k_lam == k_mu:
            raise ValueError(f"the curve parameter must differ from the fold's parameter "
                             f"({col.problem.param_names[k_lam]})")
        self.col = col
        self.p = np.asarray(p, dtype=float).copy()
        self.k_lam, self.k_mu = k_lam, k_mu
        self.n = col.size
        self.W = np.concatenate([np.asarray(weights, dtype=float), [1.0, 1.0]])
        self.energy = energy
        self.set = settings or CurveSettings()
        self.progress = progress
        self.b = np.zeros(self.n)
        self.c = np.zeros(self.n)

    # ---- algebra --------------------------------------------------------------------------------
    def params(self, lam: float, mu: float) -> NDArray:
        p = self.p.copy()
        p[self.k_lam] = lam
        p[self.k_mu] = mu
        return p

    def dot(self, a: NDArray, b: NDArray) -> float:
        return float(np.sum(self.W * a * b))

    def normalize(self, t: NDArray) -> NDArray:
        return t / math.sqrt(self.dot(t, t))

    def set_border(self, v: NDArray, w: NDArray) -> None:
        """Bordering vectors: c along the right null vector v (weighted, so that cᵀ v = 1 means ‖v‖_W
        = 1), b along the left null vector w (unit Euclidean norm)."""
        Wx = self.W[:self.n]
        self.c = Wx * v / math.sqrt(float(np.sum(Wx * v * v)))
        self.b = w / np.linalg.norm(w)

    def _bordered(self, J: sp.csc_matrix):
        M = sp.bmat([[J, sp.csc_matrix(self.b[:, None])], [sp.csr_matrix(self.c[None, :]), None]],
                    format="csc")
        return splu(M)

    def test(self, X: NDArray, lam: float, mu: float) -> tuple[float, NDArray, NDArray, object]:
        """(g, v, w, LU of M) at (X, λ, μ)."""
        J = self.col.jacobian(X, self.params(lam, mu))
        lu = self._bordered(J)
        e = np.zeros(self.n + 1)
        e[-1] = 1.0
        vg = lu.solve(e)
        wg = lu.solve(e, trans="T")
        return float(vg[-1]), vg[:-1], wg[:-1], lu

    def _pieces(self, u: NDArray) -> tuple:
        """At u = (X, λ, μ): (G, g, v, w, LU of M, G_λ, G_μ, g_X, g_λ, g_μ, D), the residual, the test
        function with its null vectors, every derivative the Newton matrices need and D = G_XX[v, ·]."""
        X, lam, mu = u[:-2], u[-2], u[-1]
        p = self.params(lam, mu)
        col = self.col
        g, v, w, lu = self.test(X, lam, mu)
        G = col.residual(X, p)
        Gl = col.param_derivative(X, p, self.k_lam)
        Gm = col.param_derivative(X, p, self.k_mu)
        h = 1e-3 * (1.0 + np.max(np.abs(X))) / max(np.max(np.abs(v)), 1e-300)
        Jp, Jm = col.jacobian(X + h * v, p), col.jacobian(X - h * v, p)
        D = Jp.copy()
        D.data = (Jp.data - Jm.data) / (2.0 * h)          # G_XX[v, ·] (same sparsity pattern)
        gX = -(D.T @ w)
        gl = -float(w @ (col.param_derivative(X + h * v, p, self.k_lam)
                         - col.param_derivative(X - h * v, p, self.k_lam))) / (2.0 * h)
        gm = -float(w @ (col.param_derivative(X + h * v, p, self.k_mu)
                         - col.param_derivative(X - h * v, p, self.k_mu))) / (2.0 * h)
        return G, g, v, w, lu, Gl, Gm, gX, gl, gm, D

    def _linear(self, u: NDArray, row: NDArray):
        """Residual function pieces and a solver for the Newton matrix [[G_X, G_λ, G_μ], [g_X, g_λ, g_μ],
        [rowᵀ]] at u: returns (G, g, v, w, solve) with solve(f1, f2, f3) → du."""
        G, g, v, w, lu, Gl, Gm, gX, gl, gm, _ = self._pieces(u)
        n = self.n
        # M⁻¹ applied to [f; 0], [0; 1], [−G_λ; 0], [−G_μ; 0]: dX = a0 + σ a1 + dλ a2 + dμ a3, where
        # σ = cᵀ dX is free and the bordered unknown ζ must vanish.
        base = np.zeros((n + 1, 3))
        base[-1, 0] = 1.0
        base[:n, 1] = -Gl
        base[:n, 2] = -Gm
        B = lu.solve(base)
        rX, rl, rm = row[:n], row[n], row[n + 1]

        def solve(f1: NDArray, f2: float, f3: float) -> NDArray:
            a0 = lu.solve(np.concatenate([f1, [0.0]]))
            A = np.array([[B[n, 0], B[n, 1], B[n, 2]],
                          [gX @ B[:n, 0], gX @ B[:n, 1] + gl, gX @ B[:n, 2] + gm],
                          [rX @ B[:n, 0], rX @ B[:n, 1] + rl, rX @ B[:n, 2] + rm]])
            rhs = np.array([-a0[n], f2 - gX @ a0[:n], f3 - rX @ a0[:n]])
            s, dl, dm = np.linalg.solve(A, rhs)
            return np.concatenate([a0[:n] + s * B[:n, 0] + dl * B[:n, 1] + dm * B[:n, 2], [dl, dm]])

        return G, g, v, w, solve

    def newton(self, u: NDArray, row: NDArray, value: float) -> tuple[NDArray, bool, int]:
        """Newton on (G, g, rowᵀ u − value) from u."""
        u = u.copy()
        tol = self.set.newton_tol
        for it in range(1, self.set.max_newton + 1):
            G, g, _, _, solve = self._linear(u, row)
            du = solve(-G, -g, value - float(row @ u))
            u += du
            if not np.all(np.isfinite(u)):
                return u, False, it
            if np.max(np.abs(du)) < tol * (1.0 + np.max(np.abs(u))):
                G = self.col.residual(u[:-2], self.params(u[-2], u[-1]))
                return u, bool(np.max(np.abs(G)) < 1e-8 * (1.0 + np.max(np.abs(u)))), it
        return u, False, self.set.max_newton

    def tangent(self, u: NDArray, t_prev: NDArray) -> tuple[NDArray, NDArray, NDArray, float]:
        """(unit tangent with ⟨t, t_prev⟩ > 0, v, w, g) at u; the bordering is left unchanged."""
        _, g, v, w, solve = self._linear(u, self.W * t_prev)
        t = self.normalize(solve(np.zeros(self.n), 0.0, 1.0))
        return t, v, w, g

    def point(self, u: NDArray, t_prev: NDArray) -> CurvePoint:
        """The curve point at u; the bordering is updated to its null vectors for the next step."""
        t, v, w, g = self.tangent(u, t_prev)
        self.set_border(v, w)
        return CurvePoint(u[:-2].copy(), float(u[-2]), float(u[-1]), t, v, g, self.energy(u[:-2]))

    # ---- from a one-parameter fold --------------------------------------------------------------
    def start(self, X: NDArray, lam: float, mu: float, null: NDArray, direction: float) -> CurvePoint:
        """The fold at μ fixed, refined from a located one-parameter fold (X, λ) whose tangent's X part
        ``null`` approximates the null vector; its tangent oriented so that μ moves along
        sign(``direction``)."""
        col = self.col
        p = self.params(lam, mu)
        b = col.param_derivative(X, p, self.k_lam)   # G_λ ∉ range(G_X) at a fold: M is nonsingular
        self.set_border(null, b)
        _, v, w, _ = self.test(X, lam, mu)
        self.set_border(v, w)
        u0 = np.concatenate([X, [lam, mu]])
        e_mu = np.zeros(self.n + 2)
        e_mu[-1] = 1.0
        u, ok, _ = self.newton(u0, e_mu, mu)
        if not ok:
            raise RuntimeError(f"Newton on the fold system failed at the start "
                               f"({col.problem.param_names[self.k_lam]} = {lam}, "
                               f"{col.problem.param_names[self.k_mu]} = {mu})")
        pt = self.point(u, e_mu)
        if pt.t[-1] * direction < 0:
            pt.t = -pt.t
        return pt

    def run(self, start: CurvePoint, to: float, curve: int = 0,
            lam_bounds: tuple[float, float] = (-math.inf, math.inf)) -> FoldCurve:
        """Continue from ``start`` along start.t until μ reaches ``to`` (landing exactly on it), λ leaves
        ``lam_bounds``, the step falls below ds_min or stalls (``CurveSettings``) or max_steps points are
        computed."""
        st = self.set
        names = self.col.problem.param_names
        fc = FoldCurve(curve, self.kind, names[self.k_lam], names[self.k_mu], [start])
        t0 = time.perf_counter()
        ds = st.ds
        cur = start
        small = 0
        while len(fc.points) < st.max_steps:
            u0 = np.concatenate([cur.X, [cur.lam, cur.mu]])
            ds = min(ds, st.dmu_max * max(1.0, abs(cur.mu)) / max(abs(cur.t[-1]), 1e-300),
                     st.dlam_max * max(1.0, abs(cur.lam)) / max(abs(cur.t[-2]), 1e-300))
            row = self.W * cur.t
            u, ok, it = self.newton(u0 + ds * cur.t, row, float(row @ u0) + ds)
            if ok:
                d = u - (u0 + ds * cur.t)
                ok = math.sqrt(self.dot(d, d)) < 0.3 * ds
            if ok:
                b_old, c_old = self.b, self.c
                new = self.point(u, cur.t)
                ok = math.acos(max(-1.0, min(1.0, self.dot(new.t, cur.t)))) < st.max_turn
                if not ok:
                    self.b, self.c = b_old, c_old
            if not ok:
                ds *= 0.5
                if ds < st.ds_min:
                    fc.stop_reason = "step too small"
                    break
                continue
            if (cur.mu - to) * (new.mu - to) <= 0 and new.mu != cur.mu:
                s = (to - cur.mu) / (new.mu - cur.mu)
                guess = (1 - s) * u0 + s * u
                guess[-1] = to
                e_mu = np.zeros(self.n + 2)
                e_mu[-1] = 1.0
                uf, okf, _ = self.newton(guess, e_mu, to)
                if okf:
                    new = self.point(uf, cur.t)
                    fc.points.append(new)
                    fc.stop_reason = "target"
                    break
            fc.points.append(new)
            cur = new
            if self.progress and len(fc.points) % 10 == 0:
                self.progress(f"{self.kind} curve {curve}: {len(fc.points)} points, {names[self.k_mu]} = "
                              f"{cur.mu:.6g}, {names[self.k_lam]} = {cur.lam:.6g}, ds = {ds:.3g}")
            if not lam_bounds[0] <= cur.lam <= lam_bounds[1]:
                fc.stop_reason = "bounds"
                break
            small = small + 1 if ds < st.ds_stall else 0
            if small >= st.stall_steps:
                fc.stop_reason = "stalled"
                break
            ds = adapt_step(ds, it, st.ds_max)
        else:
            fc.stop_reason = "max steps"
        fc.wall_s = time.perf_counter() - t0
        return fc


def rod_fold_system(rs: "RodStatics", p: NDArray, lam_param: str, mu_param: str,
                    settings: CurveSettings | None = None,
                    progress: Callable[[str], None] | None = None,
                    system: type[FoldSystem] = FoldSystem) -> FoldSystem:
    """The fold system (or another ``system`` built the same way, such as
    ``statics.branch_curves.BranchSystem``) of a scene's annulus (``statics.route.RodStatics``) in
    λ = ``lam_param`` and μ = ``mu_param`` (names of ``statics.rod.PARAMS``) about the parameters ``p``."""
    names = rs.rod.param_names
    for key, name in (("param", lam_param), ("curve", mu_param)):
        if name not in names:
            raise ValueError(f"--{key} {name!r}: one of {', '.join(names)}")
    k_lam = names.index(lam_param)
    weights = rs.continuer(lam_param, p).W[:-1]
    return system(rs.col, p, k_lam, names.index(mu_param), weights, rs.energy, settings, progress)


def follow_fold(rs: "RodStatics", fold: "Point", p: NDArray, lam_param: str, mu_param: str, to: float,
                curve: int = 0, settings: CurveSettings | None = None,
                progress: Callable[[str], None] | None = None) -> FoldCurve:
    """The fold curve through a one-parameter fold ``fold`` (a located ``Special`` point of kind "fold"
    on a branch in ``lam_param`` at the other parameters ``p``), continued in ``mu_param`` to ``to``
    (radians for the crease angle)."""
    fs = rod_fold_system(rs, p, lam_param, mu_param, settings, progress)
    mu0 = float(p[fs.k_mu])
    start = fs.start(fold.X, fold.lam, mu0, fold.t[:-1], np.sign(to - mu0) or 1.0)
    return fs.run(start, to, curve)
