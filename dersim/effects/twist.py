"""Twisting: ε_t = Σ_s ½ k_t (m_s − m̄_s)² / l̄_s with m = θ_f − θ_e + m_ref
(Bergou et al. 2008 §4.2.2, 2010 §5; gradient and Hessian in the DisMech/Jawed form)."""

from __future__ import annotations

import warp as wp

from dersim.effects.base import (Effect, StencilDiff, regauge, register_effect, scatter_stencil,
                                 square_law)
from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


@wp.func
def twist_diff(kb: wp.vec3d, te: wp.vec3d, tf: wp.vec3d, ne: wp.float64, nf: wp.float64,
               m: wp.float64) -> StencilDiff:
    """Integrated twist m and its derivatives in edge coordinates:
    ∂m/∂e = κb/(2|e|), ∂m/∂f = κb/(2|f|), ∂m/∂θ_e = −1, ∂m/∂θ_f = 1;
    ∂²m/∂e² = −¼ [κb (t_e + t̃)ᵀ + (t_e + t̃) κbᵀ]/|e|², likewise for f;
    ∂²m/∂e∂f = ½ [2/χ [t_e]ₓ − κb t̃ᵀ]/(|e||f|), χ = 1 + t_e·t_f, t̃ = (t_e + t_f)/χ."""
    chi = wp.float64(1.0) + wp.dot(te, tf)
    tt = (te + tf) / chi
    d = StencilDiff()
    d.value = m
    d.ge = kb / (wp.float64(2.0) * ne)
    d.gf = kb / (wp.float64(2.0) * nf)
    d.gte = wp.float64(-1.0)
    d.gtf = wp.float64(1.0)
    a = te + tt
    b = tf + tt
    d.hee = (wp.float64(-0.25) / (ne * ne)) * (wp.outer(kb, a) + wp.outer(a, kb))
    d.hff = (wp.float64(-0.25) / (nf * nf)) * (wp.outer(kb, b) + wp.outer(b, kb))
    d.hef = (wp.float64(0.5) / (ne * nf)) * ((wp.float64(2.0) / chi) * wp.skew(te) - wp.outer(kb, tt))
    return d


@wp.func
def twist_stencil(kb: wp.vec3d, te: wp.vec3d, tf: wp.vec3d, ne: wp.float64, nf: wp.float64,
                  m: wp.float64, rest: wp.float64, c: wp.float64) -> StencilDiff:
    """One stencil's ½ c (m − m̄)² (c = k_t/l̄, m = θ_f − θ_e + m_ref) and its derivatives with frames
    transported from the current configuration (before :func:`regauge`)."""
    return square_law(twist_diff(kb, te, tf, ne, nf, m), m - rest, c)


@wp.kernel
def twist_kernel(
    q: wp.array(dtype=wp.float64),
    stencil_edges: wp.array2d(dtype=wp.int32),
    tangent: wp.array(dtype=wp.vec3d),
    length: wp.array(dtype=wp.float64),
    kb: wp.array(dtype=wp.vec3d),
    holonomy: wp.array(dtype=wp.vec3d),
    holonomy_hess: wp.array(dtype=wp.mat33d),
    ref_twist: wp.array(dtype=wp.float64),
    rest_twist: wp.array(dtype=wp.float64),
    coef: wp.array(dtype=wp.float64),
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
    o = twist_stencil(kb[s], tangent[e], tangent[f], length[e], length[f],
                      q[4 * f + 3] - q[4 * e + 3] + ref_twist[s], rest_twist[s], coef[s])
    o = regauge(o, holonomy[e], holonomy[f], holonomy_hess[e], holonomy_hess[f], hessian)
    wp.atomic_add(energy, slot, o.value)
    scatter_stencil(s, o, dofs, pos, hessian, grad, hess)


@register_effect
class TwistEffect(Effect):
    """Twist of every stencil, stiffness ``twist_stiffness / voronoi_length``."""

    name = "twist"
    capturable = True

    def __init__(self, rod, device=None):
        super().__init__(rod, device)
        dev = self.device
        self._dofs = rod.stencil_dofs()
        self.dofs = wp.array(self._dofs, dtype=wp.int32, device=dev)
        self.stencil_edges = wp.array(rod.stencil_edges.reshape(-1, 2), dtype=wp.int32, device=dev)
        self.rest_twist = wp.array(rod.rest_twist, dtype=wp.float64, device=dev)
        self.coef = wp.array(rod.twist_stiffness / rod.voronoi_length, dtype=wp.float64, device=dev)

    def dof_stencils(self):
        return self._dofs

    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        n = self.rod.n_stencils
        if n == 0:
            return
        g = geometry
        self.launch(twist_kernel, n,
                    [g.q, self.stencil_edges, g.tangent, g.length, g.kb, g.holonomy,
                     g.holonomy_hess, g.ref_twist,
                     self.rest_twist, self.coef, self.dofs, self.positions, self.slot,
                     int(bool(hessian))],
                    [buffers.energy, buffers.grad, buffers.hess])
