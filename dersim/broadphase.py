"""Broad phase: the pairs of axis-aligned boxes that overlap, on a uniform grid (host side, numpy).

Each box is filed under the grid cell of its lower corner, with the cell size the largest box extent,
so a box spans at most two cells per axis and two boxes can overlap only when their cells are
neighbours (27 offsets). Sorting the cell keys once and finding each neighbour cell's range by binary
search makes the cost O(n log n + candidates) for n boxes of similar size (a rod's edges), instead of
the O(n²) of testing every pair.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

_OFFSETS = np.array(list(itertools.product((-1, 0, 1), repeat=3)), dtype=np.int64)


def overlapping_pairs(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.int64]:
    """(P, 2) index pairs i < j of the boxes [lo_i, hi_i] (n, 3) that overlap (closed boxes), sorted."""
    n = len(lo)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    extent = float(np.max(hi - lo))
    origin = lo.min(axis=0)
    cell = extent if extent > 0.0 else max(float(np.max(hi.max(axis=0) - origin)), 1.0)
    c = np.floor((lo - origin) / cell).astype(np.int64) + 1  # ≥ 1, so a −1 offset stays ≥ 0
    dims = c.max(axis=0) + 2
    stride = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    key = c @ stride
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    first, second = [], []
    for off in _OFFSETS:
        nk = key + off @ stride
        start = np.searchsorted(sorted_key, nk, side="left")
        count = np.searchsorted(sorted_key, nk, side="right") - start
        total = int(count.sum())
        if total == 0:
            continue
        i = np.repeat(np.arange(n), count)
        run = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
        j = order[np.repeat(start, count) + run]
        keep = i < j
        first.append(i[keep])
        second.append(j[keep])
    if not first:
        return np.zeros((0, 2), dtype=np.int64)
    i = np.concatenate(first)
    j = np.concatenate(second)
    hit = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    pairs = np.stack([i[hit], j[hit]], axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def segment_boxes(a: NDArray[np.float64], b: NDArray[np.float64], margin: float,
                  da: NDArray[np.float64] | None = None, db: NDArray[np.float64] | None = None
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Boxes (lo, hi) of segments a_k b_k (n, 3) grown by ``margin`` on every side; with displacements
    da, db the boxes of the swept segments (both ends at the start and at the end of the motion)."""
    pts = [a, b] if da is None else [a, b, a + da, b + db]
    lo = np.minimum.reduce(pts) - margin
    hi = np.maximum.reduce(pts) + margin
    return lo, hi
