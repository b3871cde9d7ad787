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


@pytest.fixture(scope="module")
def inverted_fold(two_crease):
    """The inverted branch continued up in O_c to its fold, on the default and the doubled mesh."""
    rs, route = two_crease
    X, p = route.states["inverted"]
    out = []
    for refine in (0, 1):
        r = rs if refine == 0 else RodStatics(rs.scene, MeshSettings(refine=1))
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
        assert p == pytest.approx([0.5, math.pi / 2, 0.0], abs=1e-12)
        infos[name] = rs.analyse(rs.continuer("overcurvature", p), X, p[0])
        assert infos[name]["stable"]
    # the folded state (creases bend the way the cone does) has far less energy
    assert infos["folded"]["energy"] < 0.2 * infos["inverted"]["energy"]
    planar = route.branches[0]
    bp = [s for s in planar.specials if s.kind == "branch"][0]
    assert bp.point.lam == pytest.approx(1 - rs.rod.b / rs.rod.a, abs=1e-9)


def test_mu_is_below_1e10_on_every_converged_point(two_crease, inverted_fold):
    _, route = two_crease
    for br in route.branches + inverted_fold:
        for pt in br.points:
            assert abs(pt.info["mu"]) < 1e-10, (br.name, pt.lam)


def test_stability_labels_change_only_at_folds_and_branch_points(two_crease, inverted_fold):
    _, route = two_crease
    for br in route.branches + inverted_fold:
        assert label_violations(br) == []


def test_inverted_branch_has_a_fold_in_overcurvature(inverted_fold):
    br = inverted_fold[0]
    assert br.stop_reason == "special"
    fold = br.specials[0]
    assert fold.kind == "fold"
    assert 0.6 < fold.point.lam < 0.8
    before, after = br.points[fold.index - 1].info, br.points[fold.index].info
    assert before["stable"] and not after["stable"]
    # at a fold the conjugate point sits at s = l: det P(l) is far smaller than at the neighbours
    assert fold.point.info["logdetP_end"] < before["logdetP_end"] - 5


def test_fold_overcurvature_is_unchanged_under_mesh_doubling(inverted_fold):
    coarse, fine = (br.specials[0].point for br in inverted_fold)
    assert abs(coarse.lam - fine.lam) < 1e-4
    assert coarse.info["energy"] == pytest.approx(fine.info["energy"], rel=1e-4)


def test_folded_branch_in_overcurvature(two_crease):
    rs, route = two_crease
    X, p = route.states["folded"]
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "folded", "overcurvature", to=1.2)
    assert br.stop_reason == "target"
    assert label_violations(br) == []
    assert all(abs(pt.info["mu"]) < 1e-10 for pt in br.points)
    energies = [pt.info["energy"] for pt in br.points]
    assert np.all(np.isfinite(energies))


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
    assert fold.lam == pytest.approx(1.01198, abs=1e-4)
    assert bp.lam == pytest.approx(1.00757, abs=1e-4) and bp.info["located"]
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
    from statics.discrete import discrete_stability_of

    rs, route = two_crease
    for name in ("folded", "inverted"):
        X, p = route.states[name]
        info = rs.analyse(rs.continuer("overcurvature", p), X, p[0])
        res = discrete_stability_of(rs, X, p, vertices=400)
        assert res.converged
        assert res.stable == info["stable"] is True
        assert res.energy == pytest.approx(info["energy"], rel=0.01)
