"""Two-parameter continuation of folds (statics.fold_curves, statics.region): the one-crease switch's
inverted state (n_c = 1, γ = 90°, O_c = 0.7), whose branch in O_c folds near O_c = 1.012.

Checks: the extended system's derivatives (the central difference of G_X is exact for the quadratic rod
equations; the adjoint formula for ∂g/∂X against differences of g), the curve passes through the fold
it started from (first point, and after going away in γ and coming back), an independent one-parameter
run at another γ finds its fold where the curve says, the curve is smooth, and the command line.

Branch points (statics.branch_curves): the inverted state's symmetry-breaking branch point in κ20a
(7.0117 at O_c = 0.7) followed in O_c: the fold system is degenerate there, every point solves the
branch-point system, the curve starts at the one-parameter branch point and comes back to it; slow: the
1e-8 check against the one-parameter branch point on a mirror-symmetric mesh, and an independent
one-parameter run at another O_c."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import copy

import numpy as np
import pytest

from scenarios.loader import load_scene
from statics.branch_curves import BranchSystem, follow_branch
from statics.cache import static_solution
from statics.collocation import Collocation, Mesh, transfer
from statics.continuation import Continuer
from statics.fold_curves import follow_fold, rod_fold_system


@pytest.fixture(scope="module")
def inverted():
    rs, X, p = static_solution(load_scene("annulus_1crease_switch"), "inverted")
    return rs, X, p


@pytest.fixture(scope="module")
def oc_fold(inverted):
    """The first fold of the inverted branch in O_c (γ = 90°) and the parameters there."""
    rs, X, p = inverted
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "inverted", "overcurvature", to=1.2,
                  lam_bounds=(p[0], 1.2), stop_after=1)
    sp = br.specials[0]
    assert sp.kind == "fold" and sp.point.info["located"]
    q = p.copy()
    q[0] = sp.point.lam
    return sp.point, q


@pytest.fixture(scope="module")
def gamma_curve(inverted, oc_fold):
    """The fold curve from γ = 90° down to 70°."""
    rs, _, _ = inverted
    fold, q = oc_fold
    return follow_fold(rs, fold, q, "overcurvature", "crease_angle", math.radians(70.0))


def test_second_derivative_difference_is_exact(inverted):
    """G is quadratic in the unknowns, so the central difference of G_X in a direction does not depend
    on the step (the claim fold_curves' step choice rests on)."""
    rs, X, p = inverted
    v = np.random.default_rng(1).standard_normal(X.size)
    d = [(rs.col.jacobian(X + h * v, p).data - rs.col.jacobian(X - h * v, p).data) / (2 * h)
         for h in (1e-1, 1e-4)]
    assert np.max(np.abs(d[0] - d[1])) < 1e-9 * np.max(np.abs(d[0]))


def test_adjoint_derivative_of_the_test_function(inverted, oc_fold):
    """∂g/∂X · e = −wᵀ G_XX[v, e] against a central difference of g itself (borders fixed)."""
    rs, _, _ = inverted
    fold, q = oc_fold
    fs = rod_fold_system(rs, q, "overcurvature", "crease_angle")
    fs.start(fold.X, fold.lam, q[1], fold.t[:-1], 1.0)
    u = np.concatenate([fold.X, [fold.lam, q[1]]])
    row = np.zeros(u.size)
    row[-1] = 1.0
    _, _, v, w, solve = fs._linear(u, row)
    e = np.random.default_rng(2).standard_normal(fold.X.size)
    e /= math.sqrt(float(np.sum(fs.W[:-2] * e * e)))  # unit in the continuation's norm
    h = 1e-5
    dg = (fs.test(fold.X + h * e, fold.lam, q[1])[0] - fs.test(fold.X - h * e, fold.lam, q[1])[0]) / (2 * h)
    col = rs.col
    D = (col.jacobian(fold.X + h * v, q).data - col.jacobian(fold.X - h * v, q).data) / (2 * h)
    J = col.jacobian(fold.X, q).copy()
    J.data = D
    adjoint = -float(w @ (J @ e))
    assert abs(dg - adjoint) < 1e-6 * abs(dg)


def test_curve_passes_through_its_fold(inverted, oc_fold, gamma_curve):
    fold, q = oc_fold
    first = gamma_curve.points[0]
    assert first.mu == q[1]
    assert abs(first.lam - fold.lam) < 1e-8
    assert gamma_curve.stop_reason == "target"
    assert abs(math.degrees(gamma_curve.points[-1].mu) - 70.0) < 1e-12


def test_away_and_back(inverted, oc_fold):
    """Continued to γ = 96° and back to 90°, the curve returns to the one-parameter fold."""
    rs, _, _ = inverted
    fold, q = oc_fold
    fs = rod_fold_system(rs, q, "overcurvature", "crease_angle")
    start = fs.start(fold.X, fold.lam, q[1], fold.t[:-1], 1.0)
    away = fs.run(start, math.radians(96.0))
    assert away.stop_reason == "target" and len(away.points) > 2
    end = away.points[-1]
    end.t = -end.t
    back = fs.run(end, q[1])
    assert back.stop_reason == "target"
    assert back.points[-1].mu == q[1]
    assert abs(back.points[-1].lam - fold.lam) < 1e-8
    assert abs(away.points[-1].lam - fold.lam) > 1e-4  # it did go somewhere


def test_independent_fold_at_another_angle(inverted, gamma_curve):
    """At γ = 70°: the inverted state continued in γ from 90° to 70° (O_c = 0.7), then in O_c, folds at
    the curve's O_c."""
    rs, X, p = inverted
    c = rs.continuer("crease_angle", p)
    br = c.run(c.start_point(X, p[1], -1.0), "inverted:gamma", "crease_angle", to=math.radians(70.0))
    assert br.stop_reason == "target"
    end = br.points[-1]
    q = p.copy()
    q[1] = end.lam
    c2 = rs.continuer("overcurvature", q)
    b2 = c2.run(c2.start_point(end.X, q[0], 1.0), "inverted", "overcurvature", to=1.2,
                lam_bounds=(q[0], 1.2), stop_after=1)
    folds = [s for s in b2.specials if s.kind == "fold"]
    assert folds, b2.stop_reason
    assert abs(folds[0].point.lam - gamma_curve.points[-1].lam) < 1e-6


def test_curve_is_smooth(gamma_curve):
    """Between neighbours, Δλ is the trapezoid of the end slopes dλ/dμ = t_λ / t_μ (a jump to another
    branch of solutions, or a missed turn, breaks this), and the step caps hold."""
    pts = gamma_curve.points
    assert len(pts) >= 5
    for a, b in zip(pts[:-1], pts[1:]):
        dmu, dlam = b.mu - a.mu, b.lam - a.lam
        assert dmu < 0  # monotone in γ here
        trap = 0.5 * dmu * (a.t[-2] / a.t[-1] + b.t[-2] / b.t[-1])
        assert abs(dlam - trap) < 0.02 * abs(dlam) + 1e-9
        assert abs(dmu) <= 0.05 * max(1.0, abs(a.mu)) + 1e-12
        assert abs(b.g) < 1e-10


# ---- branch points (statics.branch_curves) ----------------------------------------------------------

@pytest.fixture(scope="module")
def kappa_bp(inverted):
    """The inverted state's first branch point in κ20a at O_c = 0.7 (κ20a ≈ 7.0117, the symmetry-
    breaking loss of stability before the fold at 7.0700): Newton at fixed κ20a up to 6.95, then the
    continuation (without the stability analysis) locates it."""
    return one_parameter_branch_point(*inverted)


def one_parameter_branch_point(rs, X, p, lams=(2.0, 4.0, 5.5, 6.5, 6.95)):
    """(the first branch point of the inverted state in κ20a from X at p, p there): Newton at fixed κ20a
    through ``lams``, then the continuation without the stability analysis."""
    q = p.copy()
    for lam in lams:
        q[2] = lam
        X, ok, _ = rs.col.newton(X, q)
        assert ok
    cont = Continuer(rs.col, q, 2, rs.scales, rs.settings)
    br = cont.run(cont.start_point(X, lams[-1], 1.0), "inverted", "kappa20a", to=7.2, stop_after=1, ds=0.05)
    sp = br.specials[0]
    assert sp.kind == "branch" and sp.multiplicity == 1 and sp.point.info["located"], br.specials
    q[2] = sp.point.lam
    return sp.point, q


@pytest.fixture(scope="module")
def bp_curve(inverted, kappa_bp):
    """The branch-point curve from O_c = 0.7 to 0.702."""
    rs, _, _ = inverted
    bp, q = kappa_bp
    return follow_branch(rs, bp, q, "kappa20a", "overcurvature", 0.702)


def test_fold_system_is_degenerate_at_a_pitchfork(inverted, kappa_bp, bp_curve):
    """At the branch point the left null vector w annihilates G_λ and G_μ (both symmetric, w
    antisymmetric): every column of [G_X, G_λ, G_μ] misses w, so the fold system's Jacobian is singular
    there and the branch-point system needs its unfolding unknown β."""
    rs, _, _ = inverted
    _, q = kappa_bp
    pt = bp_curve.points[0]
    fs = rod_fold_system(rs, q, "kappa20a", "overcurvature")
    fs.set_border(pt.v, np.random.default_rng(3).standard_normal(pt.X.size))
    _, _, w, _ = fs.test(pt.X, pt.lam, pt.mu)
    p = fs.params(pt.lam, pt.mu)
    for k in (0, 2):
        Gk = rs.col.param_derivative(pt.X, p, k)
        assert abs(w @ Gk) < 1e-8 * np.linalg.norm(w) * np.linalg.norm(Gk)
    J = rs.col.jacobian(pt.X, p)
    assert np.linalg.norm(J @ pt.v) < 1e-8 * np.linalg.norm(pt.v) * abs(J).max()


def test_branch_curve_points_solve_their_system(inverted, kappa_bp, bp_curve):
    """Every point: G = 0 to 1e-8 (|β| ‖b‖ included; β measures how far the discretized problem is from
    exactly symmetric, about 1e-13 here), G_X singular (g = 0), the pitchfork condition a = 0 (the
    converged step is below the tolerance); the branch point moves down in κ20a as O_c grows."""
    rs, _, p = inverted
    pts = bp_curve.points
    assert bp_curve.kind == "branch" and bp_curve.stop_reason == "target" and len(pts) >= 3
    assert pts[0].mu == 0.7 and abs(pts[-1].mu - 0.702) < 1e-12
    for a, b in zip(pts[:-1], pts[1:]):
        assert b.mu > a.mu and b.lam < a.lam
    for pt in pts:
        G = rs.col.residual(pt.X, np.array([pt.mu, p[1], pt.lam]))
        assert np.max(np.abs(G)) < 1e-8 * (1.0 + np.max(np.abs(pt.X)))
        assert abs(pt.g) < 1e-10 and abs(pt.beta) < 1e-10


def test_branch_curve_starts_at_its_branch_point(kappa_bp, bp_curve):
    """The first point is the one-parameter branch point refined at O_c = 0.7. The continuation's own
    location (det A = 0 by regula falsi) is good to about 1e-7 only (here 4.5e-8; the discretized
    problem is symmetric to ~1e-13, which smears the pitchfork over ~1e-7 in κ20a); the 1e-8 check
    against the one-parameter branch point is made on a mirror-symmetric mesh (slow test below)."""
    bp, _ = kappa_bp
    assert abs(bp_curve.points[0].lam - bp.lam) < 1e-6


@pytest.mark.slow
def test_branch_curve_away_and_back(inverted, kappa_bp, bp_curve):
    """Continued back from O_c = 0.702 to 0.7, the curve returns to its start to 1e-8 in κ20a."""
    rs, _, _ = inverted
    _, q = kappa_bp
    bs = rod_fold_system(rs, q, "kappa20a", "overcurvature", system=BranchSystem)
    end = bp_curve.points[-1]
    start = bs.start(end.X, end.lam, end.mu, end.v, -1.0)
    back = bs.run(start, 0.7)
    assert back.stop_reason == "target" and back.points[-1].mu == 0.7
    assert abs(back.points[-1].lam - bp_curve.points[0].lam) < 1e-8
    assert abs(end.lam - bp_curve.points[0].lam) > 1e-3  # it did go somewhere


def mirror_symmetric(rs):
    """rs on a mesh mirror-symmetric about s = l/2 (the scene mesh's first half and its image), where
    the discretized problem is exactly reflection-symmetric."""
    t = rs.col.mesh.t
    half = t[t < 0.5 * t[-1] - 1e-9]
    sym = copy.copy(rs)
    sym.mesh = Mesh(np.concatenate([half, [0.5 * t[-1]], t[-1] - half[::-1]]), rs.col.mesh.m)
    sym.col = Collocation(rs.rod, sym.mesh)
    return sym


@pytest.mark.slow
def test_branch_curve_passes_through_the_one_parameter_branch_point(inverted):
    """On a mirror-symmetric mesh the one-parameter branch of the inverted state in κ20a has an exact
    pitchfork (β ≈ 1e-18): there the curve's first point is the one-parameter branch point to 1e-8 in
    both parameters: along the branch (Newton at fixed κ20a, O_c = 0.7 exactly) det A (the
    continuation's test) changes sign across κ20a* ± 1e-6 and g vanishes within 1e-8 of κ20a*."""
    rs0, X, p = inverted
    rs = mirror_symmetric(rs0)
    bp, q = one_parameter_branch_point(rs, transfer(rs0.col, X, rs.col), p)
    cont = Continuer(rs.col, q, 2, rs.scales, rs.settings)
    bs = rod_fold_system(rs, q, "kappa20a", "overcurvature", system=BranchSystem)
    first = bs.start(bp.X, bp.lam, 0.7, cont.switch_direction(bp)[:-1], 1.0)
    assert first.mu == 0.7 and abs(first.beta) < 1e-15
    # Newton at fixed κ20a does not converge within ~1e-7 of the pitchfork (G_X singular there); g is
    # linear in κ20a to O(1e-12) over ±1e-6, so its zero is the secant of the values at ±1e-6
    dets, gs = [], []
    for d in (-1e-6, 1e-6):
        q[2] = first.lam + d
        Xd, ok, _ = rs.col.newton(first.X, q)
        assert ok
        dets.append(cont.factor(np.concatenate([Xd, [q[2]]]), cont.W * bp.t).slogdet()[0])
        gs.append(bs.test(Xd, q[2], 0.7)[0])
    assert dets[0] != dets[1] and gs[0] * gs[1] < 0, (dets, gs)
    zero = first.lam - 1e-6 + 2e-6 * gs[0] / (gs[0] - gs[1])
    assert abs(zero - first.lam) < 1e-8


@pytest.mark.slow
def test_independent_branch_point_at_another_overcurvature(inverted, bp_curve):
    """At O_c = 0.702 the inverted state continued in κ20a has its first branch point at the curve's
    κ20a, to the continuation's location accuracy (1e-6)."""
    rs, X, p = inverted
    q = p.copy()
    q[0] = 0.702
    X, ok, _ = rs.col.newton(X, q)
    assert ok
    bp, _ = one_parameter_branch_point(rs, X, q, lams=(2.0, 4.0, 5.5, 6.5, 6.9))
    assert abs(bp.lam - bp_curve.points[-1].lam) < 1e-6


def dersim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "dersim.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_command_writes_fold_curves(tmp_path):
    """The inverted branch in O_c folds at 1.0120 (its first loss of stability, the bound of the
    bistability region) and has a branch point at 1.0076 on its returning, unstable part: both curves
    are in the file, the fold's marked as bounding."""
    out = subprocess.run([sys.executable, "-m", "statics.cli", "annulus_1crease_switch", "--param",
                          "overcurvature", "--to", "1.1", "--no-switch", "--curve", "crease_angle", "--to2", "91",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    rows = list(csv.DictReader(open(tmp_path / "fold_curves.csv")))
    assert rows and set(rows[0]) >= {"curve", "type", "P", "Q", "energy", "beta", "bounds"}
    specials = json.loads((tmp_path / "special_points.json").read_text())
    inverted = [s for s in specials if s["branch"] == "inverted"]
    assert [s["type"] for s in inverted] == ["fold", "branch"]
    for kind, sp in zip(("fold", "branch"), inverted):
        mine = [r for r in rows if r["type"] == kind]
        assert mine and float(mine[0]["Q"]) == 90.0 and abs(float(mine[-1]["Q"]) - 91.0) < 1e-10
        assert mine[0]["bounds"] == ("1" if kind == "fold" else "0")
        assert abs(float(mine[0]["P"]) - sp["value"]) < (1e-8 if kind == "fold" else 1e-6)
    assert (tmp_path / "region.png").stat().st_size > 0


@pytest.mark.parametrize("args, needle", [
    (["--curve", "overcurvature", "--to2", "0.8"], "must differ"),
    (["--curve", "crease_angle"], "--to2"),
    (["--curve", "crease_angle", "--to2", "400"], "--to2 400"),
    (["--curve", "twist", "--to2", "1"], "--curve 'twist'"),
])
def test_curve_errors_are_one_line(args, needle, tmp_path):
    out = dersim("statics", "annulus_1crease_switch", "--param", "overcurvature", "--to", "1.1", *args,
                 "--out", str(tmp_path / "o"))
    assert out.returncode == 2, out.stderr
    assert needle in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
