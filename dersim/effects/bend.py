"""Anisotropic bending: ε_b = Σ_s ½ [a (κ1 − κ̄1)² + b (κ2 − κ̄2)²] / l̄_s
with κ1 = ½ κb·(d1_e + d1_f), κ2 = ½ κb·(d2_e + d2_f), κb = 2 t_e × t_f/(1 + t_e·t_f)
(Bergou et al. 2008 §4.2.1 with the paper's κ1 ↔ a, κ2 ↔ b; docs/design.md §3).  Gradient and Hessian of each
component k = ½ κb·(D_e + D_f) are the DisMech/Jawed forms written for a general director D
(D = d1 for κ1, d2 for κ2) with P = ∂D/∂θ (d2 for κ1, −d1 for κ2).

The stiffnesses (a, b) are per stencil, so a profile B(s) along the rod (SI §6, eq. S12) is a per-stencil
factor on them (``dersim.stiffness_profile``). The nonlinear moment law of SI §6, M = a f(κ) with

    f(κ) = κ_y tanh(κ/κ_y) + α κ,   energy a l̄ F(κ),  F(κ) = κ_y² log cosh(κ/κ_y) + ½ α κ²  (F′ = f),

acts on the pointwise elastic curvature κ = (κ_k − κ̄_k)/l̄ of a component k (1/length; κ_k is the
integrated discrete curvature above, κ̄_k its rest value), for the components a
:class:`~dersim.effects.base.MomentLaw` names; the others stay linear (F = ½ κ², the energy above). κ_y is
in 1/length, α is dimensionless: at small κ the law is linear with stiffness (1 + α) a."""

from __future__ import annotations

import numpy as np
import warp as wp

from dersim.effects.base import (Effect, StencilDiff, add_diff, regauge, register_effect, scalar_law,
                                 scatter_stencil, square_law)
from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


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
def logcosh(u: wp.float64) -> wp.float64:
    """log cosh u without overflow or cancellation: its Taylor series to u¹⁰ below |u| = 0.05 (next
    term < 4×10⁻¹⁶ relative), |u| + log(1 + e^{−2|u|}) − log 2 above."""
    a = wp.abs(u)
    if a < wp.float64(0.05):
        u2 = a * a
        return u2 * (wp.float64(0.5) + u2 * (wp.float64(-1.0 / 12.0) + u2 * (wp.float64(1.0 / 45.0)
                     + u2 * (wp.float64(-17.0 / 2520.0) + u2 * wp.float64(31.0 / 14175.0)))))
    return a + wp.log(wp.float64(1.0) + wp.exp(wp.float64(-2.0) * a)) - wp.float64(0.6931471805599453)


@wp.func
def law_factors(r: wp.float64, c: wp.float64, lbar: wp.float64, ky: wp.float64, al: wp.float64
                ) -> wp.vec3d:
    """(φ, φ′, φ″) of one component's energy φ(r) in its elastic integrated curvature r = κ_k − κ̄_k:
    c l̄² F(r/l̄) (c = a/l̄) with the tanh law when κ_y > 0, else ½ c r²."""
    if ky > wp.float64(0.0):
        x = r / lbar
        u = x / ky
        th = wp.tanh(u)
        value = c * lbar * lbar * (ky * ky * logcosh(u) + wp.float64(0.5) * al * x * x)
        return wp.vec3d(value, c * lbar * (ky * th + al * x), c * (wp.float64(1.0) - th * th + al))
    return wp.vec3d(wp.float64(0.5) * c * r * r, c * r, c)


@wp.func
def add_weighted_hessian(o: StencilDiff, b: wp.vec3d, te: wp.vec3d, tf: wp.vec3d, ne: wp.float64,
                         nf: wp.float64, d1e: wp.vec3d, d1f: wp.vec3d, d2e: wp.vec3d, d2f: wp.vec3d,
                         w1: wp.float64, w2: wp.float64, hessian: int) -> StencilDiff:
    """o plus w1 ∇²κ1 + w2 ∇²κ2 (when ``hessian``): every term of ∇²k is linear in (D, P) (k itself
    is), so the weighted sum is ∇² of the component with the combined director w1 d1 + w2 d2, computed
    once."""
    if hessian != 0:
        kw = curvature_diff(b, te, tf, ne, nf, w1 * d1e + w2 * d2e, w1 * d1f + w2 * d2f,
                            w1 * d2e - w2 * d1e, w1 * d2f - w2 * d1f, 1)
        o = add_curvature_hessian(o, kw)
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
    return add_weighted_hessian(o, b, te, tf, ne, nf, d1e, d1f, d2e, d2f, c[0] * r1, c[1] * r2, hessian)


@wp.func
def bend_stencil_law(te: wp.vec3d, tf: wp.vec3d, ne: wp.float64, nf: wp.float64, b: wp.vec3d,
                     d1e: wp.vec3d, d1f: wp.vec3d, d2e: wp.vec3d, d2f: wp.vec3d, k0: wp.vec2d,
                     c: wp.vec2d, lbar: wp.float64, ky: wp.vec2d, al: wp.vec2d, hessian: int
                     ) -> StencilDiff:
    """:func:`bend_stencil` with the tanh law (κ_y = ``ky``, α = ``al``) on the components whose
    κ_y > 0, the others linear; l̄ = ``lbar``."""
    k1 = curvature_diff(b, te, tf, ne, nf, d1e, d1f, d2e, d2f, 0)
    k2 = curvature_diff(b, te, tf, ne, nf, d2e, d2f, -d1e, -d1f, 0)
    f1 = law_factors(k1.value - k0[0], c[0], lbar, ky[0], al[0])
    f2 = law_factors(k2.value - k0[1], c[1], lbar, ky[1], al[1])
    o = add_diff(scalar_law(k1, f1[0], f1[1], f1[2]), scalar_law(k2, f2[0], f2[1], f2[2]))
    return add_weighted_hessian(o, b, te, tf, ne, nf, d1e, d1f, d2e, d2f, f1[1], f2[1], hessian)


def make_bend_kernel(tanh: bool):
    """The bend kernel for the linear law (``tanh`` False) or the tanh law: one definition specialized
    at code generation (``wp.static``), each in its own module, compiled at its first launch; the
    linear one runs :func:`bend_stencil` alone and ignores ``voronoi``, ``law_ky``, ``law_alpha``."""

    @wp.kernel(module="unique", module_options=KERNEL_OPTIONS)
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
        voronoi: wp.array(dtype=wp.float64),
        law_ky: wp.vec2d,
        law_alpha: wp.vec2d,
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
        if wp.static(tanh):
            o = bend_stencil_law(tangent[e], tangent[f], length[e], length[f], kb[s], d1[e], d1[f], d2[e],
                                 d2[f], rest_kappa[s], coef[s], voronoi[s], law_ky, law_alpha, hessian)
        else:
            o = bend_stencil(tangent[e], tangent[f], length[e], length[f], kb[s], d1[e], d1[f], d2[e],
                             d2[f], rest_kappa[s], coef[s], hessian)
        o = regauge(o, holonomy[e], holonomy[f], holonomy_hess[e], holonomy_hess[f], hessian)
        wp.atomic_add(energy, slot, o.value)
        scatter_stencil(s, o, dofs, pos, hessian, grad, hess)

    return bend_kernel


BEND_KERNELS = {False: make_bend_kernel(False), True: make_bend_kernel(True)}
"""The bend kernel of the linear law (False) and of the tanh law (True)."""


@register_effect
class BendEffect(Effect):
    """Anisotropic bending of every stencil; stiffness (a, b)/l̄ per stencil, the moment law
    ``rod.bend_law`` (a :class:`~dersim.effects.base.MomentLaw`, or None: linear).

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
        self.voronoi = wp.array(rod.voronoi_length, dtype=wp.float64, device=dev)
        law = rod.bend_law
        self.tanh = law is not None
        self.law_ky = wp.vec2d(*(law.kappa_y if law else (0.0, 0.0)))
        self.law_alpha = wp.vec2d(*(law.alpha if law else (0.0, 0.0)))
        self._zero_kappa = wp.array(np.zeros((rod.n_stencils, 2)), dtype=wp.vec2d, device=dev)

    def dof_stencils(self):
        return self._dofs

    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        n = self.rod.n_stencils
        if n == 0:
            return
        g = geometry
        k0 = self._zero_kappa if rest_kappa is None else rest_kappa
        self.launch(BEND_KERNELS[self.tanh], n,
                    [self.stencil_edges, g.tangent, g.length, g.d1, g.d2, g.kb, g.holonomy,
                     g.holonomy_hess, k0, self.coef, self.voronoi, self.law_ky, self.law_alpha,
                     self.dofs, self.positions, self.slot,
                     int(bool(hessian))],
                    [buffers.energy, buffers.grad, buffers.hess])
