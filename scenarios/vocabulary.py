"""One state vocabulary for both engines: names of closed-strip states from the centreline alone.

Both the dynamics (vertex positions) and the statics (the collocation centreline) hand this module the
centreline sampled along s ∈ [0, l) and the scene's creases; the name depends only on geometry that a
rigid motion does not change, so the same state gets the same name from either engine and any mesh.

Every quantity is measured in the centreline's best-fit plane (normal n̂ oriented so that the curve
circulates positively about its centroid):

* K, the **covering number**: the winding number of the projected curve about its centroid;
* **planar**: every sample within 10⁻³ l of the plane;
* the **facet tilt** of each facet (the strip between two creases): the mean of σ d2·n̂ over its
  interior, with d2 the width direction and σ the creases' turning sign. The strip is a lampshade
  about n̂; the creases fold it either with the lampshade (tilt > 0: the folded state, the pyramid
  frustum, which the paper's route reaches from the cone whose κ2 has the creases' sign) or against
  it (tilt < 0: the inverted state, the facets bent back against the creases). A flat facet of a
  frustum still has a definite tilt, which is why the name does not use the sign of the facets' κ2;
* the **reflex turning** of the facets: the total negative projected turning away from the creases,
  as a fraction of the total positive turning; a convex projection has none.

The names, for an annulus with n_c creases (n_c = 0 uncreased):

============  ==========================================================================================
circle        planar, K = 1 (the stress-free state of the uncreased annulus at O_c = 1)
planar        planar, K = 1, creased
cone          spatial, K = 1, uncreased (the lampshade that leaves the circle at O_c* = 1 − b/a)
folded        spatial, K = 1, every facet tilt > 0, convex projection (the pyramid frustum)
inverted      spatial, K = 1, every facet tilt < 0
flower        spatial, K = 1, n_c ≥ 3, every facet tilt > 0, reflex parts in the projection (petals
              between the creases: the folded branch of n_c ≥ 3 at large O_c; with one or two creases
              there are no petals and such a state is still folded)
mixed         spatial, K = 1, facets of both tilts (a state with its n_c-fold symmetry broken)
loopK         K ≥ 2 and not a star: a K-fold covered ring (uncreased: always loopK)
starK         K ≥ 2, n_c > 2K, the creases on more than ⌈n_c / K⌉ directions about the centroid (each
              within ``ANGLE_MATCH``) and out at the tips (their mean distance from the centroid
              ``STAR_TIPS`` above the centreline's): a star polygon {n_c/K} whose corners are the
              creases (the five-crease star at O_c ≈ 1.5, a pentagram, is star2)
============  ==========================================================================================

Open rods are named by ``dersim.labels`` (straight, buckled±); this module is for closed annuli.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

PLANAR_TOLERANCE = 1e-3
"""Out-of-plane extent, relative to l, below which a state is planar."""
CREASE_WINDOW = 0.1
"""Half-width, in units of the facet length l / max(n_c, 1), of the window about each crease that the
facet measures leave out (clear of the crease's own width 4C + plateau)."""
REFLEX_FRACTION = 0.05
"""Reflex facet turning (relative to the positive turning) above which a projection is not convex."""
STAR_TIPS = 0.1
"""How far (relative) the creases' mean projected distance from the centroid must exceed the
centreline's mean for a K ≥ 2 state whose creases spread over many directions to be a star (its
creases are the tips) rather than a loop."""
ANGLE_MATCH = math.radians(20.0)
"""Angular tolerance (about the centroid) for creases that lie on one direction of a K-fold loop."""

def best_fit_plane(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centroid (3,) and orthonormal rows (u, v, n̂) (3, 3), n̂ oriented by the circulation of the closed
    polygon x (P, 3) about the centroid (the projected signed area is positive)."""
    centroid = x.mean(axis=0)
    _, _, vt = np.linalg.svd(x - centroid, full_matrices=False)
    p = (x - centroid) @ vt[:2].T
    area = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    if area < 0:
        vt = np.array([vt[1], vt[0], vt[2]])
    vt[2] = np.cross(vt[0], vt[1])  # SVD rows need not be right-handed: n̂ = u × v
    return centroid, vt


def covering_number(x: NDArray[np.float64]) -> int:
    """Winding number (≥ 0) of the closed polygon x (P, 3) about its centroid, in its best-fit plane."""
    centroid, frame = best_fit_plane(x)
    p = (x - centroid) @ frame[:2].T
    angle = np.arctan2(p[:, 1], p[:, 0])
    step = np.diff(np.append(angle, angle[0]))
    step = (step + np.pi) % (2.0 * np.pi) - np.pi
    return abs(int(round(step.sum() / (2.0 * np.pi))))


def out_of_plane_extent(x: NDArray[np.float64]) -> float:
    """Largest distance of a point of x (P, 3) from the best-fit plane (units of x)."""
    centroid, frame = best_fit_plane(x)
    return float(np.max(np.abs((x - centroid) @ frame[2])))


def kabsch_distance(x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    """RMS distance between two point sets (P, 3) after the best rotation and translation of y onto x
    (units of x)."""
    xc, yc = x - x.mean(axis=0), y - y.mean(axis=0)
    u, _, vt = np.linalg.svd(yc.T @ xc)
    d = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag([1.0, 1.0, d]) @ vt
    return float(np.sqrt(np.mean(np.sum((yc @ rot - xc) ** 2, axis=1))))


def periodic_interp(s: NDArray, x: NDArray, length: float, at: NDArray) -> NDArray:
    """Values (P, 3) at arclengths ``at`` (taken modulo l) by linear interpolation of the samples (s, x)
    of a closed rod (s ascending in [0, l))."""
    s_ext = np.append(s, length)
    x_ext = np.vstack([x, x[:1]])
    at = np.mod(at, length)
    return np.stack([np.interp(at, s_ext, x_ext[:, k]) for k in range(3)], axis=1)


def _signed_angle(a: NDArray, b: NDArray) -> NDArray:
    """Signed angle from 2D vectors a to b (…, 2)."""
    return np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], np.sum(a * b, axis=-1))


def describe(s: NDArray[np.float64], x: NDArray[np.float64], d2: NDArray[np.float64], length: float,
             creases: list[tuple[float, float]] | tuple[tuple[float, float], ...]) -> dict:
    """The invariants behind the name (see the module docstring): covering, planar extent (relative to
    l), facet tilts, reflex fraction, number of crease directions, and the name. ``x``, ``d2`` (P, 3) are
    the centreline and the width direction at arclengths s (P,); ``creases`` are (centre, turning sign)."""
    s = np.asarray(s, dtype=float)
    order = np.argsort(s)
    s, x, d2 = s[order], np.asarray(x, dtype=float)[order], np.asarray(d2, dtype=float)[order]
    centres = sorted(float(c) for c, _ in creases)
    n_c = len(centres)
    sigma = float(np.sign(sum(sg for _, sg in creases))) if creases else 1.0
    grid = np.linspace(0.0, length, max(2000, 400 * max(n_c, 1)), endpoint=False)
    xs = periodic_interp(s, x, length, grid)
    ws = periodic_interp(s, d2, length, grid)
    centroid, frame = best_fit_plane(xs)
    p = (xs - centroid) @ frame[:2].T
    extent = out_of_plane_extent(xs)
    covering = covering_number(xs)
    delta = CREASE_WINDOW * length / max(n_c, 1)
    away = np.ones(grid.size, dtype=bool)
    for c in centres:
        d = np.abs(grid - c)
        away &= np.minimum(d, length - d) > delta
    tilt_density = sigma * (ws @ frame[2])
    facet = np.searchsorted(centres, grid) % max(n_c, 1) if n_c else np.zeros(grid.size, dtype=int)
    tilts = [float(np.mean(tilt_density[away & (facet == k)])) for k in range(max(n_c, 1))]
    chords = np.roll(p, -1, axis=0) - p
    turn = _signed_angle(chords, np.roll(chords, -1, axis=0))
    positive = float(np.sum(np.clip(turn, 0.0, None)))
    reflex = float(-np.sum(np.clip(turn[np.roll(away, -1)], None, 0.0))) / max(positive, 1e-300)
    directions = _directions(centres, s, x, length, centroid, frame)
    radius = np.linalg.norm(p, axis=1)
    tips = 0.0
    if centres:
        at = (periodic_interp(s, x, length, np.array(centres)) - centroid) @ frame[:2].T
        tips = float(np.mean(np.linalg.norm(at, axis=1)) / np.mean(radius) - 1.0)
    info = {"covering": covering, "out_of_plane": extent / length, "facet_tilt": tilts,
            "reflex_fraction": reflex, "crease_directions": directions, "crease_tips": tips}
    info["label"] = _name(info, n_c)
    return info


def _directions(creases: list[float], s, x, length, centroid, frame) -> int:
    """Number of distinct directions (about the centroid, within ANGLE_MATCH) on which the creases lie."""
    if not creases:
        return 0
    q = (periodic_interp(s, x, length, np.array(creases)) - centroid) @ frame[:2].T
    phi = np.sort(np.mod(np.arctan2(q[:, 1], q[:, 0]), 2.0 * np.pi))
    gaps = np.diff(np.append(phi, phi[0] + 2.0 * np.pi))
    return max(1, int(np.sum(gaps > ANGLE_MATCH)))


def _name(info: dict, n_c: int) -> str:
    K = abs(info["covering"])
    if K >= 2:
        # a star polygon {n/K} needs n > 2K corners (the pentagram {5/2}); fewer creases than that on a
        # K-covered ring make corners of a loop, not the tips of a star
        spread = n_c > 2 * K and info["crease_directions"] > math.ceil(n_c / K)
        return f"star{K}" if spread and info["crease_tips"] > STAR_TIPS else f"loop{K}"
    if info["out_of_plane"] < PLANAR_TOLERANCE:
        return "planar" if n_c else "circle"
    if n_c == 0:
        return "cone"
    tilts = np.array(info["facet_tilt"])
    if np.all(tilts > 0):
        return "flower" if n_c >= 3 and info["reflex_fraction"] > REFLEX_FRACTION else "folded"
    if np.all(tilts < 0):
        return "inverted"
    return "mixed"


def label(s: NDArray[np.float64], x: NDArray[np.float64], d2: NDArray[np.float64], length: float,
          creases: list[tuple[float, float]] | tuple[tuple[float, float], ...]) -> str:
    """The state's name (see the module docstring) from the centreline x and width direction d2 (P, 3)
    at arclengths s (P,); ``creases`` are (centre, turning sign) pairs."""
    return describe(s, x, d2, length, creases)["label"]


def scene_creases(scene) -> list[tuple[float, float]]:
    """(centre, turning sign) of every crease of a Scene."""
    return [(c.centre, float(c.sign)) for c in scene.rest.creases]
