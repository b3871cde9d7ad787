"""Anisotropic bending: ε_b = Σ_s ½ [a (κ1 − κ̄1)² + b (κ2 − κ̄2)²] / l̄_s
with κ1 = ½ κb·(d1_e + d1_f), κ2 = ½ κb·(d2_e + d2_f), κb = 2 t_e × t_f/(1 + t_e·t_f)
(Bergou et al. 2008 §4.2.1 with the paper's κ1 ↔ a, κ2 ↔ b; docs/design.md §3).  Gradient and Hessian of each
component k = ½ κb·(D_e + D_f) are the DisMech/Jawed forms written for a general director D
(D = d1 for κ1, d2 for κ2) with P = ∂D/∂θ (d2 for κ1, −d1 for κ2)."""

from __future__ import annotations

import numpy as np
import warp as wp

from dersim.effects.base import (Effect, StencilDiff, add_diff, regauge, register_effect,
                                 scatter_stencil, square_law)

wp.set_module_options({"enable_backward": False})


@wp.func
def curvature_diff(kb: wp.vec3d, te: wp.vec3d, tf: wp.vec3d, ne: wp.float64, nf: wp.float64,
                   de: wp.vec3d, df: wp.vec3d, pe: wp.vec3d, pf: wp.vec3d, hessian: int) -> StencilDiff:
    """k = ½ κb·(D_e + D_f) and its derivatives (χ = 1 + t_e·t_f, t̃ = (t_e+t_f)/χ, D̃ = (D_e+D_f)/χ):
    ∂k/∂e = (−k t̃ + t_f × D̃)/|e|,  ∂k/∂f = (−k t̃ − t_e × D̃)/|f|,  ∂k/∂θ = ½ κb·P;
    ∂²k/∂e² = [2k t̃t̃ᵀ − A t̃ᵀ − t̃ Aᵀ]/|e|² − k (I − t_e t_eᵀ)/(χ|e|²) + (κb D_eᵀ + D_e κbᵀ)/(4|e|²),
    ∂²k/∂f² = [2k t̃t̃ᵀ + B t̃ᵀ + t̃ Bᵀ]/|f|² − k (I − t_f t_fᵀ)/(χ|f|²) + (κb D_fᵀ + D_f κbᵀ)/(4|f|²),
    ∂²k/∂e∂f = −k (I + t_e t_fᵀ)/(χ|e||f|) + [2k t̃t̃ᵀ − A t̃ᵀ + t̃ Bᵀ − [D̃]ₓ]/(|e||f|),
    with A = t_f × D̃, B = t_e × D̃;  ∂²k/∂e∂θ = (−(∂k/∂θ) t̃ + t_f × P/χ)/|e|,
    ∂²k/∂f∂θ = (−(∂k/∂θ) t̃ − t_e × P/χ)/|f|,  ∂²k/∂θ_e² = −½ κb·D_e,  ∂²k/∂θ_e∂θ_f = 0."""
    one = wp.float64(1.0)
    half = wp.float64(0.5)
    chi = one + wp.dot(te, tf)
    tt = (te + tf) / chi
    dt = (de + df) / chi
    k = half * wp.dot(kb, de + df)
    A = wp.cross(tf, dt)
    B = wp.cross(te, dt)
    d = StencilDiff()
    d.value = k
    d.ge = (A - k * tt) / ne
    d.gf = (-k * tt - B) / nf
    d.gte = half * wp.dot(kb, pe)
    d.gtf = half * wp.dot(kb, pf)
    if hessian != 0:
        eye = wp.identity(n=3, dtype=wp.float64)
        two = wp.float64(2.0)
        q = wp.float64(0.25)
        ktt = (two * k) * wp.outer(tt, tt)
        Att = wp.outer(A, tt)
        Btt = wp.outer(B, tt)
        ne2 = ne * ne
        nf2 = nf * nf
        d.hee = (ktt - Att - wp.transpose(Att)) / ne2 - (k / (chi * ne2)) * (eye - wp.outer(te, te)) \
            + (q / ne2) * (wp.outer(kb, de) + wp.outer(de, kb))
        d.hff = (ktt + Btt + wp.transpose(Btt)) / nf2 - (k / (chi * nf2)) * (eye - wp.outer(tf, tf)) \
            + (q / nf2) * (wp.outer(kb, df) + wp.outer(df, kb))
        d.hef = (-k / (chi * ne * nf)) * (eye + wp.outer(te, tf)) \
            + (ktt - Att + wp.transpose(Btt) - wp.skew(dt)) / (ne * nf)
        d.he_te = (wp.cross(tf, pe) / chi - d.gte * tt) / ne
        d.he_tf = (wp.cross(tf, pf) / chi - d.gtf * tt) / ne
        d.hf_te = (-d.gte * tt - wp.cross(te, pe) / chi) / nf
        d.hf_tf = (-d.gtf * tt - wp.cross(te, pf) / chi) / nf
        d.htt_ee = -half * wp.dot(kb, de)
        d.htt_ff = -half * wp.dot(kb, df)
    return d


@wp.func
def add_curvature_hessian(o: StencilDiff, h: StencilDiff) -> StencilDiff:
    """o with h's second derivatives added (h's value and gradient ignored)."""
    o.hee = o.hee + h.hee
    o.hef = o.hef + h.hef
    o.hff = o.hff + h.hff
    o.he_te = o.he_te + h.he_te
    o.he_tf = o.he_tf + h.he_tf
    o.hf_te = o.hf_te + h.hf_te
    o.hf_tf = o.hf_tf + h.hf_tf
    o.htt_ee = o.htt_ee + h.htt_ee
    o.htt_ff = o.htt_ff + h.htt_ff
    return o


@wp.func
def bend_stencil(te: wp.vec3d, tf: wp.vec3d, ne: wp.float64, nf: wp.float64, b: wp.vec3d,
                 d1e: wp.vec3d, d1f: wp.vec3d, d2e: wp.vec3d, d2f: wp.vec3d, k0: wp.vec2d, c: wp.vec2d,
                 hessian: int) -> StencilDiff:
    """One stencil's ½ [a (κ1 − κ̄1)² + b (κ2 − κ̄2)²]/l̄ (c = (a, b)/l̄, k0 = κ̄) and its derivatives
    with frames transported from the current configuration (before :func:`regauge`)."""
    # κ1: D = d1, P = d2;  κ2: D = d2, P = −d1 (first derivatives only)
    k1 = curvature_diff(b, te, tf, ne, nf, d1e, d1f, d2e, d2f, 0)
    k2 = curvature_diff(b, te, tf, ne, nf, d2e, d2f, -d1e, -d1f, 0)
    r1 = k1.value - k0[0]
    r2 = k2.value - k0[1]
    o = add_diff(square_law(k1, r1, c[0]), square_law(k2, r2, c[1]))
    if hessian != 0:
        # Σ_k c_k r_k ∇²k: every term of ∇²k is linear in (D, P) (k itself is), so the weighted sum
        # is ∇² of the component with the combined director w1 d1 + w2 d2, computed once.
        w1 = c[0] * r1
        w2 = c[1] * r2
        kw = curvature_diff(b, te, tf, ne, nf, w1 * d1e + w2 * d2e, w1 * d1f + w2 * d2f,
                            w1 * d2e - w2 * d1e, w1 * d2f - w2 * d1f, 1)
        o = add_curvature_hessian(o, kw)
    return o


@wp.kernel
def bend_kernel(
    stencil_edges: wp.array2d(dtype=wp.int32),
    tangent: wp.array(dtype=wp.vec3d),
    length: wp.array(dtype=wp.float64),
    d1: wp.array(dtype=wp.vec3d),
    d2: wp.array(dtype=wp.vec3d),
    kb: wp.array(dtype=wp.vec3d),
    holonomy: wp.array(dtype=wp.vec3d),
    holonomy_hess: wp.array(dtype=wp.mat33d),
    rest_kappa: wp.array(dtype=wp.vec2d),
    coef: wp.array(dtype=wp.vec2d),
    dofs: wp.array2d(dtype=wp.int32),
    pos: wp.array3d(dtype=wp.int32),
    slot: int,
    hessian: int,
    energy: wp.array(dtype=wp.float64),
    grad: wp.array(dtype=wp.float64),
    hess: wp.array(dtype=wp.float64),
):
    s = wp.tid()
    e = stencil_edges[s, 0]
    f = stencil_edges[s, 1]
    o = bend_stencil(tangent[e], tangent[f], length[e], length[f], kb[s], d1[e], d1[f], d2[e], d2[f],
                     rest_kappa[s], coef[s], hessian)
    o = regauge(o, holonomy[e], holonomy[f], holonomy_hess[e], holonomy_hess[f], hessian)
    wp.atomic_add(energy, slot, o.value)
    scatter_stencil(s, o, dofs, pos, hessian, grad, hess)


@register_effect
class BendEffect(Effect):
    """Anisotropic bending of every stencil; stiffness (a, b)/l̄ per stencil.

    ``rest_kappa`` passed to :meth:`accumulate`: (S,) vec2d device array (κ̄1, κ̄2), integrated rest
    curvature per stencil, or None for zero.
    """

    name = "bend"
    capturable = True

    def __init__(self, rod, device=None):
        super().__init__(rod, device)
        dev = self.device
        self._dofs = rod.stencil_dofs()
        self.dofs = wp.array(self._dofs, dtype=wp.int32, device=dev)
        self.stencil_edges = wp.array(rod.stencil_edges.reshape(-1, 2), dtype=wp.int32, device=dev)
        coef = rod.bend_stiffness / rod.voronoi_length[:, None]
        self.coef = wp.array(coef, dtype=wp.vec2d, device=dev)
        self._zero_kappa = wp.array(np.zeros((rod.n_stencils, 2)), dtype=wp.vec2d, device=dev)

    def dof_stencils(self):
        return self._dofs

    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        n = self.rod.n_stencils
        if n == 0:
            return
        g = geometry
        k0 = self._zero_kappa if rest_kappa is None else rest_kappa
        self.launch(bend_kernel, n,
                    [self.stencil_edges, g.tangent, g.length, g.d1, g.d2, g.kb, g.holonomy,
                     g.holonomy_hess, k0, self.coef, self.dofs, self.positions, self.slot,
                     int(bool(hessian))],
                    [buffers.energy, buffers.grad, buffers.hess])
