"""Arclength meshes: uniform, and graded towards creases and actuation boundaries.

A mesh is the sorted array of vertex arclengths s_i in [0, l). On a closed rod there are N vertices and N
edges, the last edge running from s_{N−1} to l (≡ 0). On an open rod the N vertices span [0, l] exactly
and there are N − 1 edges.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def uniform_mesh(length: float, vertices: int, closed: bool) -> NDArray[np.float64]:
    """Equally spaced vertex arclengths; spacing l/N (closed) or l/(N − 1) (open)."""
    if closed:
        return np.arange(vertices, dtype=np.float64) * (length / vertices)
    return np.linspace(0.0, length, vertices)


def _spacing(s: NDArray[np.float64], features: NDArray[np.float64], length: float, closed: bool,
             h_min: float, ratio: float, h_far: float) -> NDArray[np.float64]:
    """Target spacing h(s) = min(h_far, h_min + (ratio − 1)·d(s)), d the distance to the nearest feature.

    An edge that starts where the spacing is h(s) has length h(s) when the edges are placed by the
    density (ratio − 1)/(ln(ratio)·h(s)) (see :func:`graded_mesh`), so the edge lengths grow exactly
    geometrically, h_min·ratio^k, away from a feature.
    """
    d = np.abs(s[:, None] - features[None, :])
    if closed:
        d = np.minimum(d, length - d)
    dist = d.min(axis=1) if features.size else np.full(s.shape, np.inf)
    return np.minimum(h_far, h_min + (ratio - 1.0) * dist)


def graded_mesh(length: float, vertices: int, closed: bool, features: list[float],
                h_min: float, ratio: float) -> NDArray[np.float64]:
    """A mesh with a vertex on every feature (and at s = 0), spacing h_min at features growing by ``ratio`` per edge.

    The far-field spacing is chosen so that the vertex count is exactly ``vertices``; between two
    consecutive features the vertices are placed by inverting the cumulative edge density
    ∫ (ratio − 1)/(ln(ratio)·h(s)) ds, the density whose edges grow by exactly ``ratio`` (∫ ds/h(s)
    would grow them by e^(ratio − 1) > ratio).  Rounding each inter-feature edge count to an integer
    rescales that interval's spacing by at most 1/(2k) for k edges in it.
    """
    feats = np.unique(np.mod(np.asarray(features, dtype=np.float64), length) if closed
                      else np.clip(np.asarray(features, dtype=np.float64), 0.0, length))
    n_edges = vertices if closed else vertices - 1
    if feats.size == 0 or h_min <= 0.0 or h_min * n_edges >= length:
        return uniform_mesh(length, vertices, closed)
    # the density is tabulated on a uniform grid plus points geometrically clustered at every
    # feature, so that a peak of width h_min is resolved however small h_min is
    near = np.geomspace(h_min / 64.0, length, 2000)
    around = (feats[:, None] + np.concatenate([-near, [0.0], near])[None, :]).ravel()
    around = np.mod(around, length) if closed else around[(around > 0.0) & (around < length)]
    fine = np.unique(np.concatenate([np.linspace(0.0, length, 20001), around]))
    growth = (ratio - 1.0) / np.log(ratio)

    def edge_count(h_far: float) -> float:
        dens = growth / _spacing(fine, feats, length, closed, h_min, ratio, h_far)
        return float(np.trapezoid(dens, fine))

    lo, hi = h_min, length
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if edge_count(mid) > n_edges:
            lo = mid
        else:
            hi = mid
    h_far = hi
    dens = growth / _spacing(fine, feats, length, closed, h_min, ratio, h_far)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(fine))])
    breaks = np.unique(np.concatenate([[0.0], feats] + ([] if closed else [[length]])))
    if closed:
        breaks = np.concatenate([breaks, [breaks[0] + length]])
        cum_ext = np.concatenate([cum, cum[-1] + cum[1:]])
        fine_ext = np.concatenate([fine, length + fine[1:]])
    else:
        cum_ext, fine_ext = cum, fine
    counts_real = np.diff(np.interp(breaks, fine_ext, cum_ext))
    counts = _round_preserving_sum(counts_real * n_edges / counts_real.sum(), n_edges)
    points = []
    for (a, b), k in zip(zip(breaks[:-1], breaks[1:]), counts):
        ca, cb = np.interp([a, b], fine_ext, cum_ext)
        targets = np.linspace(ca, cb, int(k) + 1)[:-1]
        points.append(np.interp(targets, cum_ext, fine_ext))
    s = np.concatenate(points)
    if closed:
        return np.sort(np.mod(s, length))
    return np.concatenate([s, [length]])


def _round_preserving_sum(x: NDArray[np.float64], total: int) -> NDArray[np.int64]:
    """Round to integers ≥ 1 whose sum is ``total`` (largest-remainder method)."""
    base = np.maximum(np.floor(x).astype(np.int64), 1)
    while base.sum() > total:
        base[np.argmax(base)] -= 1
    remainder = x - base
    for i in np.argsort(-remainder)[: total - int(base.sum())]:
        base[i] += 1
    return base


def edge_lengths(s: NDArray[np.float64], length: float, closed: bool) -> NDArray[np.float64]:
    """Rest edge lengths of the mesh (E,)."""
    if closed:
        return np.diff(np.concatenate([s, [length]]))
    return np.diff(s)
