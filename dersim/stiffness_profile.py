"""The bending-stiffness profile B(s) of SI §6 per stencil, and the moment law the bend effect reads.

B(s) is the scene's ``[bending]`` profile (``scenarios.spec.BendingSpec``): base + Σ_j (v_j − base)
(l_e − l_b)_j Δ_{C_j}^{(l_b,l_e)_j}(s) (eq. S12 with base = w_c/w, plateaus of value 1 between the
creases), or a piecewise-linear table. Stencil c gets the harmonic mean over its Voronoi cell,

    B_c = (hi − lo) / ∫_lo^hi ds / B(s),

the cell's exact bending compliance where the moment is constant across it (it is continuous, M′ = N2
bounded, while κ = M/B jumps with B). A jump of B inside a cell then costs O(h²) in the clamped ribbon's
buckling load instead of the O(h) of the pointwise or the arithmetic mean (docs/scenes.md,
``[bending]``). The integral is taken piecewise between the cell's breaks: the table's knots (each
piece in closed form, B linear there) or, for the segments, the points l ± k C (k = 0, 1, 3, 8, 20, 40)
around every plateau edge l, with 20-point Gauss–Legendre on each piece (Δ's edges are tanh steps, flat
to 10⁻³⁴ beyond 40 C). On a closed rod B is periodic.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dersim.effects.base import MomentLaw
from scenarios.delta import delta
from scenarios.spec import BendingSpec

EDGE_BREAKS = np.array([-40.0, -20.0, -8.0, -3.0, -1.0, 0.0, 1.0, 3.0, 8.0, 20.0, 40.0])
"""Break points around a plateau edge, in units of its C."""

GAUSS_POINTS = 20
CHUNK = 2048
"""Cells integrated at once (bounds the work arrays to CHUNK × breaks × GAUSS_POINTS)."""


def moment_law(bending: BendingSpec) -> MomentLaw | None:
    """The bend effect's law: None for the linear one, else κ_y and α on the named components."""
    if bending.law == "linear":
        return None
    on = [name in bending.components for name in ("kappa1", "kappa2")]
    return MomentLaw(kappa_y=tuple(bending.kappa_y if k else 0.0 for k in on),
                     alpha=tuple(bending.alpha if k else 0.0 for k in on))


def profile(bending: BendingSpec, s: NDArray[np.float64], length: float, closed: bool
            ) -> NDArray[np.float64]:
    """B(s) at arclengths s (periodic in l on a closed rod)."""
    s = np.asarray(s, dtype=np.float64)
    if bending.table_s:
        x = np.mod(s, length) if closed else s
        return np.interp(x, bending.table_s, bending.table_values)
    out = np.full(s.shape, bending.base)
    images = (-length, 0.0, length) if closed else (0.0,)
    for seg in bending.segments:
        for shift in images:
            plateau = (seg.end - seg.begin) * delta(s - shift, seg.begin, seg.end, seg.C)
            out += (seg.value - bending.base) * plateau
    return out


def cell_stiffness(bending: BendingSpec, lo: NDArray[np.float64], hi: NDArray[np.float64], length: float,
                   closed: bool) -> NDArray[np.float64]:
    """B_c, the harmonic mean of B(s) over each cell [lo, hi] (cells may reach past 0 or l on a
    closed rod)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    compliance = np.concatenate([_compliance(bending, lo[i:i + CHUNK], hi[i:i + CHUNK], length, closed)
                                 for i in range(0, lo.size, CHUNK)]) if lo.size else np.zeros(0)
    return (hi - lo) / compliance


def _compliance(bending, lo, hi, length, closed) -> NDArray[np.float64]:
    """∫_lo^hi ds / B(s) per cell."""
    images = np.array([-length, 0.0, length]) if closed else np.zeros(1)
    if bending.table_s:
        knots = (np.asarray(bending.table_s)[None, :] + images[:, None]).ravel()
    else:
        edges = np.array([[seg.begin, seg.end, seg.C] for seg in bending.segments]).reshape(-1, 3)
        points = edges[:, :2, None] + EDGE_BREAKS[None, None, :] * edges[:, 2, None, None]
        knots = (points.ravel()[:, None] + images[None, :]).ravel()
    breaks = np.sort(np.concatenate([lo[:, None], hi[:, None],
                                     np.clip(knots[None, :], lo[:, None], hi[:, None])], axis=1), axis=1)
    u, v = breaks[:, :-1], breaks[:, 1:]
    if bending.table_s:
        bu, bv = profile(bending, u, length, closed), profile(bending, v, length, closed)
        d = (bv - bu) / bu
        small = np.abs(d) < 1e-8
        ratio = np.where(small, 1.0 - 0.5 * d, np.log1p(np.where(small, 0.0, d)) / np.where(small, 1.0, d))
        return np.sum((v - u) / bu * ratio, axis=1)
    x, w = np.polynomial.legendre.leggauss(GAUSS_POINTS)
    mid, half = 0.5 * (u + v), 0.5 * (v - u)
    nodes = mid[..., None] + half[..., None] * x
    return np.sum(half * np.sum(w / profile(bending, nodes, length, closed), axis=-1), axis=1)
