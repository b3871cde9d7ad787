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


@pytest.mark.slow
def test_one_crease_inverted_branch_across_its_fold_and_branch_point(one_crease_inverted):
    """Stable (index 0) up to the fold at 1.0119793, index 1 on the returning branch, 2 past the branch
    point at 1.0075708; the discrete index follows on every compared point, saddles included (77 s:
    slow, to keep the default run under 15 minutes; the default run keeps the n_c = 2 stable states
    (test_statics_creased) and the planar ring's saddles (test_statics))."""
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


def test_closed_tangents_close_the_ring_without_stretching():
    """The sampled start's edge directions are turned to close the ring: the gap Σ h t vanishes to
    round-off, every direction stays a unit vector, and each turns by no more than a few times the
    gap over l (a smooth correction, not a kink)."""
    from studies.discrete_stability import closed_tangents

    n = 200
    phi = 2.0 * np.pi * (np.arange(n) + 0.5) / n
    t = np.stack([-np.sin(phi), np.cos(phi), 0.05 * np.sin(3.0 * phi)], axis=1)
    t[n // 3] = [1.0, 0.0, 0.0]  # one edge misdirected, as a crease narrower than the edge leaves it
    t /= np.linalg.norm(t, axis=1)[:, None]
    h = np.full(n, 1.0 / n)
    gap = np.linalg.norm(np.sum(h[:, None] * t, axis=0))
    closed = closed_tangents(t, h)
    assert gap > 1e-3
    assert np.linalg.norm(np.sum(h[:, None] * closed, axis=0)) < 1e-14
    assert np.allclose(np.linalg.norm(closed, axis=1), 1.0, atol=1e-14)
    assert np.max(np.arccos(np.clip(np.sum(closed * t, axis=1), -1.0, 1.0))) < 5.0 * gap


def test_invariant_subspace_of_a_threefold_state():
    """The symmetric Newton's subspace on a threefold state (three creases, 201 vertices, the circle
    turned rigidly): the order and the rotation are found; every displacement B y of the subspace moves
    vertex i + 67 by R times vertex i's move and repeats the twists; the two rigid motions that commute
    with R are not in it (vertex 0 moves only radially), and nothing else is lost (rank 4·67 − 2)."""
    from dersim.model import build_model
    from studies.discrete_stability import cyclic_symmetry

    scene = load_scene("annulus_2crease", ["rest.count=3", "rod.length=3", "rod.vertices=201"])
    model = build_model(scene)
    a, b = 0.3, 0.5
    turn = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]) @ \
        np.array([[np.cos(b), -np.sin(b), 0], [np.sin(b), np.cos(b), 0], [0, 0, 1]])
    phi = 2.0 * np.pi * model.s / model.length
    r = model.length / (2.0 * np.pi)
    x = np.stack([r * np.cos(phi), r * np.sin(phi), 0.01 * np.cos(3.0 * phi)], axis=1) @ turn.T + [0.1, 0.2, 0.3]
    t = np.roll(x, -1, axis=0) - x
    d1 = np.cross(t, turn @ [0.0, 0.0, 1.0])
    d1 /= np.linalg.norm(d1, axis=1)[:, None]
    sym = cyclic_symmetry(model, x, d1)
    assert sym is not None and (sym.order, sym.shift) == (3, 67)
    assert np.allclose(np.roll(x - sym.centre, -67, axis=0), (x - sym.centre) @ sym.rotation.T, atol=1e-12)
    B = sym.basis(model, x)
    assert B.shape == (model.n_dof, 4 * 67 - 2) and np.linalg.matrix_rank(B.toarray()) == 4 * 67 - 2
    dq = B @ np.random.default_rng(1).normal(size=B.shape[1])
    dx, dth = model.positions(dq.copy()), model.thetas(dq.copy())
    assert np.allclose(np.roll(dx, -67, axis=0), dx @ sym.rotation.T, atol=1e-12)
    assert np.allclose(np.roll(dth, -67), dth, atol=1e-12)
    axis = turn @ [0.0, 0.0, 1.0]
    translation = np.zeros(model.n_dof)
    model.positions(translation)[:] = axis
    assert np.linalg.norm(translation - B @ np.linalg.lstsq(B.toarray(), translation, rcond=None)[0]) > 0.5


def test_one_crease_folded_state_converges_on_a_coarse_mesh():
    """The atlas' case: the one-crease folded state (γ = 90°) at O_c = 0.7 and, continued, 1.5, on 200
    vertices (h = 2.5 C). Before the sampled ring was closed by turning its edges the closure gap
    strained them, and Newton did not converge (index 2 and 1 at its last iterate); now it converges
    with the continuum's index 0 and an energy within 1 % (a few seconds)."""
    from scenarios.build import scene_from_dict
    from studies.discovery import annulus_data
    from studies.discrete_stability import discrete_stability_of

    rs, X, p = static_solution(scene_from_dict(annulus_data(1, 90.0, 0.7)), "folded")
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "folded", "overcurvature", lam_bounds=(0.6, 1.6), to=1.5)
    assert br.stop_reason == "target" and not br.specials
    for pt in (br.points[0], br.points[-1]):
        res = discrete_stability_of(rs, pt.X, cont.params(pt.lam), vertices=200)
        assert res.converged and res.reason == "", (pt.lam, res.reason)
        assert res.index == pt.info["index"] == 0, (pt.lam, res.eigenvalues)
        assert res.energy == pytest.approx(pt.info["energy"], rel=0.01)


@pytest.mark.slow
def test_five_crease_saddle_past_the_double_point_converges_in_the_symmetric_subspace():
    """n_c = 5 folded branch at O_c = 1.294, 0.056 past its double branch point (1.2384099), 1000
    vertices: the continuum index is 2 (a pair of conjugate points). The round-off gradient (~10⁻⁶)
    along the soft symmetry-breaking pair (eigenvalues ~10⁻³) sent the full Newton off this saddle (60
    iterations, not converged, index 0 at its last iterate); Newton in the C5-invariant subspace
    converges, and the full Hessian there has the continuum's two negative eigenvalues (34 s at load 15)."""
    from studies.discrete_stability import discrete_stability_of

    scene = load_scene("annulus_2crease", ["rest.count=5", "rod.length=5", "rest.overcurvature=0.45"])
    rs, X, p = static_solution(scene, "folded")
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "folded", "overcurvature", lam_bounds=(p[0] - 1e-9, 1.31),
                  to=1.31)
    pt = min(br.points, key=lambda q: abs(q.lam - 1.294))
    u, ok = cont.solve_fixed(np.append(pt.X, 1.294))
    assert ok
    info = rs.analyse(cont, u[:-1], 1.294)
    res = discrete_stability_of(rs, u[:-1], cont.params(1.294), vertices=1000)
    assert res.converged and res.method == "C5 subspace", res.reason
    assert res.index == info["index"] == 2, res.eigenvalues
    assert res.eigenvalues[1] < 0.0 < res.eigenvalues[2]
    assert res.energy == pytest.approx(info["energy"], rel=0.01)


@pytest.mark.slow
def test_six_crease_double_point_and_its_two_bifurcating_branches():
    """n_c = 6, γ = 90°, the folded branch from O_c = 0.45: index 0, then 2 past the double branch point
    at O_c = 1.1527235 (two conjugate points entering together); the discrete Hessian (900 vertices)
    gains its two negative eigenvalues there too. On the D_6-symmetric collocation mesh the point is
    located to 10⁻⁶: 1.1527234928 on the default mesh and 1.1527234994 with every interval halved (432
    and 864 intervals, continued from O_c = 1.13; docs/statics.md "Stability with multiplicity").

    At the double point the kernel carries the wave-number-2 class of D_6 (T rotates it by 120°): all
    fixed lines are conjugate, each fixed by the facet reflection at s = 0 and the crease reflection at
    s = 1.5, and the line's two halves are the two distinct bifurcating branches. Both are followed:
    each keeps the isotropy D_2 = {R at 0, T³, R at 1.5} and loses the one-facet rotation; at the same
    O_c their energies differ (not copies); one half has index 1, the other folds back (O_c ≈ 1.1498)
    and has index 0. Dynamics (900 vertices, a 10⁻⁴ push along the softest discrete mode, damping 0.1,
    40 time units) stay on the folded branch below the point and leave it above, leave the index-1
    half and stay on the index-0 half. 1154 s on the shared machine at load 15–20 (2026-12-22)."""
    from statics.symmetry import classify, state_isotropy
    from studies.discrete_stability import discrete_stability_of
    from studies.dynamic_stability import dynamic_verdict

    scene = load_scene("annulus_2crease", ["rest.count=6", "rod.length=6", "rest.overcurvature=0.45"])
    rs, X, p = static_solution(scene, "folded")
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "folded", "overcurvature", lam_bounds=(p[0] - 1e-9, 1.2),
                  to=1.2)
    (double,) = [s for s in br.specials if s.kind == "branch" and s.multiplicity == 2]
    bp = double.point
    assert bp.info["located"] and bp.info["bracket"] < 1e-4 and bp.info["split"] < 1e-6
    assert bp.lam == pytest.approx(1.1527235, abs=1e-6)
    seen = _compare(rs, cont, br, vertices=900, lo=1.0)
    assert seen.get(0, 0) >= 1 and seen.get(2, 0) >= 1, seen
    with pytest.raises(RuntimeError, match="multiplicity 2"):
        cont.branch_start(bp, 1.0)  # callers that switch everywhere without the classes skip it

    ks = classify(cont, bp)
    assert (ks.n, ks.k) == (6, 2) and abs(abs(ks.beta) - 2 * np.pi / 3) < 1e-3 and ks.defect < 1e-2
    assert [c.axes for c in ks.classes] == [[("facet", 0.0), ("crease", 1.5)]] * 2
    assert [c.copies for c in ks.classes] == [3, 3] and ks.starts() == [(0, 1.0, 0), (0, -1.0, 1)]
    folded = {round(pt.lam, 9): pt.info["energy"] for pt in br.points}
    lams = np.array(sorted(folded))
    halves = {}
    for line, sign, cls in ks.starts():
        new = cont.run(cont.branch_start(bp, sign, direction=ks.classes[line].direction), "switched",
                       "overcurvature", lam_bounds=(1.0, 1.3), max_steps=12)
        end = new.points[-1]
        assert np.max(np.abs(rs.col.residual(end.X, cont.params(end.lam)))) < 1e-8
        assert state_isotropy(rs.col, end.X, 6) == [("facet", 0.0), ("rotation", 3.0), ("crease", 1.5)]
        e_folded = np.interp(end.lam, lams, [folded[k] for k in lams])
        assert abs(end.info["energy"] - e_folded) > 1e-3 * e_folded
        halves[sign] = new
    down, up = sorted(halves.values(), key=lambda b: len(b.specials) == 0)
    assert [s.kind for s in down.specials] == ["fold"] and 1.149 < min(pt.lam for pt in down.points) < 1.1505
    assert down.points[-1].info["index"] == 0 and down.points[-1].lam > 1.2
    assert not up.specials and all(pt.info["index"] == 1 for pt in up.points[1:]) and up.points[-1].lam > 1.2
    lam = min(up.points[-1].lam, down.points[-1].lam)

    def energy_at(b, x):
        rising = [pt for pt in b.points if pt.info["index"] == b.points[-1].info["index"]]
        return np.interp(x, [pt.lam for pt in rising], [pt.info["energy"] for pt in rising])

    assert abs(energy_at(up, lam) - energy_at(down, lam)) > 1e-3 * energy_at(up, lam)  # distinct, not copies

    # dynamics on either side of the double point, on the folded branch and on both bifurcating branches;
    # light damping (0.1) and 40 time units, since the unstable eigenvalues are only ~ -3e-4 here
    near_119 = [min(b.points[2:], key=lambda pt: abs(pt.lam - 1.19)) for b in (up, down)]
    for pt in [br.points[double.index - 1], br.points[double.index]] + near_119:
        q = cont.params(pt.lam)
        eq = discrete_stability_of(rs, pt.X, q, vertices=900)
        assert eq.converged and eq.index == pt.info["index"], (pt.lam, eq.index, pt.info["index"])
        verdict = dynamic_verdict(rs, q, eq, vertices=900, damping=0.1, duration=40.0).verdict
        assert verdict == ("stays" if pt.info["index"] == 0 else "leaves"), (pt.lam, pt.info["index"])

def _dersim(capsys, *argv):
    from dersim.cli import main

    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_statics_reports_a_disagreement_of_the_judges(tmp_path, capsys, monkeypatch):
    """``dersim statics --discrete-index``: the second judge's index goes beside the continuum index
    (branches.csv, special points, the summary); a point where it could not decide says so in the
    column, and a disagreement away from special points is a line on stderr, an entry in the summary
    and, with --fail-on-disagreement, exit status 1. The judge here is a stand-in that disagrees on
    purpose (the real one is the slow test below), so the plumbing is checked in seconds."""
    import csv
    import json

    import studies.discrete_stability as ds
    from statics.judge import Judge

    def fake(vertices, every=1, near=3e-3):
        assert vertices == 300
        return Judge(lambda rs, X, p: None if p[0] == 0.7 else (1 if p[0] > 0.715 else 0), every, near)

    monkeypatch.setattr(ds, "discrete_judge", fake)
    argv = ["statics", "annulus_1crease_switch", "--param", "overcurvature", "--to", "0.72", "--quiet",
            "--discrete-index", "300"]
    code, out, err = _dersim(capsys, *argv, "--out", str(tmp_path / "a"), "--fail-on-disagreement")
    assert code == 1, err
    summary = json.loads(out)
    assert summary["disagreements"] and all(not d["near_special"] for d in summary["disagreements"])
    assert {(d["continuum_index"], d["discrete_index"]) for d in summary["disagreements"]} == {(0, 1)}
    assert {u["value"] for u in summary["unconverged"]} == {0.7}
    assert err.count("disagreement:") == len(summary["disagreements"]) and "did not converge" in err
    with open(tmp_path / "a" / "branches.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        value = float(r["value"])
        assert r["discrete_index"] == ("unconverged" if value == 0.7 else "1" if value > 0.715 else "0")
    code, _, _ = _dersim(capsys, *argv, "--out", str(tmp_path / "b"))
    assert code == 0  # reported, not fatal, unless asked


@pytest.mark.parametrize("args, needle", [(["--discrete-every", "2"], "only with --discrete-index"),
                                          (["--fail-on-disagreement"], "only with --discrete-index")])
def test_discrete_options_need_the_judge(tmp_path, capsys, args, needle):
    code, _, err = _dersim(capsys, "statics", "annulus_1crease_switch", "--param", "overcurvature", "--to",
                           "0.72", "--out", str(tmp_path / "o"), *args)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_discrete_index_vertex_count_is_checked(tmp_path, capsys):
    code, _, err = _dersim(capsys, "statics", "annulus_1crease_switch", "--param", "overcurvature", "--to",
                           "0.72", "--discrete-index", "2")
    assert code == 2 and "--discrete-index" in err and "[3, 5000]" in err, err


@pytest.mark.slow
def test_statics_discrete_index_with_the_discrete_hessian(tmp_path, capsys):
    """The real judge (400 vertices) on the one-crease scene from O_c = 0.7 to 0.75: both states converge
    at every judged point and agree with the continuum index (0): no disagreement, exit 0 even with
    --fail-on-disagreement. About a minute."""
    import csv
    import json

    code, out, err = _dersim(capsys, "statics", "annulus_1crease_switch", "--param", "overcurvature", "--to",
                             "0.75", "--quiet", "--discrete-index", "400", "--discrete-every", "2",
                             "--fail-on-disagreement", "--out", str(tmp_path / "o"))
    assert code == 0, err
    summary = json.loads(out)
    assert summary["disagreements"] == [] and summary["unconverged"] == []
    with open(tmp_path / "o" / "branches.csv", newline="") as fh:
        judged = [r for r in csv.DictReader(fh) if r["discrete_index"] != ""]
    assert len(judged) >= 5 and all(r["discrete_index"] == r["index"] for r in judged)
