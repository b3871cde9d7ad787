"""State labels from geometric invariants that do not change under rigid motion.

A closed rod's label is its covering number — the winding number of the centreline about its centroid
in the best-fit plane (1 for a circle or a folded/inverted annulus, 2 for a doubly covered loop, …) —
with "planar" or "spatial" by the out-of-plane extent relative to the rod length. An open rod is
"straight" or "buckled+"/"buckled-" by the sign of its largest deflection normal to the chord.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dersim.model import Model

PLANAR_TOLERANCE = 1e-3


def best_fit_plane(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centroid and the right-singular vectors (rows: in-plane u, in-plane v, normal) of points (N, 3)."""
    centroid = x.mean(axis=0)
    _, _, vt = np.linalg.svd(x - centroid, full_matrices=False)
    return centroid, vt


def covering_number(x: NDArray[np.float64]) -> int:
    """Winding number of a closed polygon about its centroid, projected on its best-fit plane."""
    centroid, vt = best_fit_plane(x)
    p = (x - centroid) @ vt[:2].T
    angle = np.arctan2(p[:, 1], p[:, 0])
    step = np.diff(np.concatenate([angle, angle[:1]]))
    step = (step + np.pi) % (2.0 * np.pi) - np.pi
    return abs(int(round(step.sum() / (2.0 * np.pi))))


def out_of_plane_extent(x: NDArray[np.float64]) -> float:
    """Largest distance of a vertex from the best-fit plane."""
    centroid, vt = best_fit_plane(x)
    return float(np.max(np.abs((x - centroid) @ vt[2])))


def state_label(model: Model, q: NDArray[np.float64]) -> str:
    """A rigid-motion-invariant label of the configuration q."""
    x = np.array(model.positions(q))
    scale = model.length
    if model.closed:
        flat = out_of_plane_extent(x) < PLANAR_TOLERANCE * scale
        return f"covers{covering_number(x)}-{'planar' if flat else 'spatial'}"
    chord = x[-1] - x[0]
    chord = chord / np.linalg.norm(chord)
    offsets = (x - x[0]) - np.outer((x - x[0]) @ chord, chord)
    dist = np.linalg.norm(offsets, axis=1)
    k = int(np.argmax(dist))
    if dist[k] < PLANAR_TOLERANCE * scale:
        return "straight"
    return "buckled+" if offsets[k, 2] + offsets[k, 1] >= 0.0 else "buckled-"
