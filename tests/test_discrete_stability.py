"""The discrete bridge (studies/discrete_stability.py) on both sides of folds and branch points: the DER
Newton converges on unstable (saddle) states as well as on stable ones, and the number of negative
eigenvalues of its free-DoF Hessian equals the continuum conjugate-point index (statics/stability.py).

Near a special point the two discretizations put it at slightly different parameters (the discrete fold
and branch points move with the vertex count), so points within ``NEAR`` of a continuum special point
are not compared."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from scenarios.loader import load_scene
from statics.cache import static_solution

pytest.importorskip("warp")

NEAR = 3e-3
"""O_c distance from a continuum fold or branch point below which the indices are not compared."""


def _compare(rs, cont, br, vertices, lo=-np.inf):
    """Every point at or above ``lo`` and farther than NEAR from a special point converges, the judges
    agree there and the energies match to 2 %; returns how many compared points had each index."""
    from studies.discrete_stability import judge_branch

    inside = replace(br, points=[pt for pt in br.points if pt.lam >= lo])
    rows = [r for r in judge_branch(rs, cont, inside, vertices, near=NEAR) if not r["near_special"]]
    assert rows
    seen = {}
    for r in rows:
        assert r["converged"] and r["agree"], r
        assert r["energy"] == pytest.approx(r["continuum_energy"], rel=0.02), r
        seen[r["discrete_index"]] = seen.get(r["discrete_index"], 0) + 1
    return seen


@pytest.fixture(scope="module")
def one_crease_inverted():
    """n_c = 1, γ = 90° (annulus_1crease_switch), the inverted state continued up in O_c from 0.7 past
    its fold and back."""
    rs, X, p = static_solution(load_scene("annulus_1crease_switch"), "inverted")
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "inverted", "overcurvature", lam_bounds=(p[0] - 1e-9, 1.1),
                  to=1.1)
    return rs, cont, br


def test_one_crease_inverted_branch_across_its_fold_and_branch_point(one_crease_inverted):
    """Stable (index 0) up to the fold at 1.0119793, index 1 on the returning branch, 2 past the branch
    point at 1.0075703; the discrete index follows on every compared point, saddles included."""
    rs, cont, br = one_crease_inverted
    assert sorted(s.kind for s in br.specials) == ["branch", "fold"]
    seen = _compare(rs, cont, br, vertices=400)
    assert seen.get(0, 0) >= 4 and seen.get(2, 0) >= 4, seen
    assert 1 in {pt.info["index"] for pt in br.points}


def test_dynamics_stays_at_the_stable_state_and_leaves_the_saddle(one_crease_inverted):
    """The third judge: the engine run (damping α = 1) from the discrete equilibrium pushed by 10⁻⁴ along
    its softest mode stays near the stable state at O_c ≈ 0.78 (index 0) for 5 time units, and leaves
    the index-2 state at O_c ≈ 0.91 on the returning branch (the deviation grows tenfold)."""
    from studies.discrete_stability import discrete_stability_of
    from studies.dynamic_stability import dynamic_verdict

    rs, cont, br = one_crease_inverted
    fold = max(pt.lam for pt in br.points)
    stable = min((pt for pt in br.points if pt.info["index"] == 0), key=lambda pt: abs(pt.lam - 0.78))
    saddle = min((pt for pt in br.points if pt.info["index"] == 2), key=lambda pt: abs(pt.lam - 0.91))
    assert abs(stable.lam - 0.78) < 0.03 and abs(saddle.lam - 0.91) < 0.03 and saddle.lam < fold
    verdicts = {}
    for pt in (stable, saddle):
        p = cont.params(pt.lam)
        eq = discrete_stability_of(rs, pt.X, p, vertices=400)
        assert eq.converged and eq.index == pt.info["index"]
        verdicts[pt.info["index"]] = dynamic_verdict(rs, p, eq, vertices=400)
    assert verdicts[0].verdict == "stays" and verdicts[0].growth < 2.0, verdicts[0].deviation
    assert verdicts[2].verdict == "leaves", verdicts[2].deviation


@pytest.mark.slow
def test_six_crease_folded_branch_index_jumps_by_two():
    """n_c = 6, γ = 90°, the folded branch from O_c = 0.45: index 0, then 2 past the double branch point
    at O_c = 1.152714576 (two conjugate points entering together); the discrete Hessian (900 vertices)
    gains its two negative eigenvalues there too. Switching at the double point (Continuer.branch_start
    with multiplicity 2) leaves the folded branch onto flower-shaped equilibria in both directions."""
    scene = load_scene("annulus_2crease", ["rest.count=6", "rod.length=6", "rest.overcurvature=0.45"])
    rs, X, p = static_solution(scene, "folded")
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "folded", "overcurvature", lam_bounds=(p[0] - 1e-9, 1.2),
                  to=1.2)
    double = [s for s in br.specials if s.kind == "branch" and s.point.info.get("multiplicity") == 2]
    assert double and double[0].point.lam == pytest.approx(1.152714576, abs=1e-8)
    seen = _compare(rs, cont, br, vertices=900, lo=1.0)
    assert seen.get(0, 0) >= 1 and seen.get(2, 0) >= 1, seen
    # switching at the double point: both directions leave the folded branch onto flower-shaped states
    bp = double[0].point
    with pytest.raises(RuntimeError, match="multiplicity 2"):
        cont.branch_start(bp, 1.0)  # callers that switch everywhere (the atlas, the CLI) skip it
    assert rs.label(br.points[-1].X) != "flower"
    folded = {round(pt.lam, 9): pt.info["energy"] for pt in br.points}
    lams = np.array(sorted(folded))
    for sign in (1.0, -1.0):
        new = cont.run(cont.branch_start(bp, sign, mode=0), "switched", "overcurvature", lam_bounds=(1.0, 1.3),
                       max_steps=12)
        end = new.points[-1]
        assert rs.label(end.X) == "flower"
        assert np.max(np.abs(rs.col.residual(end.X, cont.params(end.lam)))) < 1e-8
        e_folded = np.interp(end.lam, lams, [folded[k] for k in lams])
        assert abs(end.info["energy"] - e_folded) > 1e-3 * e_folded
