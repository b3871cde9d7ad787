"""Continuous collision detection: how far along a displacement the contact gaps stay open.

Edge–edge and point–edge (a collapsed edge): additive CCD (Li, Kaufman, Jiang 2021, "Codimensional incremental potential contact",
Algorithm 1) for capsules of diameter ξ: with the pair's displacements made relative (their mean
removed) and l_p = max(|p0|, |p1|) + max(|p2|, |p3|) bounding how fast the distance can change, it
advances by steps 0.9·gap/l_p (the first (1 − s)·gap/l_p, which leaves at least s·gap₀), each of
which cannot close the gap, until the gap falls below s·gap₀; the time before that step is returned. It is conservative: along the whole
returned fraction of the motion the gap stays above s·gap₀ > 0, so no step it allows can cross.
Vertex–plane: the gap is linear in the step, so the bound (1 − s)·gap/(−n·Δx) is exact.
"""

from __future__ import annotations

import numpy as np
import warp as wp
from numpy.typing import NDArray

from dersim.effects.contact_barrier import segment_distance
from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

#: Fraction of the current gap a step may close (ACCD's s).
GAP_FRACTION = 0.1
#: Iteration cap of one pair's advancement (the bound found so far is returned, still conservative).
MAX_ADVANCES = 10_000


@wp.func
def vertex(q: wp.array(dtype=wp.float64), i: int) -> wp.vec3d:
    return wp.vec3d(q[4 * i], q[4 * i + 1], q[4 * i + 2])


@wp.kernel
def edge_edge_ccd_kernel(
    q: wp.array(dtype=wp.float64),
    dq: wp.array(dtype=wp.float64),
    quads: wp.array2d(dtype=wp.int32),
    thickness: wp.float64,
    fraction: wp.float64,
    t_max: wp.float64,
    toi: wp.array(dtype=wp.float64),
):
    k = wp.tid()
    v0 = quads[k, 0]
    v1 = quads[k, 1]
    v2 = quads[k, 2]
    v3 = quads[k, 3]
    x0 = vertex(q, v0)
    x1 = vertex(q, v1)
    x2 = vertex(q, v2)
    x3 = vertex(q, v3)
    p0 = vertex(dq, v0)
    p1 = vertex(dq, v1)
    p2 = vertex(dq, v2)
    p3 = vertex(dq, v3)
    mean = wp.float64(0.25) * (p0 + p1 + p2 + p3)
    p0 = p0 - mean
    p1 = p1 - mean
    p2 = p2 - mean
    p3 = p3 - mean
    lp = wp.max(wp.length(p0), wp.length(p1)) + wp.max(wp.length(p2), wp.length(p3))
    if lp <= wp.float64(0.0):
        toi[k] = t_max
        return
    gap = segment_distance(x0, x1, x2, x3) - thickness
    if gap <= wp.float64(0.0):
        toi[k] = wp.float64(0.0)
        return
    target = fraction * gap
    t = wp.float64(0.0)
    step = (wp.float64(1.0) - fraction) * gap / lp
    for _ in range(MAX_ADVANCES):
        x0 = x0 + step * p0
        x1 = x1 + step * p1
        x2 = x2 + step * p2
        x3 = x3 + step * p3
        gap = segment_distance(x0, x1, x2, x3) - thickness
        if t > wp.float64(0.0) and gap < target:  # the first advance is safe by construction
            toi[k] = t
            return
        t = t + step
        if t >= t_max:
            toi[k] = t_max
            return
        step = wp.float64(0.9) * gap / lp
    toi[k] = t


def quad_bound(q: NDArray[np.float64], dq: NDArray[np.float64], quads: NDArray[np.int32],
               thickness: float, device, t_max: float = 1.0) -> float:
    """The largest fraction α ≤ t_max of the displacement dq from q (n_dof,) that keeps every pair's
    capsule gap above ``GAP_FRACTION`` of its value at q (quads: (P, 4) vertices [x0, x1, x2, x3] of
    segment pairs; a point–edge pair has x0 = x1)."""
    if len(quads) == 0:
        return t_max
    toi = wp.zeros(len(quads), dtype=wp.float64, device=device)
    wp.launch(edge_edge_ccd_kernel, dim=len(quads),
              inputs=[wp.array(q, dtype=wp.float64, device=device),
                      wp.array(dq, dtype=wp.float64, device=device),
                      wp.array(quads, dtype=wp.int32, device=device),
                      wp.float64(thickness), wp.float64(GAP_FRACTION), wp.float64(t_max)],
              outputs=[toi], device=device)
    return float(np.min(toi.numpy()))


def plane_bound(gap: NDArray[np.float64], rate: NDArray[np.float64], t_max: float = 1.0) -> float:
    """The largest α ≤ t_max with every vertex gap + α·rate ≥ GAP_FRACTION·gap (gap > 0 (n,), rate
    = n·Δx (n,))."""
    closing = rate < 0.0
    if not np.any(closing):
        return t_max
    return float(min(t_max, np.min((1.0 - GAP_FRACTION) * gap[closing] / -rate[closing])))
