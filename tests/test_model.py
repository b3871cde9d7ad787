"""The discrete model: meshes, and rest curvature integrated exactly from Δ over Voronoi cells."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dersim.mesh import edge_lengths, graded_mesh
from dersim.model import build_model
from dersim.rest_curvature import turning_to_discrete
from scenarios.annulus import actuated_segments, creased_annulus
from scenarios.schedule import constant


def crease_turning(model, centre, halfwidth):
    """Sum of ψ2 over the stencils whose vertex lies within ``halfwidth`` of ``centre`` (periodic)."""
    s_c = model.s[model.stencil_vertices[:, 1]]
    d = np.abs(s_c - centre)
    d = np.minimum(d, model.scene.rod.length - d)
    return model.rest.base_turning[d < halfwidth, 1].sum()


@pytest.mark.parametrize("vertices", [40, 97, 150, 233])
@pytest.mark.parametrize("angle", [30.0, 90.0, 150.0])
def test_crease_keeps_exact_turning_on_any_coarse_mesh(vertices, angle):
    scene = creased_annulus(2, 0.7, angle, C=0.002, vertices=vertices)
    model = build_model(scene)
    assert model.rest_length.min() > 4 * 0.002  # spacing larger than the crease
    for crease in scene.rest.creases:
        psi = crease_turning(model, crease.centre, 2.0 * model.rest_length.max() + 12 * crease.C)
        assert abs(psi - (math.pi - math.radians(angle))) < 1e-9


def test_discrete_measure_turns_by_exactly_psi():
    psi = np.array([[0.3, 0.0], [0.0, 1.2], [0.4, -2.5], [1e-12, 0.0]])
    kappa = turning_to_discrete(psi)
    mag = np.linalg.norm(kappa, axis=1)
    assert np.allclose(2.0 * np.arctan(0.5 * mag), np.linalg.norm(psi, axis=1), rtol=1e-14, atol=1e-20)
    assert np.allclose(kappa / mag[:, None], psi / np.linalg.norm(psi, axis=1)[:, None])
    with pytest.raises(ValueError, match="not below π"):
        turning_to_discrete(np.array([[0.0, math.pi]]))


def test_overcurvature_turning_sums_to_two_pi_oc():
    for oc in (0.5, 1.0, 3.0):
        model = build_model(creased_annulus(3, oc, 90.0, vertices=120))
        assert abs(model.rest.base_turning[:, 0].sum() - 2 * math.pi * oc) < 1e-12
        assert abs(model.voronoi_length.sum() - 3.0) < 1e-12


def test_graded_mesh_puts_vertex_on_crease_and_refines_there():
    scene = creased_annulus(3, 0.7, 90.0, vertices=120, rod={"mesh": "graded"})
    model = build_model(scene)
    h = model.rest_length
    for crease in scene.rest.creases:
        k = np.argmin(np.abs(model.s - crease.centre))
        assert abs(model.s[k] - crease.centre) < 1e-12
        assert h[k] < 0.6 * h.max()
    assert abs(h.sum() - 3.0) < 1e-12


def test_pointwise_sampling_is_the_inexact_comparison_case():
    exact = build_model(creased_annulus(1, 0.7, 90.0, vertices=101))
    point = build_model(creased_annulus(1, 0.7, 90.0, vertices=101, rest={"sampling": "pointwise"}))
    target = math.pi / 2
    assert abs(exact.rest.base_turning[:, 1].sum() - target) < 1e-9
    assert abs(point.rest.base_turning[:, 1].sum() - target) > 1e-3


def test_actuation_adds_kappa20a_of_turning_per_segment():
    segs = actuated_segments(1, 1, 0.5, kappa20a=constant(0.8))
    model = build_model(creased_annulus(1, 0.7, 90.0, vertices=120, actuation=segs))
    assert model.rest.actuation_turning.shape == (1, model.n_stencils)
    assert abs(model.rest.actuation_turning.sum() - 1.0) < 1e-9
    psi = model.rest.turning(np.array([0.8]))
    assert abs(psi[:, 1].sum() - (math.pi / 2 + 0.8)) < 1e-9


def _edges_for_pure_grading(feats, length, closed, h_min, ratio):
    """Edges a mesh needs when the spacing grows as h_min·ratio^k from every feature and is never
    capped: ln(1 + (ratio − 1)·d/h_min)/ln(ratio) edges cover a distance d from a feature."""
    f = np.sort(np.asarray(feats))
    grow = lambda d: np.log1p((ratio - 1.0) * d / h_min) / np.log(ratio)  # noqa: E731
    gaps = np.diff(np.concatenate([f, [f[0] + length]])) if closed else np.diff(f)
    total = float(np.sum(2.0 * grow(0.5 * gaps)))
    if not closed:
        total += float(grow(f[0]) + grow(length - f[-1]))
    return total


GRID = 1e-4  # relative error of the mesher's tabulated edge density (trapezoid on its clustered grid)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(8, 200), ratio=st.floats(1.05, 2.0), fill=st.floats(0.02, 1.5),
       feat=st.lists(st.floats(0.05, 0.95), min_size=1, max_size=3, unique=True))
def test_graded_mesh_properties(n, ratio, fill, feat):
    """A vertex on every feature, spacing h_min next to it, neighbouring edges within the grading ratio.

    Grading is possible when the features are apart (gaps ≥ 10 h_min), the vertices suffice for pure
    geometric grading, and the mean spacing l/E ≥ ratio·h_min (so the far field, which is at least
    the mean, is coarser than the second edge out from a feature).  Margins, from the method: each
    interval between breaks (s = 0, the features, l on an open rod) gets an integer count k of edges
    where the density asks for x ∈ (k − 1, k + 1), so each of its edges spans δ = x/k ∈ (δ−, δ+) =
    ((k − 1)/k, (k + 1)/k) units of the geometric density: neighbours differ by ratio^δ, and the edge
    at a feature has length h_min·f(δ), f(δ) = (ratio^δ − 1)/(ratio − 1).  GRID covers the tabulation.
    """
    hmin = fill / (ratio * n)  # fill ≤ 1: the mean spacing is at least ratio·h_min
    f = np.sort(np.asarray(feat))
    gaps = np.diff(np.concatenate([[0.0], f, [1.0]]))
    grow = lambda d: (ratio ** d - 1.0) / (ratio - 1.0)  # noqa: E731
    for closed in (True, False):
        s = graded_mesh(1.0, n, closed, feat, hmin, ratio)
        assert s.size == n
        h = edge_lengths(s, 1.0, closed)
        assert np.all(h > 0)
        assert abs(h.sum() - 1.0) < 1e-12
        assert s[0] == 0.0
        if not closed:
            assert s[-1] == 1.0
        n_edges = h.size
        possible = (gaps.min() >= 10 * hmin and ratio * hmin * n_edges <= 1.0
                    and _edges_for_pure_grading(f, 1.0, closed, hmin, ratio) <= 0.9 * n_edges)
        if not possible:
            continue
        breaks = np.concatenate([[0.0], f, [1.0]])
        interval = np.searchsorted(breaks, s[:n_edges], side="right") - 1  # interval of each edge
        k = np.bincount(interval, minlength=breaks.size - 1)[interval]
        d_lo, d_hi = (k - 1) / k, (k + 1) / k
        for c in f:
            j = int(np.argmin(np.abs(s - c)))
            assert abs(s[j] - c) < 1e-12
            for e in (j - 1, j):  # the edges on either side of the feature vertex
                assert grow(d_lo[e]) * (1 - GRID) <= h[e] / hmin <= grow(d_hi[e]) * (1 + GRID)
        prev = np.roll(np.arange(n_edges), 1) if closed else np.arange(n_edges - 1)
        nxt = np.arange(n_edges) if closed else prev + 1
        growth = np.maximum(h[nxt] / h[prev], h[prev] / h[nxt])
        d_max = np.maximum(d_hi[nxt], d_hi[prev])
        across = ratio ** d_max * grow(d_max) / grow(np.minimum(d_lo[nxt], d_lo[prev]))
        bound = np.where(interval[nxt] == interval[prev], ratio ** d_max, across) * (1 + GRID)
        assert np.all(growth <= bound)
