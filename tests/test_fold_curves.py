"""Two-parameter continuation of folds (statics.fold_curves, statics.region): the one-crease switch's
inverted state (n_c = 1, γ = 90°, O_c = 0.7), whose branch in O_c folds near O_c = 1.012.

Checks: the extended system's derivatives (the central difference of G_X is exact for the quadratic rod
equations; the adjoint formula for ∂g/∂X against differences of g), the curve passes through the fold
it started from (first point, and after going away in γ and coming back), an independent one-parameter
run at another γ finds its fold where the curve says, the curve is smooth, and the command line."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from scenarios.loader import load_scene
from statics.cache import static_solution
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


def dersim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "dersim.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_command_writes_fold_curves(tmp_path):
    out = dersim("statics", "annulus_1crease_switch", "--param", "overcurvature", "--to", "1.1",
                 "--curve", "crease_angle", "--to2", "95", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    rows = list(csv.DictReader(open(tmp_path / "fold_curves.csv")))
    assert rows and set(rows[0]) >= {"curve", "type", "P", "Q", "energy"}
    specials = json.loads((tmp_path / "special_points.json").read_text())
    fold = [s for s in specials if s["type"] == "fold" and s["branch"] == "inverted"][0]
    assert abs(float(rows[0]["P"]) - fold["value"]) < 1e-8
    assert float(rows[0]["Q"]) == 90.0 and abs(float(rows[-1]["Q"]) - 95.0) < 1e-10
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
