"""Symmetry classes of the critical modes at a double branch point (statics/symmetry.py).

The orbit bookkeeping is checked against the dihedral group's theory (which half-lines carry branches,
which are copies), and the measured action on a real kernel against a case where it is exact: the planar
ring with n flat creases (γ = 180°) is O(2)-symmetric, its first mode pair enters at O_c = 0.99385940
(tests/test_stability.py), and D_n must act on that pair as the wave-number-1 representation."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from statics.continuation import Settings
from statics.route import MeshSettings, RodStatics
from statics.scenes import annulus_scene
from statics.symmetry import (_fields, _half_line_classes, _reflect, _shift, classify, dihedral_order,
                              state_asymmetry, state_isotropy)


def _classes(n, k):
    return _half_line_classes(n, k, 2.0 * math.pi * k / n)


def test_six_fold_wave_number_two_is_one_line_with_two_distinct_halves():
    """k = 2 of D_6 acts through D_3: the three fixed lines are conjugate, each fixed by a facet
    reflection and a crease reflection (s/l = 0 and 1/4: the facet at 0, the crease at 1.5 for l = 6),
    and the two halves of a line are different branches (three copies each)."""
    out = _classes(6, 2)
    assert len(out) == 2
    (a0, axes0, copies0, opp0), (a1, axes1, copies1, opp1) = out
    assert axes0 == axes1 == [("facet", 0.0), ("crease", 0.25)]
    assert copies0 == copies1 == 3 and (opp0, opp1) == (1, 0)
    assert abs(((a1 - a0) % (2 * math.pi)) - math.pi) < 1e-12


def test_six_fold_wave_number_one_has_facet_and_crease_lines():
    """k = 1 of D_6 (faithful): lines through facet middles and lines through creases are two classes,
    and each line's halves are copies (rotation by three facets is −1 on the kernel)."""
    out = _classes(6, 1)
    assert [axes for _, axes, _, _ in out] == [[("facet", 0.0)], [("crease", pytest.approx(1 / 12))]]
    assert [(copies, opp) for _, _, copies, opp in out] == [(6, 0), (6, 1)]


@pytest.mark.parametrize("n, k", [(5, 1), (5, 2), (3, 1)])
def test_odd_order_gives_the_two_halves_of_one_line(n, k):
    out = _classes(n, k)
    assert len(out) == 2 and [o[3] for o in out] == [1, 0] and [o[2] for o in out] == [n, n]


def test_reducible_pair_is_split_by_the_reflection():
    """k = n/2: T = −1 on the kernel, the classes are R's two eigenvectors (modes even and odd about a
    facet middle), each half a copy of the other."""
    out = _classes(6, 3)
    assert len(out) == 2 and [o[3] for o in out] == [0, 1] and [o[2] for o in out] == [2, 2]
    assert {kind for kind, _ in out[0][1]} == {"facet"} and {kind for kind, _ in out[1][1]} == {"crease"}


def test_dihedral_order_needs_equal_equally_spaced_creases():
    scene = annulus_scene(4, 1.0, crease_angle_deg=90.0)
    assert dihedral_order(scene) == 4
    assert dihedral_order(annulus_scene(0, 1.0)) == 0
    creases = list(scene.rest.creases)
    creases[1] = replace(creases[1], angle=math.radians(100.0))
    assert dihedral_order(replace(scene, rest=replace(scene.rest, creases=tuple(creases)))) == 0
    creases = list(scene.rest.creases)
    creases[2] = replace(creases[2], centre=2.4)
    assert dihedral_order(replace(scene, rest=replace(scene.rest, creases=tuple(creases)))) == 0


@pytest.fixture(scope="module")
def ring_double_point():
    """The ring of length 4 with 4 flat creases, continued from O_c = 0.9942 across its first double
    branch point (about 3 s)."""
    rs = RodStatics(annulus_scene(4, 0.9942), settings=Settings(ds=0.002, dlam_max=0.0005))
    cont = rs.continuer("overcurvature", rs.rod.scene_params())
    br = cont.run(cont.start_point(rs.circle_X(0.9942), 0.9942, -1.0), "circle", "overcurvature",
                  lam_bounds=(0.9935, 1.0), to=0.9935)
    (sp,) = br.specials
    assert sp.multiplicity == 2 and sp.point.lam == pytest.approx(0.99385940, abs=1e-8)
    return rs, cont, sp.point


def test_ring_pair_carries_wave_number_one(ring_double_point):
    """Measured on the kernel of G_X: T is the rotation by 2π/4 and R a reflection to round-off, the
    kernel is invariant to 1e-6 and well separated from the next mode; the classes are the lines through
    the facet middle s = 0 and through the crease s = 0.5, four copies each, both halves started."""
    rs, cont, bp = ring_double_point
    assert state_isotropy(rs.col, bp.X, 4) == [("facet", 0.0), ("rotation", 1.0), ("crease", 0.5),
                                               ("rotation", 2.0), ("facet", 1.0), ("rotation", 3.0),
                                               ("crease", 1.5)]
    ks = classify(cont, bp)
    assert ks.n == 4 and ks.k == 1 and abs(abs(ks.beta) - math.pi / 2) < 1e-9
    assert ks.defect < 1e-9 and ks.leak < 1e-6 and ks.gap > 1e4
    assert [c.axes for c in ks.classes] == [[("facet", 0.0)], [("crease", 0.5)]]
    assert [c.copies for c in ks.classes] == [4, 4]
    assert ks.starts() == [(0, 1.0, 0), (0, -1.0, 0), (1, 1.0, 1), (1, -1.0, 1)]
    # each class's direction is fixed by its reflection and moved by the others
    for c, j in zip(ks.classes, (0, 1)):
        F = _fields(rs.col, c.direction[:-1], 4)
        TjF = F if j == 0 else _shift(F)
        scale = np.max(np.abs(F))
        assert np.max(np.abs(_reflect(TjF) - F)) < 1e-6 * scale
        other = _shift(F) if j == 0 else F
        assert np.max(np.abs(_reflect(other) - F)) > 0.1 * scale
        assert abs(cont.dot(c.direction, bp.t)) < 1e-12


def test_classify_refuses_a_scene_without_the_symmetry(ring_double_point):
    rs, cont, bp = ring_double_point
    with pytest.raises(ValueError, match="not D_n-symmetric"):
        classify(cont, bp, n=1)
    with pytest.raises(ValueError, match="multiplicity 1"):
        classify(cont, replace(bp, info=dict(bp.info, multiplicity=1)))
    with pytest.raises(ValueError, match="not located"):
        classify(cont, replace(bp, info=dict(bp.info, located=False)))


@pytest.mark.slow
def test_run_statics_switches_at_a_symmetric_double_point(tmp_path):
    """``run_statics`` at the ring's double point (4 flat creases): special_points.json gives
    multiplicity 2 and the symmetry (D4, k = 1, the facet and the crease class) with the names of the
    branches started in each, both halves of both lines; branches.csv holds them. (The ring is O(2)-
    symmetric, so its bifurcating states come in a continuous family and are not followed far here:
    this checks the plumbing.) About 20 s of CPU."""
    import csv
    import json

    from statics.cli import run_statics

    scene = annulus_scene(4, 0.9942)
    rs = RodStatics(scene, settings=Settings(ds=0.002, dlam_max=0.0005))
    run_statics(scene, "overcurvature", 0.9935, tmp_path, progress=None,
                starts=[("circle", rs, rs.circle_X(0.9942), rs.rod.scene_params())])
    specials = json.loads((tmp_path / "special_points.json").read_text())
    (double,) = [sp for sp in specials if sp["branch"] == "circle"]
    assert double["multiplicity"] == 2 and double["value"] == pytest.approx(0.99385940, abs=1e-8)
    sym = double["symmetry"]
    assert (sym["group"], sym["k"]) == ("D4", 1) and sym["defect"] < 1e-9
    assert [c["axes"] for c in sym["classes"]] == [[["facet", 0.0]], [["crease", 0.5]]]
    assert [c["branches"] for c in sym["classes"]] == [["circle:bp0+", "circle:bp0-"],
                                                       ["circle:bp0c1+", "circle:bp0c1-"]]
    with open(tmp_path / "branches.csv", newline="") as fh:
        names = {r["branch"] for r in csv.DictReader(fh)}
    assert names == {"circle", "circle:bp0+", "circle:bp0-", "circle:bp0c1+", "circle:bp0c1-"}


def test_symmetric_mesh_is_dihedral_and_makes_the_pair_degenerate():
    """The D_n-symmetric collocation mesh (``statics.collocation.dihedral_mesh``, the default for equal,
    equally spaced creases): every facet meshed alike and mirror-symmetric, so on the ring of length 4
    with 4 creases at γ = 178° the creased state is T- and R-symmetric to round-off, and the first mode
    pair (k = 1) goes critical at one O_c: the double point is located with the two zeros of ς(l) within
    1e-9 of each other and D_4 acting on its kernel to 1e-8. On the mesh graded from s = 0
    (``symmetric=False``, the default before) the same state is asymmetric at 4e-7 and the continuation
    does not locate the point as double (measured: recorded unlocated). About 10 s."""
    scene = annulus_scene(4, 0.9937, crease_angle_deg=178.0)
    old = RodStatics(scene, MeshSettings(symmetric=False))
    X_old, ok, _ = old.col.newton(old.circle_X(0.9937), old.rod.scene_params())
    assert ok and min(state_asymmetry(old.col, X_old, 4)) > 1e-8

    rs = RodStatics(scene, settings=Settings(ds=0.002, dlam_max=0.0005))
    h = rs.mesh.h
    assert rs.mesh.N % 4 == 0 and np.max(np.abs(h - np.roll(h, rs.mesh.N // 4))) < 1e-15
    assert np.max(np.abs(h - h[::-1])) < 1e-15
    p = rs.rod.scene_params()
    X, ok, _ = rs.col.newton(rs.circle_X(0.9937), p)
    assert ok and max(state_asymmetry(rs.col, X, 4)) < 1e-10
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, 0.9937, -1.0), "creased", "overcurvature", lam_bounds=(0.9931, 0.9938),
                  to=0.9931)
    (sp,) = br.specials
    assert sp.multiplicity == 2 and sp.point.info["located"] and sp.point.info["split"] < 1e-9
    assert [q.info["index"] for q in (br.points[0], br.points[-1])] == [1, 3]
    ks = classify(cont, sp.point)
    assert ks.k == 1 and ks.defect < 1e-8 and ks.gap > 1e3
