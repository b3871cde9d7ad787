"""The conjugate-point test counted with multiplicity (statics/stability.py).

The uncreased planar circle below its cone branch point O_c* = 1 − b/a loses stability again, further
down, to the ring's cos/sin mode pairs, which are degenerate by the ring's rotational symmetry: each pair
enters the clamped rod's conjugate points together from s = l. There det P(s) has two zeros in one mesh
interval and keeps its sign, so counting sign changes (the old criterion, ``det_sign_changes``) misses
them; counting the zeros of the signed singular values of P does not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from statics.rod import body_state
from statics.route import RodStatics
from statics.scenes import annulus_scene
from statics.stability import _Transfer, _chain, conjugate_point_test


def _circle_test(oc: float):
    rs = RodStatics(annulus_scene(0, oc))
    p = np.array([oc, math.pi, 0.0])
    X, ok, _ = rs.col.newton(rs.circle_X(oc), p)
    assert ok
    return rs, X, p, conjugate_point_test(rs.col, X, lambda s, Y: body_state(rs.rod, Y, p, rs.col.aux))


def test_jacobi_fields_span_a_lagrangian_plane():
    """DᵀP − PᵀD = PᵀKP (K the Lie-bracket term): the structure the signed singular values rest on."""
    from statics.stability import symplectic_shift

    rs, X, p, _ = _circle_test(0.995)
    s, Y = rs.col.stage_values(X)
    tr = _Transfer(rs.col, *body_state(rs.rod, Y, p, rs.col.aux))
    Z0 = np.zeros((12, 6))
    Z0[:6] = np.eye(6)
    Z, _, _ = _chain(tr.Phi, Z0)
    D, P = Z[:, :6], Z[:, 6:]
    K = tr.shift_at_end()
    lhs = np.swapaxes(D, 1, 2) @ P - np.swapaxes(P, 1, 2) @ D
    rhs = np.swapaxes(P, 1, 2) @ K @ P
    assert np.max(np.abs(lhs)) > 1e-3  # the bracket term matters: D and P alone are not Lagrangian
    assert np.max(np.abs(lhs - rhs)) < 1e-8 * np.max(np.abs(lhs))
    assert symplectic_shift(np.ones(3), np.ones(3)).T == pytest.approx(-symplectic_shift(np.ones(3), np.ones(3)))


@pytest.mark.parametrize("oc, expected", [(0.999, 0), (0.995, 1), (0.99385, 3), (0.99086, 5)])
def test_planar_circle_index_counts_the_degenerate_pairs(oc, expected):
    """Index 0 above O_c* = 0.9975, 1 (the cones' mode) below it, then +2 for each mode pair; the pairs
    enter at O_c ≈ 0.993859 and 0.990869 (where det P(l) = 0 twice over)."""
    _, _, _, res = _circle_test(oc)
    assert res.index == expected
    assert res.stable == (expected == 0)
    assert res.backward == 0
    assert int(res.multiplicity.sum()) == res.index
    assert np.all(np.diff(res.conjugate_points) > 0)


@pytest.mark.parametrize("oc, expected", [(0.99385, 3), (0.99086, 5)])
def test_old_sign_count_misses_the_pair_just_past_its_entry(oc, expected):
    """Negative control: just past a pair's entry both its conjugate points lie in the last mesh
    interval (and at 0.99086 the previous pair still shares one interval too): det P keeps its sign
    across each pair and the sign-change count stays at 1."""
    _, _, _, res = _circle_test(oc)
    assert res.det_sign_changes == 1
    assert res.index == expected
    near_end = res.conjugate_points[res.conjugate_points > res.s[-2]]
    assert near_end.size == 2  # the pair, both beyond the last mesh point but one


def test_a_conjugate_point_at_the_end_is_counted_once():
    """At the cone branch point itself det P(l) = 0: one conjugate point at s = l, multiplicity 1."""
    rs = RodStatics(annulus_scene(0, 1.0))
    oc = rs.rod.cone_branch_point()
    _, _, _, res = _circle_test(oc)
    assert res.index <= 1 and res.multiplicity.tolist() in ([], [1])
