"""Broad phase: the pairs of axis-aligned boxes that overlap, by sort and sweep (host side, numpy).

The boxes are sorted once by their lower end along the axis of the widest spread; the boxes that can
overlap box k along that axis are the later ones whose lower end lies before k's upper end, found for
all k at once by one binary search, and only those candidates are tested on the other two axes. The
cost is O(n log n + K) for n boxes and K pairs overlapping along the sweep axis: for a rod's edges
(boxes of about one edge length) K grows with n, not with n², unless the rod is packed along the sweep
axis much more densely than across it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

def overlapping_pairs(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.int64]:
    """(P, 2) index pairs i < j of the boxes [lo_i, hi_i] (n, 3) that overlap (closed boxes)."""
    n = len(lo)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    axis = int(np.argmax(hi.max(axis=0) - lo.min(axis=0)))  # sweep along the widest spread
    order = np.argsort(lo[:, axis], kind="stable")
    start = lo[order, axis]
    # box order[k] overlaps, along the axis, the later boxes whose start lies in [start_k, end_k]
    count = np.searchsorted(start, hi[order, axis], side="right") - np.arange(n) - 1
    total = int(count.sum())
    if total == 0:
        return np.zeros((0, 2), dtype=np.int64)
    first = np.repeat(np.arange(n), count)
    second = first + 1 + (np.arange(total) - np.repeat(np.cumsum(count) - count, count))
    i, j = order[first], order[second]
    hit = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    i, j = i[hit], j[hit]
    return np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)


def segment_boxes(a: NDArray[np.float64], b: NDArray[np.float64], margin: float,
                  da: NDArray[np.float64] | None = None, db: NDArray[np.float64] | None = None
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Boxes (lo, hi) of segments a_k b_k (n, 3) grown by ``margin`` on every side; with displacements
    da, db the boxes of the swept segments (both ends at the start and at the end of the motion)."""
    pts = [a, b] if da is None else [a, b, a + da, b + db]
    lo = np.minimum.reduce(pts) - margin
    hi = np.maximum.reduce(pts) + margin
    return lo, hi
