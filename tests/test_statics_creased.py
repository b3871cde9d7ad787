"""Statics of the two-crease annulus (n_c = 2, γ = 90°, C = 0.002): the paper's route to the folded and
inverted states, their branches in O_c with folds, mesh doubling, μ and conjugate-point labels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from statics.collocation import transfer
from statics.continuation import label_violations
from statics.route import MeshSettings, RodStatics, paper_route
from statics.scenes import annulus_scene


@pytest.fixture(scope="module")
def two_crease():
    scene = annulus_scene(2, 0.5, 90.0)
    rs = RodStatics(scene)
    route = paper_route(rs)
    return rs, route


ORDER = 2 * MeshSettings().m  # Gauss collocation with m points: global quantities converge as h^(2m)


def energy_and_overcurvature_slope(rs, X):
    """(ε, ∂ε/∂O_c at fixed configuration) of a state: ∂ε/∂κ10 = −a(κ1 − κ10) = −M1 and
    κ10 = 2π O_c/l, so ∂ε/∂O_c = −(2π/l) ∫ M1 ds."""
    _, Y, _ = rs.col.split(X)
    Y = Y.reshape(-1, rs.rod.n)
    shape = (rs.col.N, rs.col.m)
    return (rs.col.quadrature(rs.rod.energy_density(Y).reshape(shape)),
            -2 * math.pi / rs.rod.l * rs.col.quadrature(Y[:, 3].reshape(shape)))


@pytest.fixture(scope="module")
def inverted_fold(two_crease):
    """The inverted branch continued up in O_c to its fold, on the default mesh and halved twice."""
    rs, route = two_crease
    X, p = route.states["inverted"]
    out = []
    for refine in (0, 1, 2):
        r = rs if refine == 0 else RodStatics(rs.scene, MeshSettings(refine=refine))
        Xr = X if refine == 0 else r.col.newton(transfer(rs.col, X, r.col), p)[0]
        cont = r.continuer("overcurvature", p)
        br = cont.run(cont.start_point(Xr, p[0], 1.0), f"inverted{refine}", "overcurvature",
                      lam_bounds=(0.3, 1.5), stop_after=1)
        out.append(br)
    return out


def test_route_reaches_the_folded_and_the_inverted_state(two_crease):
    rs, route = two_crease
    assert {"folded", "inverted", "cone_plus", "cone_minus"} <= set(route.states)
    infos = {}
    for name in ("folded", "inverted"):
        X, p = route.states[name]
        # an equilibrium of the scene itself (its O_c, γ, no actuation), named alike by the vocabulary
        assert np.max(np.abs(rs.col.residual(X, rs.rod.scene_params()))) < 1e-8
        assert rs.label(X) == name
        infos[name] = rs.analyse(rs.continuer("overcurvature", p), X, p[0])
        assert infos[name]["stable"]
    # the folded state (creases bend the way the cone does) has far less energy
    assert infos["folded"]["energy"] < 0.2 * infos["inverted"]["energy"]
    planar = route.branches[0]
    bp = [s for s in planar.specials if s.kind == "branch"][0]
    assert bp.point.lam == pytest.approx(1 - rs.rod.b / rs.rod.a, abs=1e-9)


def test_mu_is_below_1e10_on_every_converged_point(two_crease, inverted_fold):
    _, route = two_crease
    for br in route.branches + inverted_fold[:2]:
        for pt in br.points:
            assert abs(pt.info["mu"]) < 1e-10, (br.name, pt.lam)


def test_stability_labels_change_only_at_folds_and_branch_points(two_crease, inverted_fold):
    _, route = two_crease
    for br in route.branches + inverted_fold[:2]:
        assert label_violations(br) == []


def richardson(values):
    """(fitted order, h → 0 limit) from values on meshes h, h/2, h/4."""
    a, b, c = values
    order = math.log2(abs(a - b) / abs(b - c))
    return order, c + (c - b) / (2 ** order - 1)


def test_inverted_branch_has_a_fold_in_overcurvature(inverted_fold):
    """The branch turns back in O_c: the located fold is the largest O_c on the branch, stability is
    lost there, and its O_c is the mesh-converged fold (see the mesh-doubling test) to 1e-6."""
    br = inverted_fold[0]
    assert br.stop_reason == "special"
    fold = br.specials[0]
    assert fold.kind == "fold" and fold.point.info["located"]
    before, after = br.points[fold.index - 1], br.points[fold.index]
    assert before.lam < fold.point.lam and after.lam < fold.point.lam
    assert max(pt.lam for pt in br.points) < fold.point.lam
    assert before.info["stable"] and not after.info["stable"]
    # at a fold the conjugate point sits at s = l: det P(l) is far smaller than at the neighbours
    assert fold.point.info["logdetP_end"] < before.info["logdetP_end"] - 5
    _, limit = richardson([b.specials[0].point.lam for b in inverted_fold])
    # margin: the default mesh's discretization error of the fold (2e-7 observed), ×5
    assert abs(fold.point.lam - limit) < 1e-6


def test_fold_overcurvature_converges_under_mesh_doubling(inverted_fold):
    """Fold O_c and ε on h, h/2, h/4 converge at the collocation order 2m = 8 (fitted order within
    ±2 of it, the pre-asymptotic allowance), and the default mesh is within 5× its observed error
    (2e-7 in O_c, 4e-7 relative in ε) of the h → 0 limit."""
    folds = [br.specials[0].point for br in inverted_fold]
    order, lam_limit = richardson([f.lam for f in folds])
    assert ORDER - 2 <= order <= ORDER + 2
    assert abs(folds[0].lam - lam_limit) < 1e-6
    order, e_limit = richardson([f.info["energy"] for f in folds])
    assert ORDER - 2 <= order <= ORDER + 2
    assert folds[0].info["energy"] == pytest.approx(e_limit, rel=2e-6)


def test_folded_branch_in_overcurvature(two_crease):
    rs, route = two_crease
    X, p = route.states["folded"]
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "folded", "overcurvature", to=1.2)
    assert br.stop_reason == "target"
    assert label_violations(br) == []
    assert all(abs(pt.info["mu"]) < 1e-10 for pt in br.points)
    # the energy along the branch obeys dε/dO_c = ∂ε/∂O_c (the configuration is stationary and the
    # closure does not depend on O_c): central differences of Newton re-solves at O_c ± 1e-4 against
    # −(2π/l)∫M1 ds.  Margin 1e-5 relative: collocation is not variational, so the identity holds to
    # the discretization error (~4e-7, see the mesh-doubling test), plus O(h²) of the difference.
    h = 1e-4
    for pt in br.points[2::4]:
        energy, slope = energy_and_overcurvature_slope(rs, pt.X)
        assert energy == pytest.approx(pt.info["energy"], rel=1e-12)
        side = []
        for sg in (1.0, -1.0):
            Xs, ok, _ = rs.col.newton(pt.X, cont.params(pt.lam + sg * h))
            assert ok
            side.append(energy_and_overcurvature_slope(rs, Xs)[0])
        fd = (side[0] - side[1]) / (2 * h)
        assert abs(fd - slope) < 1e-5 * abs(slope), (pt.lam, fd, slope)


def _inverse_gain(rs, X, p) -> float:
    """‖G_X⁻¹ b‖ / ‖b‖ for a fixed random b: of order 1/σ_min(G_X), large at a singular point."""
    from scipy.sparse.linalg import splu

    b = np.random.default_rng(0).standard_normal(X.size)
    return float(np.linalg.norm(splu(rs.col.jacobian(X, p)).solve(b)) / np.linalg.norm(b))


@pytest.mark.slow
def test_one_crease_inverted_fold_branch_point_and_switching():
    """n_c = 1: the inverted branch folds at O_c ≈ 1.0120 and, on its unstable part, meets a simple
    branch point at O_c ≈ 1.0076; switching there gives two new branches, distinct from the old one."""
    scene = annulus_scene(1, 0.5, 90.0)
    rs = RodStatics(scene)
    X, p = paper_route(rs).states["inverted"]
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "inverted", "overcurvature", lam_bounds=(0.3, 1.3),
                  stop_after=2)
    kinds = [s.kind for s in br.specials]
    assert kinds == ["fold", "branch"]
    fold, bp = (s.point for s in br.specials)
    # independent of any recorded value: both located points make G_X singular (its inverse amplifies a
    # random right-hand side ≥ 10⁴ times more than at a regular point of the same branch), the fold is
    # the branch's largest O_c, and the branch point comes after it, on the unstable part, below it
    regular = min(br.points, key=lambda pt: abs(pt.lam - (fold.lam - 0.1)))
    gain = {name: _inverse_gain(rs, pt.X, cont.params(pt.lam)) for name, pt in
            (("regular", regular), ("fold", fold), ("branch", bp))}
    assert gain["fold"] > 1e4 * gain["regular"] and gain["branch"] > 1e4 * gain["regular"], gain
    assert fold.lam >= max(pt.lam for pt in br.points) - 1e-12
    assert bp.lam < fold.lam and bp.info["located"]
    old = cont.run(cont.start_point(br.points[-1].X, br.points[-1].lam, -1.0), "old", "overcurvature",
                   to=0.95)
    e_old = old.points[-1].info["energy"]
    for sgn in (1.0, -1.0):
        new = cont.run(cont.branch_start(bp, sgn), "new", "overcurvature", to=0.95)
        assert new.stop_reason == "target"
        assert abs(new.points[-1].info["energy"] - e_old) > 1e-3 * e_old
        assert label_violations(new) == []


def test_discrete_hessian_agrees_on_the_stable_creased_states(two_crease):
    pytest.importorskip("warp")
    from studies.discrete_stability import discrete_stability_of

    rs, route = two_crease
    for name in ("folded", "inverted"):
        X, p = route.states[name]
        info = rs.analyse(rs.continuer("overcurvature", p), X, p[0])
        res = discrete_stability_of(rs, X, p, vertices=400)
        assert res.converged
        assert res.stable == info["stable"] is True
        assert res.energy == pytest.approx(info["energy"], rel=0.01)


def test_states_only_route_switches_from_the_circle_to_the_same_states(two_crease):
    """The static start's route (states_only) leaves the circle just above the known O_c* instead of
    locating the planar branch point, and reaches the full route's end states."""
    rs, route = two_crease
    fast = paper_route(rs, states_only=True)
    assert "planar" not in [b.name for b in fast.branches]
    for name in ("folded", "inverted", "cone_plus", "cone_minus"):
        X, p = route.states[name]
        Xf, pf = fast.states[name]
        assert np.array_equal(p, pf)
        assert np.max(np.abs(Xf - X)) < 1e-12 * np.max(np.abs(X))


def test_points_keep_their_neighbours_index_only_where_the_full_test_agrees(two_crease, monkeypatch):
    """Along the inverted branch up to its fold, points far from it get only ς(l) (analyse_after; the
    start, the points next to the fold, where ς(l) move fast, and the located fold get the full test);
    every point's labels and ς(l), det P(l) are those of the full conjugate-point test."""
    import statics.route as route_module

    rs, route = two_crease
    X, p = route.states["inverted"]
    full = []
    test = route_module.conjugate_point_test
    monkeypatch.setattr(route_module, "conjugate_point_test", lambda *a, **k: full.append(1) or test(*a, **k))
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "inverted", "overcurvature", lam_bounds=(0.3, 1.5),
                  stop_after=1)
    assert len(br.points) + len(br.specials) - len(full) >= 3  # 5 of 9 analyses on this mesh
    for pt in br.points:
        ref = rs.analyse(cont, pt.X, pt.lam)
        assert (pt.info["index"], pt.info["stable"], pt.info["backward"]) == (ref["index"], ref["stable"],
                                                                              ref["backward"])
        assert np.array_equal(pt.info["sigma_end"], ref["sigma_end"])
        assert pt.info["logdetP_end"] == ref["logdetP_end"]
