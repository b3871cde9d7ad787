"""Pseudo-arclength continuation with step control, fold and branch-point detection, branch switching.

u = (X, λ) with X the collocation unknowns and λ one parameter. Tangent and corrector use the weighted
inner product ⟨u, v⟩ = Σ w_i u_i v_i + u_λ v_λ (w from the problem's variable scales, averaged over the
collocation points, so ‖·‖ is an RMS over the rod). A step predicts along the parabola through the
previous point tangent to t0 at u0 (u0 + ds t0 + ½ds² c; u0 + ds t0 on a branch's first step) and
corrects (a chord iteration on ordinary steps and in the fold locator, whose trials then take one
Newton correction factorized at the chord's point; Newton where a branch point is located) on

    G(X, λ) = 0,     ⟨t0, u − u0⟩ − ds = 0,

whose bordered Jacobian A = [[G_X, G_λ], [w t0ᵀ, t0_λ]] is factorized by condensation (``statics.condensed``:
stage unknowns per interval, then segments of the mesh, then a small dense LU). The new tangent solves
A t = (0, 1) at the new point, so ⟨t0, t⟩ > 0 and sign det A (from the LU factors) is a consistent
orientation along the branch: it changes sign at a simple branch point and not at a fold (Keller);
det A is the exact product of the condensation's factors.
A fold is a sign change of t_λ; both are located by the Illinois (regula-falsi) method on the step length
from the last point before them. At a located branch point the second null vector φ of [G_X, G_λ]
(⟨φ, t⟩ = 0) is the inverse-iteration null vector of A, and the new branch starts along ±φ.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from statics.collocation import Collocation
from statics.condensed import CondensedLU
from statics.stability import end_crossings, window


@dataclass
class Point:
    """One converged equilibrium on a branch: X the collocation unknowns, lam the parameter value,
    t the unit tangent (len(X)+1,), det_sign the sign of the bordered determinant, info the analysis
    (energy, μ, stability …) attached by the caller's ``analyse``."""

    X: NDArray
    lam: float
    t: NDArray
    det_sign: float
    info: dict = field(default_factory=dict)


@dataclass
class Special:
    """A fold ("fold") or branch point ("branch") located between points[index−1] and points[index] of
    its branch (the located point itself is ``point``); ``multiplicity`` is the number of modes that go
    critical there (1 at a fold or simple branch point, 2 at a double branch point of a symmetric
    state, where two conjugate points reach s = l together and det A keeps its sign)."""

    kind: str
    index: int
    point: Point
    multiplicity: int = 1


@dataclass
class Branch:
    """An ordered list of points of one solution branch in parameter ``param``."""

    name: str
    param: str
    points: list[Point] = field(default_factory=list)
    specials: list[Special] = field(default_factory=list)
    stop_reason: str = ""


@dataclass
class Settings:
    ds: float = 0.02
    ds_min: float = 1e-7
    ds_max: float = 0.2
    dlam_max: float = 0.1
    max_steps: int = 400
    newton_tol: float = 1e-10
    max_newton: int = 8
    max_turn: float = 0.3
    max_correction: float = 0.3
    locate_tol: float = 1e-9
    ds_detect: float = 1e-5
    locate_iter: int = 40
    multiple_tol: float = 1e-4


CHORD_REFACTOR = 0.2  # chord contraction above which the corrector refactorizes at its iterate
CHORD_MARGIN = 1e-2  # the chord stops when its predicted error is this fraction of newton_tol
TURN_AIM = 0.7  # the next step aims at this fraction of max_turn, from the last step's turn per length
DET_DROP = 2.0  # a fall of log|det| of A's mesh system (``CondensedLU.mesh_logdet``) by more than this
#                (or a sign change of det A) refactorizes at the point


def adapt_step(ds: float, newton_iterations: int, ds_max: float) -> float:
    """The next pseudo-arclength step after a corrector that took ``newton_iterations``: longer after an
    easy step (×1.6 for ≤ 2, ×1.25 for 3, capped at ds_max), shorter after a hard one (×0.7 for ≥ 6)."""
    if newton_iterations <= 2:
        return min(ds * 1.6, ds_max)
    if newton_iterations <= 3:
        return min(ds * 1.25, ds_max)
    return ds * 0.7 if newton_iterations >= 6 else ds


class Continuer:
    """Continuation of ``col``'s problem in parameter index ``k`` about base parameters ``p``."""

    def __init__(self, col: Collocation, p: NDArray, k: int, scales: NDArray,
                 settings: Settings | None = None,
                 analyse: Callable[["Continuer", NDArray, float], dict] | None = None,
                 progress: Callable[[str], None] | None = None,
                 analyse_after: Callable[["Continuer", NDArray, float, dict], dict] | None = None):
        self.col = col
        self.p = np.asarray(p, dtype=float).copy()
        self.k = k
        self.set = settings or Settings()
        self.analyse = analyse
        self.analyse_after = analyse_after
        self.progress = progress
        w_node = 1.0 / np.asarray(scales, dtype=float) ** 2
        nX = col.size
        W = np.empty(nX + 1)
        npts = col.N * (col.m + 1) + 1
        y_w = np.tile(w_node, col.N * (col.m + 1) + 1) / npts
        W[:y_w.size] = y_w
        W[y_w.size:nX] = 1.0
        W[nX] = 1.0
        self.W = W

    # ---- algebra ------------------------------------------------------------------------------
    def params(self, lam: float) -> NDArray:
        p = self.p.copy()
        p[self.k] = lam
        return p

    def G(self, u: NDArray) -> NDArray:
        return self.col.residual(u[:-1], self.params(u[-1]))

    def factor(self, u: NDArray, row: NDArray, rhs: NDArray | None = None) -> CondensedLU:
        """Factors of the bordered matrix A = [[G_X, G_λ], [rowᵀ]] at u (``rhs`` solved with them)."""
        p = self.params(u[-1])
        g = self.col.param_derivative(u[:-1], p, self.k)
        return self.col.factorize(u[:-1], p, border=(g, row[:-1], float(row[-1])), rhs=rhs)

    def dot(self, a: NDArray, b: NDArray) -> float:
        return float(np.sum(self.W * a * b))

    def normalize(self, t: NDArray) -> NDArray:
        return t / math.sqrt(self.dot(t, t))

    def tangent(self, u: NDArray, t_prev: NDArray) -> tuple[NDArray, float]:
        lu = self.factor(u, self.W * t_prev)
        rhs = np.zeros(u.size)
        rhs[-1] = 1.0
        t = self.normalize(lu.solve(rhs))
        return t, lu.det_sign()

    def correct(self, u0: NDArray, t0: NDArray, ds: float, u_guess: NDArray | None = None,
                strict: bool = True, lu: CondensedLU | None = None) -> tuple[NDArray, bool, int]:
        """Newton on (G, arclength) from ``u_guess`` (default the tangent predictor u0 + ds t0); the
        factors used last are kept in ``self.last_lu``.

        With ``strict`` (the branch-point locators) every iteration factorizes at its iterate,
        and it is converged when the last correction is below ``newton_tol`` (relative): the kept factors are those
        of a point within that tolerance. Without it (ordinary steps) it is a chord iteration: the bordered
        matrix is factorized once, at the predictor, and every further correction is a residual and a
        solve with those factors (about a fifth of a factorization); it contracts at a rate θ of the
        order of the predictor's error, stops when θ predicts the remaining error θ|Δu|/(1 − θ) below
        ``CHORD_MARGIN`` times the tolerance (a Newton step that meets the tolerance is, by its
        quadratic convergence, far inside it; the chord's margin keeps its points as accurate), and
        refactorizes at the iterate where θ ≥
        ``CHORD_REFACTOR`` (a chord solve costs about a fifth of a factorization, so a slower contraction
        is cheaper to restart than to iterate out). The
        kept factors are then those of the predictor, within the predictor's error of the solution:
        good for the next tangent and the det sign, not for locating a special point. ``lu``: the
        chord's first factors (those of a nearby point with the border row W t0) instead of a
        factorization at the guess."""
        u = (u0 + ds * t0) if u_guess is None else u_guess.copy()
        row = self.W * t0
        self.last_lu = None
        tol = self.set.newton_tol
        prev = math.inf
        floor = CHORD_MARGIN * tol * (1.0 + np.max(np.abs(u))) if lu is not None else 0.0
        for it in range(1, self.set.max_newton + 1):
            r = np.concatenate([self.G(u), [self.dot(t0, u - u0) - ds]])
            if strict or lu is None:
                lu = self.factor(u, row, rhs=-r)
                du = lu.x
            else:
                du = lu.solve(-r)
            u += du
            if not np.all(np.isfinite(u)):
                return u, False, it
            scale = 1.0 + np.max(np.abs(u))
            size = float(np.max(np.abs(du)))
            theta = size / prev
            # the chord's error after this correction: ≈ θ|Δu|/(1 − θ); from given factors (a locator's
            # trial next to a solution) a correction already below the chord's margin ends it too (a
            # guess within rounding of the solution, where θ is noise)
            if (size < tol * scale if strict else size < floor or
                    it > 1 and theta < 0.5 and theta * size < CHORD_MARGIN * (1.0 - theta) * tol * scale):
                # the residual where the last correction started (the chord's: one residual fewer a
                # step; its correction is below the tolerance, so the point's residual is below it too)
                res = np.max(np.abs(self.G(u) if strict else r[:-1]))
                self.last_lu = lu
                return u, bool(res < 1e-8 * scale), it
            if theta >= CHORD_REFACTOR:
                lu = None
            prev = size
        return u, False, self.set.max_newton

    def correct_at(self, u0: NDArray, t0: NDArray, ds: float, u_guess: NDArray, lu: CondensedLU | None
                   ) -> tuple[NDArray, bool, int]:
        """The fold locator's corrector: the chord from ``lu`` (factors of a nearby point with
        the border row W t0, as ``correct``), then one Newton correction factorized at the chord's
        point, whose factors are kept in ``self.last_lu``: those of a point within the chord's stop
        (``CHORD_MARGIN`` times the tolerance) of the solution, where the strict corrector keeps those of
        its last iterate, within the tolerance. One factorization a trial where the strict corrector
        takes one per iteration; the chord refactorizes by itself where ``lu`` is too far away."""
        u, ok, it = self.correct(u0, t0, ds, u_guess, strict=False, lu=lu)
        if not ok:
            return u, False, it
        r = np.concatenate([self.G(u), [self.dot(t0, u - u0) - ds]])
        lu = self.factor(u, self.W * t0, rhs=-r)
        u = u + lu.x
        self.last_lu = lu
        ok = bool(np.all(np.isfinite(u))
                  and np.max(np.abs(lu.x)) < self.set.newton_tol * (1.0 + np.max(np.abs(u))))
        return u, ok, it + 1

    def solve_fixed(self, u_guess: NDArray) -> tuple[NDArray, bool]:
        X, ok, _ = self.col.newton(u_guess[:-1], self.params(u_guess[-1]), tol=self.set.newton_tol)
        return np.concatenate([X, [u_guess[-1]]]), ok

    def fixed_point(self, u_guess: NDArray, t_prev: NDArray, max_iter: int = 30) -> Point | None:
        """Newton at fixed λ (the stop of ``Collocation.newton``) on the matrix bordered by the row e_λ,
        whose factors then give the point's tangent as well: A_e t = e_λ is G_X t_X + G_λ t_λ = 0 with
        t_λ = 1, oriented along ``t_prev``. Its det sign in the convention of ``tangent`` (the border
        row W t) is sign det A_e · sign t_λ: det of a matrix bordered by the row c is cᵀφ κ for the null
        vector φ of [G_X, G_λ] and a κ that does not depend on c, and with φ the raw solution (φ_λ = 1)
        cᵀφ has the sign of t_λ for c = W t. None where Newton fails. The factors are those of the last
        iterate before the stop (within ``newton_tol`` of the point)."""
        u = u_guess.copy()
        e = np.zeros(u.size)
        e[-1] = 1.0
        tol = self.set.newton_tol
        for _ in range(max_iter):
            r = self.G(u)
            lu = self.factor(u, e, rhs=-np.concatenate([r, [0.0]]))
            du = lu.x
            u[:-1] += du[:-1]
            if not np.all(np.isfinite(u)):
                return None
            if np.max(np.abs(du[:-1])) < tol * (1.0 + np.max(np.abs(u[:-1]))) and np.max(np.abs(r)) < 1e-6:
                if not np.max(np.abs(self.G(u))) < 1e-8:
                    return None
                t = self.normalize(lu.solve(e))
                sign = 1.0 if self.dot(t, t_prev) >= 0.0 else -1.0
                return Point(u[:-1].copy(), float(u[-1]), sign * t, lu.det_sign() * sign, {})
        return None

    def make_point(self, u: NDArray, t_prev: NDArray, lu: CondensedLU | None = None,
                   analyse: bool = True) -> Point:
        """The point at u with its tangent and det sign (from ``lu`` when given: the factors the corrector
        used last, at its predictor or a later iterate, with the border row of the step) and, if
        ``analyse``, its analysis."""
        if lu is None:
            t, sgn = self.tangent(u, t_prev)
        else:
            rhs = np.zeros(u.size)
            rhs[-1] = 1.0
            t, sgn = self.normalize(lu.solve(rhs)), lu.det_sign()
        pt = Point(u[:-1].copy(), float(u[-1]), t, sgn, {})
        if analyse:
            self.attach(pt)
        return pt

    def attach(self, pt: Point, prev: Point | None = None) -> None:
        """Run the caller's analysis on ``pt`` (energy, stability …) into ``pt.info``; where ``pt`` is
        one regular step from ``prev`` (a point of the branch with its analysis, not a branch point
        itself, det A and t_λ of the same sign at both), ``analyse_after`` if the caller gave one (an
        analysis that may reuse prev's)."""
        if not self.analyse:
            return
        if (prev is not None and self.analyse_after is not None and not prev.info.get("critical")
                and prev.det_sign == pt.det_sign and np.sign(prev.t[-1]) == np.sign(pt.t[-1])):
            pt.info.update(self.analyse_after(self, pt.X, pt.lam, prev.info))
        else:
            pt.info.update(self.analyse(self, pt.X, pt.lam))

    def predictor(self, u0: NDArray, t0: NDArray, ds: float, prev: NDArray | None) -> NDArray:
        """u0 + ds t0, plus the curvature term ½ ds² c of the parabola through the previous point
        ``prev`` tangent to t0 at u0 when there is one (error O(ds³) instead of O(ds²))."""
        guess = u0 + ds * t0
        if prev is None:
            return guess
        back = prev - u0
        d = math.sqrt(self.dot(back, back))
        if d == 0.0:
            return guess
        # prev = u0 − d t0 + ½ d² c on the parabola (to second order; d its arclength from u0)
        c = 2.0 * (back + d * t0) / (d * d)
        return guess + 0.5 * ds * ds * c

    # ---- the continuation loop ------------------------------------------------------------------
    def run(self, start: Point, name: str, param: str, to: float | None = None,
            lam_bounds: tuple[float, float] = (-math.inf, math.inf), ds: float | None = None,
            max_steps: int | None = None, locate: bool = True, stop_after: int | None = None,
            stop: Callable[[Branch], bool] | None = None) -> Branch:
        """Continue from ``start`` along start.t until λ reaches ``to`` (landing exactly on it), leaves
        ``lam_bounds``, ``max_steps`` points are computed, ``stop_after`` special points are found, or
        ``stop(branch)``, asked after each point is appended, is true (stop reason "stopped")."""
        st = self.set
        br = Branch(name, param, [start])
        ds = ds or st.ds
        n_max = max_steps or st.max_steps
        cur = start
        logdet_cur = -math.inf  # log|det| of A's mesh system at cur, from the factors its det sign came from
        #                         (none at the start)
        prev = None  # the point before cur on this branch (for the curvature of the predictor)
        while len(br.points) < n_max:
            u0 = np.concatenate([cur.X, [cur.lam]])
            # step-length control: limit the parameter change per step
            if abs(cur.t[-1]) * ds > st.dlam_max:
                ds = st.dlam_max / abs(cur.t[-1])
            u, ok, it = self.correct(u0, cur.t, ds, self.predictor(u0, cur.t, ds, prev), strict=False)
            if ok:
                # reject a corrector that wandered far from the predictor (a jump between branches)
                d = u - (u0 + ds * cur.t)
                ok = math.sqrt(self.dot(d, d)) < st.max_correction * ds
            if ok:
                lu = self.last_lu
                sign, logdet = lu.det_sign(), lu.mesh_logdet()
                if sign != cur.det_sign or logdet < logdet_cur - DET_DROP:
                    # det A may vanish between the predictor (where the chord's factors are) and the
                    # point: its sign at the point itself
                    lu = self.factor(u, self.W * cur.t)
                    logdet = lu.mesh_logdet()
                new = self.make_point(u, cur.t, lu, analyse=False)
                cosang = self.dot(new.t, cur.t)
                turn = math.acos(max(-1.0, min(1.0, cosang)))
                ok = turn < st.max_turn
            events: list[Special] | None = []
            if ok:
                self.attach(new, cur)
                events = self._step_events(cur, new, ds)
                ok = events is not None
            if not ok:
                ds *= 0.5
                if ds < st.ds_min:
                    br.stop_reason = "step too small"
                    break
                continue
            # target reached?
            if to is not None and (cur.lam - to) * (new.lam - to) <= 0 and new.lam != cur.lam:
                w = (to - cur.lam) / (new.lam - cur.lam)
                guess = (1 - w) * u0 + w * u
                guess[-1] = to
                landed = self.fixed_point(guess, cur.t)  # its factors give the tangent and det sign too
                inside = [e for e in events if (e.point.lam - cur.lam) * (e.point.lam - to) <= 0]
                if landed is not None:
                    new = landed
                    self.attach(new)
                    if len(inside) < len(events):
                        # an unlocated point sits at the full step's end, past the target: look again
                        inside = self._step_events(cur, new, ds * w) or inside
                self._detect(br, cur, new, ds * w, locate)
                self._record(br, inside)
                br.points.append(new)
                br.stop_reason = "target"
                break
            if not cur.info.get("critical"):  # the orientation at a branch point itself is undefined
                self._detect(br, cur, new, ds, locate, lu)
            self._record(br, events)
            br.points.append(new)
            prev = None if cur.info.get("critical") else u0
            cur, logdet_cur = new, logdet
            if stop_after is not None and len(br.specials) >= stop_after:
                br.stop_reason = "special"
                break
            if stop is not None and stop(br):
                br.stop_reason = "stopped"
                break
            on_point = getattr(self.progress, "point", None)  # a progress bar (studies.progress)
            if on_point is not None:
                on_point(name, param, cur.lam, len(br.points), len(br.specials))
            elif self.progress and len(br.points) % 10 == 0:
                self.progress(f"{name}: {len(br.points)} points, {param} = {cur.lam:.6g}, ds = {ds:.3g}")
            if not (lam_bounds[0] <= cur.lam <= lam_bounds[1]):
                br.stop_reason = "bounds"
                break
            # a chord corrector takes one correction more than Newton; the tangent turns about in
            # proportion to the step, so the next one aims below max_turn
            aim = ds * TURN_AIM * st.max_turn / turn if turn > 0.0 else math.inf
            ds = min(adapt_step(ds, it - 1, st.ds_max), aim)
        else:
            br.stop_reason = "max steps"
        return br

    def _step_events(self, a: Point, b: Point, ds: float) -> list[Special] | None:
        """Check that the step a → b holds no critical point that the determinant and tangent tests miss;
        None when it must be halved, else the multiple branch points located in it (Specials with
        index unset, ascending in arclength; usually none).

        The conjugate-point index (when the analysis gives it) changes by one at a simple fold or branch
        point. A change by k ≥ 2 with neither test firing is a multiple critical point when k of the
        signed singular values ς of P(l) cross zero in the step in the direction of the change (each
        crossing moves one conjugate point through s = l) and their zeros, located by regula falsi,
        coincide to ``multiple_tol`` in the parameter: two modes going critical at once, as the
        degenerate mode pairs of an n_c-fold symmetric state do; det A keeps its sign there. Any other
        unexplained change (zeros apart: separate points in one step; ς not crossing as the index says)
        halves the step, down to ``ds_detect``. A count with backward crossings (conjugate points closer
        than the mesh resolves) is accepted as it is: halving the step in λ cannot settle it."""
        ia, ib = a.info.get("index"), b.info.get("index")
        if ia is None or ib is None or a.info.get("critical") or ds < self.set.ds_detect:
            return []
        fired = a.det_sign != b.det_sign or np.sign(a.t[-1]) != np.sign(b.t[-1])
        d = ib - ia
        if abs(d) <= (1 if fired else 0):
            return []
        if a.info.get("backward") or b.info.get("backward"):
            return []
        if fired or "sigma_end" not in a.info or "sigma_end" not in b.info:
            return None
        ends = end_crossings(np.asarray(a.info["sigma_end"]), np.asarray(b.info["sigma_end"]))
        if ends is None:
            return None
        w, positions, direction = ends
        if len(positions) != abs(d) or direction * d < 0:
            return None
        return self._locate_crossings(a, b, ds, w, positions)

    def _locate_crossings(self, a: Point, b: Point, ds: float, w: float, positions: list[int]
                          ) -> list[Special] | None:
        """The zeros of the crossing ς(l) (``window(ς(l), w)[k]`` for k in ``positions``) on the step
        length σ ∈ (0, ds), each trial a corrector from the nearest solution found so far followed by the
        caller's analysis. First the zero of their mean (smooth through a double zero, where the sorted ς
        themselves have a kink), then each one's own zero, extrapolated from the two nearest trials on one
        side. Zeros within ``multiple_tol`` in λ are one branch point of that multiplicity, located at the
        zero of their mean, with ``split`` the spread of the zeros; None when a zero stands apart (the
        step is halved). The point is the zero of the straight line through the mean at the final
        bracket's two ends, on the chord between their solutions (error of the order of the bracket
        squared: the ς are smooth through a double zero). A trial that fails once the bracket is below
        10⁻² ds, or the trial lies within 10⁻⁴ ds of an end, ends the iteration on that bracket: the
        corrector converges only linearly near the point and fails within about 10⁻⁵ of the n_c = 5
        folded double point, 10⁻⁸ of the n_c = 6 one at refine = 1. Where one fails earlier the point
        is not located: the step is halved (None), so that the trials start nearer the point (the
        three-crease loop's flower under +κ20a at steps of up to 0.2 in λ left its double point 2.4002
        unlocated at 2.4100), and below twice ``ds_detect`` it is recorded at b, unlocated."""
        ua, ub = np.concatenate([a.X, [a.lam]]), np.concatenate([b.X, [b.lam]])
        wa = window(np.asarray(a.info["sigma_end"]), w)
        evals = [(0.0, ua, wa), (ds, ub, window(np.asarray(b.info["sigma_end"]), w))]
        tol = self.set.locate_tol * max(ds, 1e-12)

        def trial(x: float, lo: tuple, hi: tuple) -> tuple[float, NDArray, NDArray]:
            """The primary branch at σ = x, from the chord between the bracket ends lo and hi (a corrector
            that lands on a bifurcating branch, whose λ leaves the chord's, is refused)."""
            f = (x - lo[0]) / (hi[0] - lo[0])
            guess = (1.0 - f) * lo[1] + f * hi[1]
            saved = self.set.max_newton
            self.set.max_newton = max(saved, 25)  # Newton is only linear right at a branch point
            try:
                u, ok, _ = self.correct(ua, a.t, x, guess)
            finally:
                self.set.max_newton = saved
            if not ok or abs(u[-1] - guess[-1]) > 0.1 * abs(hi[1][-1] - lo[1][-1]):
                raise RuntimeError("corrector failed or left the branch while locating a multiple point")
            win = window(np.asarray(self.analyse(self, u[:-1], u[-1])["sigma_end"]), w)
            if win.size != wa.size:
                raise RuntimeError("a signed singular value left the window while locating")
            evals.append((x, u, win))
            return evals[-1]

        def zero(f: Callable[[NDArray], float]) -> tuple[float, NDArray, NDArray]:
            s0 = np.sign(f(wa))
            lo = max((e for e in evals if np.sign(f(e[2])) == s0), key=lambda e: e[0])
            hi = min((e for e in evals if e[0] > lo[0] and np.sign(f(e[2])) != s0), key=lambda e: e[0])
            flo, fhi = f(lo[2]), f(hi[2])
            side = 0
            for _ in range(self.set.locate_iter):
                if hi[0] - lo[0] < tol:
                    break
                x = hi[0] - fhi * (hi[0] - lo[0]) / (fhi - flo)
                if not lo[0] < x < hi[0]:
                    x = 0.5 * (lo[0] + hi[0])
                try:
                    e = trial(x, lo, hi)
                except RuntimeError:
                    if hi[0] - lo[0] < 1e-2 * ds or min(x - lo[0], hi[0] - x) < 1e-4 * ds:
                        break  # Newton is only linear right at the point: keep the bracket so far
                    raise
                fx = f(e[2])
                if fx == 0.0:
                    return e
                if np.sign(fx) == s0:
                    lo, flo = e, fx
                    if side == -1:
                        fhi *= 0.5
                    side = -1
                else:
                    hi, fhi = e, fx
                    if side == 1:
                        flo *= 0.5
                    side = 1
            # the zero of the straight line through f at the bracket's ends, on the chord between their
            # solutions: f is smooth through the point, so its error is of the order of the bracket²
            w = f(lo[2]) / (f(lo[2]) - f(hi[2]))
            return (lo[0] + w * (hi[0] - lo[0]), (1.0 - w) * lo[1] + w * hi[1], (1.0 - w) * lo[2] + w * hi[2])

        try:
            if len(positions) == 1:
                return None  # a simple point that det A missed (it flipped twice): halve
            mid = zero(lambda win: float(np.mean(win[positions])))
        except (RuntimeError, ValueError):
            if 0.5 * ds >= self.set.ds_detect:
                return None  # halve: on a shorter step the corrector's trials start nearer the point
            pt = Point(b.X, b.lam, b.t, b.det_sign, dict(b.info, located=False, multiplicity=len(positions)))
            return [Special("branch", -1, pt, len(positions))]
        # each ς's own zero, extrapolated linearly from the two nearest trials on one side of the point
        # (the sorted ς swap order where they cross with different slopes, so a line through trials on
        # either side would pair them wrongly): the spread of these is the split of the pair
        below = sorted((e for e in evals if e[1][-1] < mid[1][-1]), key=lambda e: mid[1][-1] - e[1][-1])
        above = sorted((e for e in evals if e[1][-1] > mid[1][-1]), key=lambda e: e[1][-1] - mid[1][-1])
        sides = [side[:2] for side in (below, above) if len(side) >= 2]
        if not sides or not below or not above:
            return None
        near, far = min(sides, key=lambda pair: abs(pair[1][1][-1] - mid[1][-1]))
        slopes = (far[2][positions] - near[2][positions]) / (far[1][-1] - near[1][-1])
        # a ς that is exactly 0 at the nearer trial (PᵀP's eigenvalue clipped at 0: ς below ~10⁻⁸ is at
        # rounding level there) has its zero there, whatever its slope (which may be 0 too)
        with np.errstate(divide="ignore", invalid="ignore"):
            zeros = np.where(near[2][positions] == 0.0, near[1][-1],
                             near[1][-1] - near[2][positions] / slopes)
        split = float(np.max(zeros) - np.min(zeros))
        if not split <= self.set.multiple_tol:
            return None
        pt = self.make_point(mid[1], a.t)
        pt.t = self.normalize(a.t + b.t)  # the bordered matrix is singular here (see _detect)
        pt.info.update(located=True, multiplicity=len(positions), split=split,
                       bracket=float(above[0][1][-1] - below[0][1][-1]))
        return [Special("branch", -1, pt, len(positions))]

    @staticmethod
    def _record(br: Branch, events: list[Special]) -> None:
        """Append the multiple branch points located in the step to the point about to be appended."""
        for e in events:
            e.index = len(br.points)
            br.specials.append(e)

    def _detect(self, br: Branch, a: Point, b: Point, ds: float, locate: bool,
                lu: CondensedLU | None = None) -> None:
        """Locate the fold or branch point between a and b, the step of length ds from a along a.t
        (``lu``: the step's factors, with its border row W a.t, where the caller has them)."""
        ua = np.concatenate([a.X, [a.lam]])
        kind = None
        if a.det_sign != b.det_sign:
            kind = "branch"
        elif np.sign(a.t[-1]) != np.sign(b.t[-1]) and a.t[-1] != 0.0:
            kind = "fold"
        if kind is None:
            return
        sp_pt = b
        if locate:
            try:
                sp_pt = self._locate(ua, a, np.concatenate([b.X, [b.lam]]), ds, kind, lu, float(b.t[-1]))
            except (RuntimeError, ValueError, ZeroDivisionError):
                sp_pt = Point(b.X, b.lam, b.t, b.det_sign, dict(b.info, located=False))
        if kind == "branch":
            # the bordered matrix is singular at the branch point, so a tangent solved there is
            # dominated by the other null direction: use the mean of the regular neighbours'
            sp_pt.t = self.normalize(a.t + b.t)
        br.specials.append(Special(kind, len(br.points), sp_pt))

    def _locate(self, ua: NDArray, a: Point, ub: NDArray, ds: float, kind: str,
                lu_b: CondensedLU | None = None, b_t_lam: float = 0.0) -> Point:
        """Illinois iteration on the step length σ ∈ (0, ds) for t_λ = 0 (fold) or det A = 0 (branch).
        Every corrector starts from the nearest solution found so far (ua at σ = 0, ub at σ = ds, then
        the trials), moved along a.t onto the trial's hyperplane. A fold's trial is ``correct_at`` from
        the factors of the nearest trial (or the step's, ``lu_b``), so that t_λ is that of a point within
        the chord's stop of the solution, and its bracket starts from t_λ at a and b as the step gave
        them (``b_t_lam``: their signs detected it). A branch point's trial is strict Newton (next to a
        pitchfork the chord from a neighbour's factors may converge onto a bifurcating branch); its
        bracket starts from trials at 10⁻³ ds and at ds, and where the latter fails it is tried at
        ds(1 ± 10⁻⁴) and ds(1 + 10⁻³), the bracket taking the σ actually solved for.
        Close to a simple branch point Newton may not converge at all (the bordered matrix is singular
        there): a trial that fails is followed by ones that close in from the bracket's farther end,
        halfway there per failure (up to 8 failures), so that the bracket narrows on both sides. A branch
        point is the zero of the straight line through det A at the bracket's two ends, and the point
        there on the chord between their solutions (det A crosses zero linearly: the error is of the
        order of the bracket squared); a fold is the last trial."""
        ref = None
        known = [(0.0, ua, None), (ds, ub, lu_b)]  # (σ, solution, factors of a point next to it)

        def g(sigma: float, shifts: tuple[float, ...] = (0.0, 1e-4, -1e-4, 1e-3)
              ) -> tuple[float, NDArray, float]:
            nonlocal ref
            saved = self.set.max_newton
            self.set.max_newton = max(saved, 25)  # Newton is only linear right at a branch point
            try:
                for shift in shifts:
                    s = sigma * (1.0 + shift)
                    s_near, u_near, _ = min(known, key=lambda q: abs(q[0] - s))
                    guess = u_near + (s - s_near) * a.t
                    if kind == "fold":
                        lu_near = min((q for q in known if q[2] is not None), key=lambda q: abs(q[0] - s),
                                      default=(0.0, None, None))[2]
                        u, ok, _ = self.correct_at(ua, a.t, s, guess, lu_near)
                    else:  # next to a pitchfork the chord from a neighbour's factors may land on a
                        # bifurcating branch (the trials of the κ20a branch point of annulus_1crease_switch
                        # alternate between two, 6·10⁻⁶ apart): Newton from the guess keeps to the primary
                        u, ok, _ = self.correct(ua, a.t, s, guess)
                    if ok:
                        known.append((s, u, self.last_lu if kind == "fold" else None))
                        break
            finally:
                self.set.max_newton = saved
            if not ok:
                raise RuntimeError("corrector failed while locating a special point")
            lu = self.last_lu
            if kind == "fold":
                rhs = np.zeros(u.size)
                rhs[-1] = 1.0
                t = self.normalize(lu.solve(rhs))
                return float(t[-1]), u, s
            sgn, logdet = lu.slogdet()
            if ref is None:
                ref = logdet
            return sgn * math.exp(max(min(logdet - ref, 50.0), -50.0)), u, s

        lo, hi = 0.0, ds
        u_lo = ua
        glo = a.t[-1] if kind == "fold" else a.det_sign * math.exp(0.0)
        if kind == "branch":
            glo, u_lo, lo = g(1e-3 * ds)
            ghi, u_hi, hi = g(hi)
        else:  # t_λ at b as at a: from the step's factors (its sign is what detected the fold)
            ghi, u_hi = b_t_lam, ub
        f_lo, f_hi = glo, ghi  # det A at the bracket's ends (glo, ghi carry the Illinois halvings)
        u_best = u_hi
        side = 0
        converged = exact = False
        tol = self.set.locate_tol * max(ds, 1e-12)
        failed = failures = 0  # consecutive and all failed trials
        for _ in range(self.set.locate_iter):
            if ghi == glo:
                break
            mid = hi - ghi * (hi - lo) / (ghi - glo)
            if not (min(lo, hi) < mid < max(lo, hi)):
                mid = 0.5 * (lo + hi)
            elif kind == "branch" and abs((mid - lo) * (hi - mid)) < tol * ds:
                # the interpolated point's error, ~(σ* − lo)(hi − σ*)/ds, is within the tolerance: stop
                # (the trials that remain sit next to the singular point, where Newton fails slowly)
                converged = True
                break
            for _ in range(failed):  # after failures next to the zero: trials that close in from afar
                mid = 0.5 * (mid + (lo if mid - lo > hi - mid else hi))
            try:
                gm, um, sm = g(mid, (0.0,))
            except RuntimeError:
                failed += 1
                failures += 1
                if failures > 8:
                    break  # keep the best bracket so far
                continue
            failed = 0
            u_best = um
            if gm == 0.0:
                exact = converged = True
                break
            if abs(hi - lo) < tol:
                converged = True
                break
            if np.sign(gm) == np.sign(ghi):
                hi, ghi, f_hi, u_hi = sm, gm, gm, um
                if side == 1:
                    glo *= 0.5
                side = 1
            else:
                lo, glo, f_lo, u_lo = sm, gm, gm, um
                if side == -1:
                    ghi *= 0.5
                side = -1
            if abs(hi - lo) < tol:
                converged = True
                break
        if kind == "branch" and not exact and np.sign(f_lo) != np.sign(f_hi):
            w = f_lo / (f_lo - f_hi)
            u_best = u_lo + w * (u_hi - u_lo)
        # the factors of the trial that gave u_best (none for the interpolated branch point)
        lu_best = next((q[2] for q in known[2:] if q[1] is u_best), None)
        pt = self.make_point(u_best, a.t, lu_best)
        pt.info["located"] = bool(converged or abs(hi - lo) < 1e-4 * ds)
        pt.info["bracket"] = float(abs(hi - lo))
        return pt

    # ---- branch switching ---------------------------------------------------------------------
    def switch_direction(self, bp: Point, seed: int = 0) -> NDArray:
        """The second null direction φ of [G_X, G_λ] at a located simple branch point, ⟨φ, t⟩ = 0,
        ‖φ‖ = 1 (inverse iteration with the bordered matrix, which is singular exactly there)."""
        u = np.concatenate([bp.X, [bp.lam]])
        lu = self.factor(u, self.W * bp.t)
        z = np.random.default_rng(seed).standard_normal(u.size)
        for _ in range(4):
            z = self.normalize(lu.solve(z))
        z -= self.dot(z, bp.t) * bp.t
        return self.normalize(z)

    def start_point(self, X: NDArray, lam: float, direction: float = 1.0) -> Point:
        """A converged point at parameter lam (Newton at fixed λ) with tangent along ``direction``."""
        e = np.zeros(X.size + 1)
        e[-1] = direction if direction else 1.0
        pt = self.fixed_point(np.concatenate([X, [lam]]), e)
        if pt is None:
            raise RuntimeError(f"Newton failed at the start point λ = {lam}")
        self.attach(pt)
        return pt

    def switch_directions(self, bp: Point, seed: int = 0) -> list[NDArray]:
        """The k = multiplicity null directions of [G_X, G_λ] at a located double (or higher) branch
        point, each ⟨φ, t⟩ = 0, ‖φ‖ = 1: block inverse iteration with the bordered matrix, then the
        Ritz vectors of its inverse on that span, which separate two modes whose zeros are split by
        the discretization (their near-zero eigenvalues have opposite signs) and are an arbitrary basis
        of the span where the pair is exactly degenerate."""
        k = int(bp.info.get("multiplicity", 1))
        u = np.concatenate([bp.X, [bp.lam]])
        lu = self.factor(u, self.W * bp.t)
        Z = np.random.default_rng(seed).standard_normal((u.size, k))
        for _ in range(4):
            Z = self._orthonormal(np.column_stack([lu.solve(Z[:, j]) for j in range(k)]), bp.t)
        AZ = np.column_stack([lu.solve(Z[:, j]) for j in range(k)])
        C = np.array([[self.dot(Z[:, i], AZ[:, j]) for j in range(k)] for i in range(k)])
        w, V = np.linalg.eig(C)
        V = np.real(V[:, np.argsort(-np.abs(w))])
        return [self.normalize(Z @ V[:, j]) for j in range(k)]

    def _orthonormal(self, Z: NDArray, t: NDArray) -> NDArray:
        """Columns of Z made orthonormal in the weighted product and orthogonal to t (Gram–Schmidt)."""
        out = []
        for j in range(Z.shape[1]):
            z = Z[:, j] - self.dot(Z[:, j], t) * t
            for q in out:
                z = z - self.dot(z, q) * q
            out.append(self.normalize(z))
        return np.column_stack(out)

    def branch_start(self, bp: Point, sign: float = 1.0, seed: int = 0, mode: int | None = None,
                     direction: NDArray | None = None) -> Point:
        """bp with the tangent replaced by ±φ, ready for ``run`` onto the bifurcating branch. At a point
        of multiplicity k, φ is the ``mode``-th of the k directions of ``switch_directions``, and
        ``mode`` (or ``direction``) must be given (without: RuntimeError, as callers that switch at every
        branch point expect at a point where the direction is not unique). ``direction`` (unit,
        ⟨φ, t⟩ = 0) gives φ itself: a symmetry class's direction (``statics.symmetry.classify``)."""
        k = int(bp.info.get("multiplicity", 1))
        if direction is not None:
            phi = sign * np.asarray(direction, dtype=float)
            return Point(bp.X.copy(), bp.lam, phi, self.tangent(np.concatenate([bp.X, [bp.lam]]), phi)[1],
                         dict(bp.info, critical=True))
        if k > 1 and mode is None:
            raise RuntimeError(f"branch point at λ = {bp.lam} has multiplicity {k}: a single switching "
                               f"direction is undefined there (give mode = 0…{k - 1})")
        if not 0 <= (mode or 0) < k:
            raise ValueError(f"mode = {mode}: the branch point at λ = {bp.lam} has {k} switching "
                             f"direction(s), 0 ≤ mode < {k}")
        phi = self.switch_direction(bp, seed) if k == 1 else self.switch_directions(bp, seed)[mode or 0]
        phi = sign * phi
        return Point(bp.X.copy(), bp.lam, phi, self.tangent(np.concatenate([bp.X, [bp.lam]]), phi)[1],
                     dict(bp.info, critical=True))


def switched_branch_name(parent: str, index: int, sign: float, mode_class: int = 0) -> str:
    """The name of the branch switched onto at ``parent``'s branch point ``index`` (0-based) on the side
    of ``sign``: ``"circle:bp0+"``; at a double point the symmetry class ``mode_class`` > 0 (of
    ``statics.symmetry.classify``) adds ``c1``…: ``"folded:bp0c1+"``."""
    return f"{parent}:bp{index}{f'c{mode_class}' if mode_class else ''}{'+' if sign > 0 else '-'}"


def branch_name_parts(name: str) -> tuple[str, list[tuple[int, str] | str]]:
    """(base, steps) of a branch name: a switch step as (branch point index, side "+" or "-", or
    "c1+"… for a double point's further symmetry class), any other step (a route's leg,
    ``"inverted:gamma"``) as its text."""
    base, *steps = name.split(":")
    parts: list[tuple[int, str] | str] = []
    for step in steps:
        m = re.fullmatch(r"bp(\d+)((?:c\d+)?[+-])", step)
        parts.append((int(m.group(1)), m.group(2)) if m else step)
    return base, parts


def stderr_progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def label_violations(br: Branch, key: str = "stable") -> list[str]:
    """Where the stability label of consecutive points changes without a fold or branch point located
    between them (and where one changes across a special point by more than one conjugate point)."""
    at = {sp.index for sp in br.specials}
    out = []
    for i in range(1, len(br.points)):
        a, b = br.points[i - 1].info, br.points[i].info
        if a.get("critical") or b.get("critical"):
            continue  # a branch point itself: det P(l) = 0, the label is undetermined there
        if a.get(key) != b.get(key) and i not in at:
            out.append(f"{br.name}: label changes between {br.points[i - 1].lam} and {br.points[i].lam} "
                       f"with no special point")
        if i in at and "index" in a and abs(a["index"] - b["index"]) > 2:
            out.append(f"{br.name}: index jumps {a['index']} → {b['index']} at {br.points[i].lam}")
    return out
