"""Contact math shared by the rod–rod and rod–plane effects: the IPC barrier and the segment–segment
distance with its exact derivatives (Warp functions, float64).

Barrier (Li et al. 2020, eq. 6, written in the gap): for a gap g (length) and activation distance d̂,

    ψ(g) = −(g/d̂ − 1)² ln(g/d̂)   for 0 < g < d̂,   0 for g ≥ d̂,   +∞ for g ≤ 0,

dimensionless, C² at g = d̂ (ψ = ψ' = ψ'' = 0 there), decreasing (the contact force −∂ψ/∂g pushes
apart) and convex on (0, d̂). The effects scale it by a stiffness κ (force units: energy per length)
and a length weight ℓ, so one pair contributes κ ℓ ψ(g).

Segment–segment distance: edges a = (x0, x1), b = (x2, x3), points p(s) = x0 + s(x1 − x0) and
q(u) = x2 + u(x3 − x2), f(x, s, u) = |p(s) − q(u)|²; d² = min over (s, u) ∈ [0, 1]² of f. The
minimiser's active set names the distance type of ipc-toolkit (both parameters clamped: point–point,
one clamped: point–edge, none: edge–edge). With y the free parameters at the minimiser (s*, u*), the
envelope theorem and the implicit-function theorem give the exact derivatives of d² where the type is
locally constant (between type switches, where the Hessian jumps but the gradient is continuous):

    ∇d² = ∂f/∂x,    ∇²d² = ∂²f/∂x² − (∂²f/∂x∂y) (∂²f/∂y²)⁻¹ (∂²f/∂y∂x).

The 2 × 2 solve is used only where its determinant is resolved; parallel edges fall to the
(equal-distance) point–edge types. A point–edge pair is the same computation with edge a collapsed to
the point (x0 = x1).

Near-parallel edges: the segment–segment distance has a kink at exactly parallel, overlapping edges
(tilting one edge by ±θ brings one end or the other closer, d ≈ h − L|θ|/2), so, as in IPC, an
edge–edge barrier is multiplied by the mollifier m(χ) = (2 − χ/ε_χ) χ/ε_χ for χ < ε_χ (1 beyond),
χ = |e_a × e_b|² = |e_a|²|e_b|² − (e_a·e_b)², ε_χ = 10⁻³ |ē_a|²|ē_b|² (rest lengths), which is C¹
and vanishes at parallel edges, where the point–edge pairs take over.
"""

from __future__ import annotations

import warp as wp

from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

#: Pair Hessian block type: 12 × 12 over [x0, x1, x2, x3].
PAIR_DOFS = 12


@wp.func
def barrier(x: wp.float64) -> wp.float64:
    """ψ as a function of x = g/d̂ (x > 0): −(x − 1)² ln x on (0, 1), 0 beyond."""
    if x >= wp.float64(1.0):
        return wp.float64(0.0)
    return -(x - wp.float64(1.0)) * (x - wp.float64(1.0)) * wp.log(x)


@wp.func
def barrier_d1(x: wp.float64) -> wp.float64:
    """dψ/dx = −2(x − 1) ln x − (x − 1)²/x on (0, 1), 0 beyond (negative inside)."""
    if x >= wp.float64(1.0):
        return wp.float64(0.0)
    y = x - wp.float64(1.0)
    return -wp.float64(2.0) * y * wp.log(x) - y * y / x


@wp.func
def barrier_d2(x: wp.float64) -> wp.float64:
    """d²ψ/dx² = −2 ln x − 4(x − 1)/x + (x − 1)²/x² on (0, 1), 0 beyond (positive inside)."""
    if x >= wp.float64(1.0):
        return wp.float64(0.0)
    y = x - wp.float64(1.0)
    return -wp.float64(2.0) * wp.log(x) - wp.float64(4.0) * y / x + y * y / (x * x)


@wp.func
def clamp01(v: wp.float64) -> wp.float64:
    return wp.min(wp.max(v, wp.float64(0.0)), wp.float64(1.0))


@wp.func
def inside01(v: wp.float64) -> wp.float64:
    """1.0 when v lies strictly inside (0, 1) (the parameter is free), else 0.0."""
    if v > wp.float64(0.0) and v < wp.float64(1.0):
        return wp.float64(1.0)
    return wp.float64(0.0)


@wp.func
def segment_closest(x0: wp.vec3d, x1: wp.vec3d, x2: wp.vec3d, x3: wp.vec3d) -> wp.vec4d:
    """(s*, u*, free_s, free_u) of the closest points of segments x0x1 and x2x3 (free_*: 1.0 when that
    parameter is strictly inside (0, 1)). The interior (edge–edge) solution when it lies in the open
    square and its determinant is resolved, else the best of the four edges of the square (f is convex,
    so the minimum over the square is then on its boundary)."""
    ea = x1 - x0
    eb = x3 - x2
    w0 = x0 - x2
    A = wp.dot(ea, ea)
    B = wp.dot(ea, eb)
    C = wp.dot(eb, eb)
    D = wp.dot(ea, w0)
    E = wp.dot(eb, w0)
    det = A * C - B * B
    if det > wp.float64(1.0e-12) * A * C:
        s = (B * E - C * D) / det
        u = (A * E - B * D) / det
        if s > wp.float64(0.0) and s < wp.float64(1.0) and u > wp.float64(0.0) and u < wp.float64(1.0):
            return wp.vec4d(s, u, wp.float64(1.0), wp.float64(1.0))
    best = wp.float64(1.0e300)
    out = wp.vec4d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    for k in range(2):
        sf = wp.float64(k)
        u = clamp01((B * sf + E) / C)
        r = w0 + sf * ea - u * eb
        f = wp.dot(r, r)
        if f < best:
            best = f
            out = wp.vec4d(sf, u, wp.float64(0.0), inside01(u))
    for k in range(2):
        uf = wp.float64(k)
        s = wp.float64(0.0)
        if A > wp.float64(0.0):  # a degenerate edge a (a point: the point–edge pairs) keeps s = 0
            s = clamp01((B * uf - D) / A)
        r = w0 + s * ea - uf * eb
        f = wp.dot(r, r)
        if f < best:
            best = f
            out = wp.vec4d(s, uf, inside01(s), wp.float64(0.0))
    return out


@wp.func
def segment_distance(x0: wp.vec3d, x1: wp.vec3d, x2: wp.vec3d, x3: wp.vec3d) -> wp.float64:
    """Euclidean distance between segments x0x1 and x2x3."""
    c = segment_closest(x0, x1, x2, x3)
    r = x0 + c[0] * (x1 - x0) - x2 - c[1] * (x3 - x2)
    return wp.length(r)


@wp.func
def corner_weight(k: int, s: wp.float64, u: wp.float64) -> wp.float64:
    """c_k = ∂r/∂x_k of r = p(s) − q(u): [1 − s, s, −(1 − u), −u]."""
    if k == 0:
        return wp.float64(1.0) - s
    if k == 1:
        return s
    if k == 2:
        return u - wp.float64(1.0)
    return -u


@wp.func
def corner_sign(k: int, first: int) -> wp.float64:
    """δ_k = ∂e/∂x_k for edge a (first = 1: [−1, 1, 0, 0]) or edge b (first = 0: [0, 0, −1, 1])."""
    if first == 1:
        if k == 0:
            return wp.float64(-1.0)
        if k == 1:
            return wp.float64(1.0)
        return wp.float64(0.0)
    if k == 2:
        return wp.float64(-1.0)
    if k == 3:
        return wp.float64(1.0)
    return wp.float64(0.0)


@wp.func
def mollifier(chi: wp.float64, eps: wp.float64) -> wp.vec3d:
    """(m, dm/dχ, d²m/dχ²) of m(χ) = (2 − χ/ε) χ/ε for χ < ε, 1 beyond."""
    if chi >= eps:
        return wp.vec3d(wp.float64(1.0), wp.float64(0.0), wp.float64(0.0))
    y = chi / eps
    return wp.vec3d((wp.float64(2.0) - y) * y, wp.float64(2.0) * (wp.float64(1.0) - y) / eps,
                    -wp.float64(2.0) / (eps * eps))
