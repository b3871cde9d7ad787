"""Two-parameter continuation of simple branch points: the curve of symmetry-breaking pitchforks of
G(X; λ, μ) = 0 in the (μ, λ) plane.

λ is the parameter of the one-parameter run that found the branch point (a ``Special`` of kind
"branch", multiplicity 1), μ the second parameter (entries of p = (O_c, γ, κ20a), γ in radians). The
branch points of the annulus' states are pitchforks of a reflection-symmetric family: the one-crease
state is symmetric under s → l − s (with the components of y = (N, M, q, r) mapped by a fixed sign
pattern), G_X has a one-dimensional null space spanned by an antisymmetric mode v, and G_λ, G_μ are
symmetric, so the left null vector w annihilates them (wᵀ G_λ = wᵀ G_μ = 0).

**Why not the fold system.** The fold system (G, g) of ``statics.fold_curves`` vanishes at a pitchfork
too (g only asks for a singular G_X), but its Jacobian is singular there: w annihilates every column of
[G_X, G_λ, G_μ], so the G rows have rank n − 1 and the solution set is the crossing of the symmetric and
the bifurcating sheet. **Why not the symmetric subspace.** Restricting X to Fix(R) needs the reflection
as an exact map of the collocation unknowns; the scene's mesh (``statics.route.scene_mesh``, graded by
marching from s = 0) is not mirror-symmetric (its points miss their mirror images by up to 0.009 l), so
the discrete problem is symmetric only to the discretization error and no such map exists.

**The system.** An unfolded extended system for symmetry-breaking bifurcation (after Moore 1980 and
Werner–Spence 1984), in the minimally extended form of ``statics.fold_curves``: unknowns (X, λ, μ, β),

    G(X; λ, μ) + β b = 0,        g(X; λ, μ) = 0,        a(X; λ, μ) := wᵀ G_XX[v, v] = 0,

with g, v, w, b, c the bordered test function, null vectors and bordering vectors of the fold system
(b ≈ w, c ≈ W v). β is an unfolding parameter: it fills the range direction w that G_X misses at the
pitchfork. The third equation is the pitchfork condition: on the set where G + βb = 0 and G_X is
singular, the quadratic coefficient a of the bifurcation equation is odd in the antisymmetric amplitude
ξ (a ≈ a_ξ ξ, a_ξ ∝ the cubic coefficient) and vanishes exactly on the symmetric branch, so a = 0 picks
the symmetric pitchfork out of that set without needing the reflection as a map. On an exactly
symmetric problem the curve has β ≡ 0 and the Jacobian is regular (the reduced (G, g) on the symmetric
part; on the antisymmetric part the bordered matrix M = [[G_X, b], [cᵀ, 0]] and a_ξ ≠ 0). On the
discretized problem, whose symmetry holds to the discretization error, β measures the imperfection:
|β| ≈ 1.5 × 10⁻¹³ (‖b‖ = 1) for the one-crease switch on its scene mesh, 4 × 10⁻¹⁹ on a mirror-
symmetric mesh (``CurvePoint.beta``). A point is accepted when the system is solved to the Newton
tolerance and |G| = |β| ‖b‖ < 10⁻⁸ (1 + max|X|): it is then an equilibrium of the problem itself, with
G_X singular and the critical mode antisymmetric.

**The algebra.** a = wᵀ D v with D = G_XX[v, ·], the central difference the fold system already forms
(exact: G is quadratic). Its derivative enters Newton as a chord: the antisymmetric part of a Newton
correction is, to first order, a multiple of v, measured by cᵀ dX (cᵀ v = 1), so the row of a is
a_ξ cᵀ, with a_ξ = ∂a/∂ξ along X + ξ v by a central difference (``BranchSystem.slope``) at the start
(and again whenever Newton needed more than three iterations), updated by the secant of a against cᵀ X
between Newton iterates. a's dependence on the symmetric unknowns and
on λ, μ vanishes on the symmetric branch, so the chord is exact there to O(ξ²). The Newton matrix
[[G_X, b, G_λ, G_μ], [a_ξ cᵀ, 0, 0, 0], [g_X, 0, g_λ, g_μ], [rowᵀ]] has M as its leading block: a step
costs the fold system's sparse LU of M and a 2 × 2 system on (dλ, dμ) (the fold system solves a 3 × 3
one: there the bordered unknown must vanish and cᵀ dX is free, here the bordered unknown is dβ and cᵀ dX
is set by a). g_X, g_λ, g_μ are the fold system's (``FoldSystem._pieces``). The first point refines the
one-parameter branch point at the scene's μ: the continuation's own location (det A = 0 by regula falsi
on the step) is good to about 10⁻⁷ only (4.5 × 10⁻⁸ in κ20a for the one-crease switch on its mesh,
7 × 10⁻⁷ on the mirror-symmetric mesh, where det A and g change sign within 10⁻⁸ of the curve's point).

Out of scope: branch points of multiplicity 2 (two modes critical at once, the degenerate pairs of an
n_c ≥ 3 symmetric state), which need a two-dimensional bordering; ``follow_branch`` refuses them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

import numpy as np
from numpy.typing import NDArray

from statics.fold_curves import CurvePoint, CurveSettings, FoldCurve, FoldSystem, rod_fold_system

if TYPE_CHECKING:
    from statics.continuation import Point
    from statics.route import RodStatics


class BranchSystem(FoldSystem):
    """The extended system (G + βb, g, a) of a symmetry-breaking branch point (module doc); the
    continuation (``run``), bordering updates and step control are the fold system's."""

    kind = "branch"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.beta = 0.0
        self.a_v = 1.0
        self.iterations = 0

    def quadratic(self, X: NDArray, lam: float, mu: float) -> float:
        """a = wᵀ G_XX[v, v] at (X, λ, μ) with the current bordering (v, w of ``test``)."""
        _, v, w, _ = self.test(X, lam, mu)
        p = self.params(lam, mu)
        h = 1e-3 * (1.0 + np.max(np.abs(X))) / max(np.max(np.abs(v)), 1e-300)
        Dv = (self.col.jacobian(X + h * v, p) @ v - self.col.jacobian(X - h * v, p) @ v) / (2.0 * h)
        return float(w @ Dv)

    def slope(self, X: NDArray, lam: float, mu: float) -> float:
        """∂a/∂ξ along X + ξ v (cᵀ v = 1: ξ is the amplitude cᵀ X measures), a central difference over
        ξ = ±10⁻³ (1 + max|X|) / max|v| (a is odd in ξ about a symmetric point, so the error is
        O(ξ²) relative to the cubic coefficient)."""
        _, v, _, _ = self.test(X, lam, mu)
        xi = 1e-3 * (1.0 + np.max(np.abs(X))) / max(np.max(np.abs(v)), 1e-300)
        return (self.quadratic(X + xi * v, lam, mu) - self.quadratic(X - xi * v, lam, mu)) / (2.0 * xi)

    def _linear(self, u: NDArray, row: NDArray):
        """(G, g, a, solve) at u = (X, λ, μ) for the Newton matrix of the module doc with the last row
        ``row``; solve(f1, f2, f3, f4) → (du, dβ) for the right-hand sides of (G + βb, g, a_ξ cᵀ dX,
        rowᵀ du)."""
        G, g, v, w, lu, Gl, Gm, gX, gl, gm, D = self._pieces(u)
        a = float(w @ (D @ v))
        n = self.n
        # [dX; dβ] = a0 + dλ B0 + dμ B1 with M a0 = [f1; f3 / a_ξ], M B0 = [−G_λ; 0], M B1 = [−G_μ; 0]
        base = np.zeros((n + 1, 2))
        base[:n, 0] = -Gl
        base[:n, 1] = -Gm
        B = lu.solve(base)
        rX, rl, rm = row[:n], row[n], row[n + 1]

        def solve(f1: NDArray, f2: float, f3: float, f4: float) -> tuple[NDArray, float]:
            a0 = lu.solve(np.concatenate([f1, [f3 / self.a_v]]))
            A = np.array([[gX @ B[:n, 0] + gl, gX @ B[:n, 1] + gm],
                          [rX @ B[:n, 0] + rl, rX @ B[:n, 1] + rm]])
            rhs = np.array([f2 - gX @ a0[:n], f4 - rX @ a0[:n]])
            dl, dm = np.linalg.solve(A, rhs)
            z = a0 + dl * B[:, 0] + dm * B[:, 1]
            return np.concatenate([z[:n], [dl, dm]]), float(z[n])

        return G, g, v, w, a, solve

    def newton(self, u: NDArray, row: NDArray, value: float) -> tuple[NDArray, bool, int]:
        """Newton on (G + βb, g, a, rowᵀ u − value) from u and β = 0; converged when the step is below
        the tolerance and |G| (β b included in the error) below 10⁻⁸ (1 + max|u|). β and a are left in
        ``self.beta``, ``self.a``."""
        u = u.copy()
        beta = 0.0
        tol = self.set.newton_tol
        prev = None
        for it in range(1, self.set.max_newton + 1):
            G, g, _, _, a, solve = self._linear(u, row)
            ell = float(self.c @ u[:-2])
            if prev is not None and abs(a - prev[0]) > 1e-10 and ell != prev[1]:
                secant = (a - prev[0]) / (ell - prev[1])
                if 0.5 < secant / self.a_v < 2.0:  # a secant update of the chord slope a_ξ
                    self.a_v = secant
            prev = (a, ell)
            du, db = solve(-(G + beta * self.b), -g, -a, value - float(row @ u))
            u += du
            beta += db
            if not (np.all(np.isfinite(u)) and math.isfinite(beta)):
                return u, False, it
            if np.max(np.abs(du)) < tol * (1.0 + np.max(np.abs(u))):
                self.beta, self.a, self.iterations = beta, a, it
                G = self.col.residual(u[:-2], self.params(u[-2], u[-1]))
                return u, bool(np.max(np.abs(G)) < 1e-8 * (1.0 + np.max(np.abs(u)))), it
        return u, False, self.set.max_newton

    def tangent(self, u: NDArray, t_prev: NDArray) -> tuple[NDArray, NDArray, NDArray, float]:
        """(unit tangent in (X, λ, μ) with ⟨t, t_prev⟩ > 0, v, w, g) at u; its β part, which vanishes on
        a symmetric problem, is dropped (β restarts from 0 at every point)."""
        _, g, v, w, _, solve = self._linear(u, self.W * t_prev)
        du, _ = solve(np.zeros(self.n), 0.0, 0.0, 1.0)
        return self.normalize(du), v, w, g

    def point(self, u: NDArray, t_prev: NDArray) -> CurvePoint:
        """The curve point at u (β from the last Newton); the bordering is updated there, and a_ξ too
        when that Newton needed more than three iterations (the chord slope has drifted)."""
        pt = super().point(u, t_prev)
        pt.beta = self.beta
        if self.iterations > 3:
            self.a_v = self.slope(pt.X, pt.lam, pt.mu)
        return pt

    def start(self, X: NDArray, lam: float, mu: float, null: NDArray, direction: float) -> CurvePoint:
        """The branch point at μ fixed, refined from a located one-parameter branch point (X, λ) whose
        second null direction's X part ``null`` (``Continuer.switch_direction``) approximates v; its
        tangent oriented so that μ moves along sign(``direction``). b starts generic (any b with
        wᵀ b ≠ 0 makes M nonsingular) and two bordered solves turn b, c into w, W v."""
        self.set_border(null, np.random.default_rng(0).standard_normal(self.n))
        for _ in range(2):
            _, v, w, _ = self.test(X, lam, mu)
            self.set_border(v, w)
        self.a_v = self.slope(X, lam, mu)
        u0 = np.concatenate([X, [lam, mu]])
        e_mu = np.zeros(self.n + 2)
        e_mu[-1] = 1.0
        u, ok, _ = self.newton(u0, e_mu, mu)
        if not ok:
            names = self.col.problem.param_names
            raise RuntimeError(f"Newton on the branch-point system failed at the start "
                               f"({names[self.k_lam]} = {lam}, {names[self.k_mu]} = {mu}, "
                               f"β = {self.beta:.3g})")
        pt = self.point(u, e_mu)
        if pt.t[-1] * direction < 0:
            pt.t = -pt.t
        return pt


def follow_branch(rs: "RodStatics", bp: "Point", p: NDArray, lam_param: str, mu_param: str, to: float,
                  curve: int = 0, settings: CurveSettings | None = None,
                  progress: Callable[[str], None] | None = None) -> FoldCurve:
    """The branch-point curve through a located simple branch point ``bp`` of a branch in ``lam_param``
    at the other parameters ``p``, continued in ``mu_param`` to ``to`` (radians for the crease angle).
    ValueError for a point of multiplicity > 1 or one that was not located."""
    k = int(bp.info.get("multiplicity", 1))
    if k != 1 or not bp.info.get("located", True):
        raise ValueError(f"branch point at {lam_param} = {bp.lam}: only located simple branch points are "
                         f"followed (multiplicity {k}, located {bp.info.get('located', True)})")
    bs = rod_fold_system(rs, p, lam_param, mu_param, settings, progress, system=BranchSystem)
    phi = rs.continuer(lam_param, p).switch_direction(bp)
    mu0 = float(p[bs.k_mu])
    start = bs.start(bp.X, bp.lam, mu0, phi[:-1], np.sign(to - mu0) or 1.0)
    return bs.run(start, to, curve)
