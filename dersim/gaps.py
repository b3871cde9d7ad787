"""Centreline gaps measured in NumPy, apart from the contact kernels: the distance between segments and
the smallest distance between the edges of a closed polygon. Used to judge runs (a capsule of diameter
t never comes closer than t) by code that shares nothing with what it judges. Lengths in the scene's
units."""

from __future__ import annotations

import numpy as np


def segment_distances(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distances between segments p1q1 and p2q2 (rows of (n, 3) arrays): Ericson's clamped closest
    points (Real-Time Collision Detection §5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = (d1 * d1).sum(1), (d2 * d2).sum(1)
    b, c, f = (d1 * d2).sum(1), (d1 * r).sum(1), (d2 * r).sum(1)
    den = a * e - b * b
    s = np.where(den > 1e-14 * a * e, np.clip((b * f - c * e) / np.where(den > 0.0, den, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / e
    s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip((b * s + f) / e, 0.0, 1.0)
    return np.linalg.norm(p1 + d1 * s[:, None] - p2 - d2 * t[:, None], axis=1)


def ring_min_distance(x: np.ndarray, min_separation: int = 3) -> float:
    """Smallest centreline distance between edges of a closed polygon x (N, 3) at least
    ``min_separation`` edges apart along it."""
    n = len(x)
    i, j = np.triu_indices(n, 1)
    keep = np.minimum(j - i, n - (j - i)) >= min_separation
    a, b = x, np.roll(x, -1, axis=0)
    return float(segment_distances(a[i[keep]], b[i[keep]], a[j[keep]], b[j[keep]]).min())
