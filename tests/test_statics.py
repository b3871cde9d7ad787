"""Statics: Δ′, analytic Jacobians, the planar circle and its conical branch point, the conjugate-point
test, the Euler load of the clamped–clamped elastica, the cache and the CLI (fast cases)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.sparse.linalg import splu

from statics.collocation import Collocation, Mesh, graded_mesh, lu_det_sign
from statics.continuation import Settings
from statics.elastica import Elastica, ElasticaSpec, euler_load
from statics.rest import delta_prime, rest_curvature
from statics.rod import ClosedRod, body_state
from statics.route import RodStatics
from statics.scenes import annulus_scene
from statics.stability import conjugate_point_test


def test_delta_prime_is_the_derivative_of_delta():
    from scenarios.delta import delta

    lb, le, C = 0.5 - 2e-7, 0.5 + 2e-7, 0.002
    s = np.linspace(0.49, 0.51, 301)
    h = 1e-7
    fd = (delta(s + h, lb, le, C) - delta(s - h, lb, le, C)) / (2 * h)
    scale = np.max(np.abs(fd))
    assert np.max(np.abs(delta_prime(s, lb, le, C) - fd)) < 1e-6 * scale


def test_rest_curvature_integrates_to_the_crease_angle():
    scene = annulus_scene(2, 0.8, 90.0)
    rest = rest_curvature(scene)
    s = np.linspace(0.0, 2.0, 400001)
    k = rest.kappa20(s)
    total = np.sum(0.5 * (k[1:] + k[:-1]) * np.diff(s))
    assert total == pytest.approx(2 * (math.pi / 2), rel=1e-6)


@pytest.mark.parametrize("oc", [1.0, 0.8])
def test_circle_is_stress_free_only_at_unit_overcurvature(oc):
    """κ10 pairs with the closed circle's curvature 2π/l: the uncreased ring's circle has ε = 0 at
    O_c = 1 and ε = ½ a l (2π/l)² (1 − O_c)² otherwise (the bending moment M1 = a(2π/l − κ10))."""
    rs = RodStatics(annulus_scene(0, oc))
    _, Y, _ = rs.col.split(rs.circle_X(oc))
    Y = Y.reshape(-1, rs.rod.n)
    energy = rs.col.quadrature(rs.rod.energy_density(Y).reshape(rs.col.N, rs.col.m))
    a, l = rs.rod.a, rs.rod.l
    assert energy == pytest.approx(0.5 * a * l * (2 * math.pi / l) ** 2 * (1 - oc) ** 2, rel=1e-12, abs=1e-20)


def _fd_check(col, X, p, seed=0):
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(X.size)
    e = 1e-6
    fd = (col.residual(X + e * v, p) - col.residual(X - e * v, p)) / (2 * e)
    Jv = col.jacobian(X, p) @ v
    return np.max(np.abs(Jv - fd)) / np.max(np.abs(fd))


def test_rod_jacobian_matches_finite_differences():
    scene = annulus_scene(2, 0.9, 120.0, actuation=((0.2, 0.4),), kappa20a=3.0)
    rod = ClosedRod(scene)
    col = Collocation(rod, graded_mesh(2.0, [0.5, 1.5], 0.1, 0.002, core=0.004, m=3))
    p = rod.scene_params()
    rng = np.random.default_rng(3)
    X = col.from_function(lambda s: rod.circle(s, p), np.array([0.01]))
    X = X + 0.05 * rng.standard_normal(X.size)
    assert _fd_check(col, X, p) < 1e-7


def test_elastica_jacobian_matches_finite_differences():
    for law in ("linear", "tanh"):
        prob = Elastica(ElasticaSpec(wc_ratio=0.3, law=law), "displacement")
        col = Collocation(prob, Mesh(np.linspace(0, 1, 41), 4))
        rng = np.random.default_rng(1)
        X = col.from_function(lambda s: prob.straight(s, 30.0), np.zeros(0))
        X = X + 0.1 * rng.standard_normal(X.size)
        assert _fd_check(col, X, np.array([0.0, 0.1, 0.3])) < 1e-7


def test_lu_det_sign_matches_dense_determinant():
    rng = np.random.default_rng(5)
    for _ in range(5):
        A = sp.random(40, 40, density=0.2, random_state=rng) + sp.eye(40) * rng.standard_normal()
        A = sp.csc_matrix(A)
        sign, logdet = lu_det_sign(splu(A))
        ref_sign, ref_log = np.linalg.slogdet(A.toarray())
        assert sign == ref_sign
        assert logdet == pytest.approx(ref_log, rel=1e-10, abs=1e-10)


@pytest.fixture(scope="module")
def ring():
    """The uncreased ring (l = 1): planar branch from O_c = 1 down past the branch point, both cones."""
    scene = annulus_scene(0, 1.0)
    rs = RodStatics(scene, settings=Settings(ds=0.01, dlam_max=0.002))
    base = np.array([1.0, math.pi, 0.0])
    cont = rs.continuer("overcurvature", base)
    start = cont.start_point(rs.circle_X(1.0), 1.0, direction=-1.0)
    planar = cont.run(start, "planar", "overcurvature", to=0.99)
    bp = [s for s in planar.specials if s.kind == "branch"][0].point
    cones = [cont.run(cont.branch_start(bp, sg), f"cone{sg:+.0f}", "overcurvature", to=0.95)
             for sg in (1.0, -1.0)]
    return rs, planar, bp, cones


def test_planar_circle_branch_point_is_exact(ring):
    rs, planar, bp, _ = ring
    assert bp.lam == pytest.approx(1.0 - rs.rod.b / rs.rod.a, abs=1e-9)
    assert [(s.kind, s.multiplicity) for s in planar.specials][0] == ("branch", 1)


def test_fixed_point_gives_the_tangent_and_det_sign_of_the_bordered_solve(ring):
    """Continuer.fixed_point's tangent and det sign (from the matrix bordered by e_λ) are those of
    Continuer.tangent at the same point (bordered by its own tangent). Its factors are those of Newton's
    last iterate, up to newton_tol (1 + max|u|) ~ 10⁻⁸ from the point here, hence the 10⁻⁶ on t
    (measured: 6·10⁻⁸)."""
    rs, planar, _, _ = ring
    cont = rs.continuer("overcurvature", np.array([1.0, math.pi, 0.0]))
    for pt in planar.points[1:3] + planar.points[-2:]:
        u = np.concatenate([pt.X, [pt.lam]])
        fixed = cont.fixed_point(u, pt.t)
        t, sign = cont.tangent(np.concatenate([fixed.X, [fixed.lam]]), fixed.t)
        assert fixed.det_sign == sign == pt.det_sign
        assert np.max(np.abs(fixed.t - t)) < 1e-6


def test_double_branch_points_of_the_ring_are_located(ring):
    """Below O_c* the ring's cos/sin mode pairs (degenerate by its rotational symmetry) go critical two
    at a time: each is one branch point of multiplicity 2 (det A keeps its sign across it), where the
    index jumps by 2 and both crossing ς(l) vanish together; the two zeros agree far below 1e-6."""
    _, planar, _, _ = ring
    doubles = [s for s in planar.specials if s.multiplicity == 2]
    assert len(doubles) == 2 and all(s.kind == "branch" for s in doubles)
    for sp_ in doubles:
        before, after = planar.points[sp_.index - 1], planar.points[sp_.index]
        assert after.info["index"] - before.info["index"] == 2
        assert before.det_sign == after.det_sign
        assert sp_.point.info["located"] and sp_.point.info["bracket"] < 1e-6
        assert sp_.point.info["split"] < 1e-6
        small = np.sort(np.abs(sp_.point.info["sigma_end"]))
        assert small[1] < 1e-8 < 1e-5 < small[2]  # exactly two ς(l) vanish: multiplicity 2, not 3
    # the planar circle's own test brackets them: index 1 above the first, 3 between, 5 below the second
    assert 0.99385 < doubles[0].point.lam < 0.995 and 0.99086 < doubles[1].point.lam < 0.99385


def test_both_conical_branches_are_reached_with_the_exact_energy(ring):
    rs, _, _, cones = ring
    a, b, l = rs.rod.a, rs.rod.b, rs.rod.l
    k = 2 * math.pi / l
    k2_signs = []
    for cone in cones:
        end = cone.points[-1]
        assert cone.stop_reason == "target" and end.lam == pytest.approx(0.95, abs=1e-12)
        k10 = k * end.lam
        k1 = a * k10 / (a - b)
        exact = 0.5 * l * (a * (k1 - k10) ** 2 + b * (k * k - k1 * k1))
        assert end.info["energy"] == pytest.approx(exact, rel=1e-9)
        assert abs(end.info["kappa2_mean"]) == pytest.approx(math.sqrt(k * k - k1 * k1), rel=1e-7)
        k2_signs.append(np.sign(end.info["kappa2_mean"]))
    assert sorted(k2_signs) == [-1.0, 1.0]


def test_mu_vanishes_on_every_converged_point(ring):
    _, planar, _, cones = ring
    for br in [planar] + cones:
        for pt in br.points:
            assert abs(pt.info["mu"]) < 1e-10


def test_conjugate_point_labels(ring):
    rs, planar, bp, cones = ring
    for pt in planar.points:
        if abs(pt.lam - bp.lam) > 1e-6:
            assert pt.info["stable"] == (pt.lam > bp.lam), pt.lam
    for cone in cones:
        assert all(pt.info["stable"] for pt in cone.points[1:])
    # at the branch point det P(l) vanishes: far smaller than at its neighbours (those with no other
    # critical point between them and it: index 0 above, 1 below; further down, the double crossings
    # of the ring's cos/sin mode pairs make det P(l) small as well)
    pairs = max([q.lam for q in planar.points if q.info["index"] > 1], default=-math.inf)
    assert bp.info["logdetP_end"] < min(p.info["logdetP_end"] for p in planar.points if
                                        abs(p.lam - bp.lam) > 1e-3 and p.lam > pairs + 1e-3) - 10


def test_conjugate_test_of_the_stress_free_circle_is_stable():
    rs = RodStatics(annulus_scene(0, 1.0))
    p = np.array([1.0, math.pi, 0.0])
    X = rs.circle_X(1.0)
    res = conjugate_point_test(rs.col, X, lambda s, Y: body_state(rs.rod, Y, p, rs.col.aux))
    assert res.stable and res.index == 0


def test_euler_load_of_the_clamped_clamped_elastica():
    """P_b = 4π²; margin 1e-7: the branch point is located to ~1e-9 and the h_max = 1/32 collocation
    resolves the uniform column to round-off (observed 2e-10)."""
    P, _ = euler_load(ElasticaSpec(wc_ratio=1.0))
    assert P == pytest.approx(4 * math.pi ** 2, abs=1e-7)


def shooting_buckling_load(spec: ElasticaSpec) -> float:
    """Independent reference: the linearized clamped–clamped column (Bθ′)′ + Pθ + R = 0, θ(0) = θ(1) = 0,
    ∫θ = 0 (y(1) = 0), by shooting the two solutions (m(0), R) = (1, 0), (0, 1) with m = Bθ′ and finding
    P where their 2×2 matrix of (θ(1), ∫θ) is singular.  B(s) is the scene's profile; the first load lies
    between 4π²·min B = 4π² w_c/w and 4π²·max B = 4π² (Rayleigh), below the antisymmetric 8.18π²·w_c/w."""
    prob = Elastica(spec)
    C = spec.width
    cuts = sorted({0.0, 1.0, *(min(max(f + k * C, 0.0), 1.0) for f in spec.features() for k in (-8, 8))})

    def det(P: float) -> float:
        p = np.array([P, 0.0, spec.wc_ratio])

        def f(s, y):
            B = prob.stiffness(p, prob.prepare(np.array([s])))[0][0]
            return [y[1] / B, -P * y[0], y[3] / B, -P * y[2] - 1.0, y[0], y[2]]

        y = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
        for a, b in zip(cuts[:-1], cuts[1:]):
            if b > a:
                y = solve_ivp(f, (a, b), y, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
        return y[0] * y[5] - y[2] * y[4]

    lo, hi = 4 * math.pi ** 2 * spec.wc_ratio * (1 - 1e-3), 4 * math.pi ** 2 * (1 + 1e-3)
    return brentq(det, lo, hi, xtol=1e-10)


def test_narrow_creases_lower_the_buckling_load():
    """w_c/w = 0.5 at the three creases: the continuation's first branch point agrees with shooting
    the linearized column to 1e-6 (both resolve it to ~1e-9; the twice coarser mesh h_max = 1/16 is
    off by 2e-6), and lies strictly inside the Rayleigh bounds (4π² w_c/w, 4π²)."""
    spec = ElasticaSpec(wc_ratio=0.5)
    P, _ = euler_load(spec)
    assert 4 * math.pi ** 2 * spec.wc_ratio < P < 4 * math.pi ** 2 - 1.0
    assert P == pytest.approx(shooting_buckling_load(spec), abs=1e-6)


def test_equilibrium_state_cache_and_frame(tmp_path, monkeypatch):
    from statics.cache import _path, equilibrium_state, load_state
    from statics.route import MeshSettings

    scene = annulus_scene(0, 0.9)
    s, r, d1, d2 = equilibrium_state(scene, "cone_plus", directory=tmp_path)
    path = _path(scene, "cone_plus", MeshSettings(), tmp_path)
    assert path.exists()
    load_state(path)  # allow_pickle=False
    assert np.allclose(r[0], 0.0, atol=1e-12) and np.allclose(r[-1], 0.0, atol=1e-9)
    assert np.allclose(d1[0], [0, 0, 1], atol=1e-12) and np.allclose(d2[0], [0, -1, 0], atol=1e-12)
    assert np.allclose(np.einsum("ij,ij->i", d1, d2), 0.0, atol=1e-12)
    # the centreline of a cone is a circle of radius l/(2π)
    centre = r[:-1].mean(axis=0)
    assert np.allclose(np.linalg.norm(r - centre, axis=1), 1 / (2 * math.pi), rtol=1e-6)
    # the second call reads the file: with the route made to fail it still returns the same state
    import statics.cache as cache

    def no_route(*args, **kwargs):
        raise AssertionError("the cached state was recomputed")

    monkeypatch.setattr(cache, "compute_states", no_route)
    monkeypatch.setattr(cache, "paper_route", no_route)
    s2, r2, _, _ = equilibrium_state(scene, "cone_plus", directory=tmp_path)
    assert np.array_equal(r, r2)
    path.unlink()  # control: without the file the same call does reach the (failing) route
    with pytest.raises(AssertionError, match="recomputed"):
        equilibrium_state(scene, "cone_plus", directory=tmp_path)


def _strict_json(text: str):
    def refuse(name):
        raise ValueError(f"{name} is not JSON")
    return json.loads(text, parse_constant=refuse)


def test_run_statics_writes_its_files(tmp_path):
    """The uncreased ring from the stress-free circle (O_c = 1) down to 0.99: special_points.json (strict
    JSON) holds the planar branch point at its exact O_c = 1 − b/a; branches.csv holds the planar branch
    with O_c falling monotonically from 1 to 0.99, and both switched cones with their exact energy."""
    import csv

    from statics.cli import run_statics

    scene = annulus_scene(0, 1.0)
    rs = RodStatics(scene, settings=Settings(ds=0.01, dlam_max=0.002))
    p = rs.rod.scene_params()
    out = run_statics(scene, "overcurvature", 0.99, tmp_path / "out", progress=None,
                      starts=[("circle", rs, rs.circle_X(1.0), p)])
    assert out["param"] == "overcurvature"
    specials = _strict_json((tmp_path / "out" / "special_points.json").read_text())
    # the simple branch point, then the two double branch points of the ring's mode pairs (index +2)
    assert [(sp["branch"], sp["type"]) for sp in specials] == [("circle", "branch")] * 3
    assert specials[0]["value"] == pytest.approx(1 - rs.rod.b / rs.rod.a, abs=1e-9)
    assert specials[0]["stable_before"] is True and specials[0]["stable_after"] is False
    assert [sp["index_after"] - sp["index_before"] for sp in specials] == [1, 2, 2]
    with open(tmp_path / "out" / "branches.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    by_branch = {}
    for row in rows:
        by_branch.setdefault(row["branch"], []).append(row)
    assert set(by_branch) == {"circle", "circle:bp0+", "circle:bp0-"}
    for name, pts in by_branch.items():
        assert [int(r["point"]) for r in pts] == list(range(len(pts)))
        values = np.array([float(r["value"]) for r in pts])
        assert max(abs(float(r["mu"])) for r in pts) < 1e-10
        if name == "circle":
            assert values[0] == 1.0 and np.all(np.diff(values) < 0)
            assert values[-1] == pytest.approx(0.99, abs=1e-12)
            # the rows' stability and index agree with the special points: stable (index 0) down to the
            # simple branch point, then index 1, and +2 past each double branch point
            index = np.array([int(r["index"]) for r in pts])
            expected = sum(np.where(values < sp["value"], sp["index_after"] - sp["index_before"], 0)
                           for sp in specials)
            far = np.min(np.abs(values[:, None] - np.array([sp["value"] for sp in specials])), axis=1) > 1e-6
            assert np.array_equal(index[far], expected[far]) and {0, 1, 3} <= set(index[far])
            assert [r["stable"] == "1" for r in pts] == list(index == 0)
            continue
        assert values.min() <= 0.99  # each cone is followed out of the window
        a, b, l = rs.rod.a, rs.rod.b, rs.rod.l
        k = 2 * math.pi / l
        for r, lam in zip(pts[1:], values[1:]):  # the cone's energy, exact (see the ring tests)
            k1 = a * k * lam / (a - b)
            exact = 0.5 * l * (a * (k1 - k * lam) ** 2 + b * (k * k - k1 * k1))
            assert float(r["energy"]) == pytest.approx(exact, rel=1e-9)
    assert (tmp_path / "out" / "diagram.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_discrete_hessian_labels_agree_with_conjugate_points(ring):
    pytest.importorskip("warp")
    from studies.discrete_stability import discrete_stability_of

    rs, planar, bp, cones = ring
    checked = 0
    for br in [planar, cones[0]]:
        for pt in br.points[1::2]:
            if abs(pt.lam - bp.lam) < 1e-3:
                continue  # near a critical point the two discretizations may disagree
            res = discrete_stability_of(rs, pt.X, rs.continuer("overcurvature", [pt.lam, math.pi, 0.0])
                                        .params(pt.lam), vertices=100)
            assert res.converged and res.gradient_norm < 1e-6
            assert res.stable == pt.info["stable"], (br.name, pt.lam, res.eigenvalues[:3])
            checked += 1
    assert checked >= 4
