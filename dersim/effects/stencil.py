"""Bend, twist and stretch of a stencil in one kernel launch (the same energies as the three effects'
own kernels, docs/performance.md §step cost).

Bend and twist read the same frames of a stencil's two edges, and each of their kernels ends in the same
chain rule (:func:`~dersim.effects.base.regauge`) and the same scatter of an 11 × 11 block
(:func:`~dersim.effects.base.scatter_stencil`, 121 atomic adds). Their sum is regauged and scattered once
here; the stretch of an edge depends on its edge vector only, so it is added to the edge-coordinate
derivatives of the stencil that owns the edge (∂/∂f of the stencil whose f it is, or ∂/∂e for an open
rod's first edge) and goes through the same scatter. Each term's energy still goes into its own slot.
The values agree with the separate kernels to round-off (the sums are taken in another order).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from dersim.effects.base import Buffers, Effect, add_diff, regauge, scatter_stencil
from dersim.effects.bend import bend_stencil, bend_stencil_law
from dersim.effects.stretch import stretch_energy, stretch_gradient, stretch_hessian
from dersim.effects.twist import twist_stencil
from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


def make_stencil_terms_kernel(tanh: bool):
    """The fused kernel with the bend effect's linear law (``tanh`` False) or its tanh law, specialized
    at code generation as :func:`dersim.effects.bend.make_bend_kernel` is."""

    @wp.kernel(module="unique", module_options=KERNEL_OPTIONS)
    def stencil_terms_kernel(
        q: wp.array(dtype=wp.float64),
        stencil_edges: wp.array2d(dtype=wp.int32),
        tangent: wp.array(dtype=wp.vec3d),
        length: wp.array(dtype=wp.float64),
        d1: wp.array(dtype=wp.vec3d),
        d2: wp.array(dtype=wp.vec3d),
        kb: wp.array(dtype=wp.vec3d),
        ref_twist: wp.array(dtype=wp.float64),
        holonomy: wp.array(dtype=wp.vec3d),
        holonomy_hess: wp.array(dtype=wp.mat33d),
        rest_kappa: wp.array(dtype=wp.vec2d),
        bend_coef: wp.array(dtype=wp.vec2d),
        voronoi: wp.array(dtype=wp.float64),
        law_ky: wp.vec2d,
        law_alpha: wp.vec2d,
        rest_twist: wp.array(dtype=wp.float64),
        twist_coef: wp.array(dtype=wp.float64),
        owns: wp.array(dtype=wp.vec2i),
        rest_length: wp.array(dtype=wp.float64),
        stretch_coef: wp.array(dtype=wp.float64),
        dofs: wp.array2d(dtype=wp.int32),
        pos: wp.array3d(dtype=wp.int32),
        slots: wp.vec3i,
        hessian: int,
        energy: wp.array(dtype=wp.float64),
        grad: wp.array(dtype=wp.float64),
        hess: wp.array(dtype=wp.float64),
    ):
        s = wp.tid()
        e = stencil_edges[s, 0]
        f = stencil_edges[s, 1]
        te = tangent[e]
        tf = tangent[f]
        ne = length[e]
        nf = length[f]
        b = kb[s]
        if wp.static(tanh):
            ob = bend_stencil_law(te, tf, ne, nf, b, d1[e], d1[f], d2[e], d2[f], rest_kappa[s], bend_coef[s],
                                  voronoi[s], law_ky, law_alpha, hessian)
        else:
            ob = bend_stencil(te, tf, ne, nf, b, d1[e], d1[f], d2[e], d2[f], rest_kappa[s], bend_coef[s],
                              hessian)
        ot = twist_stencil(b, te, tf, ne, nf, q[4 * f + 3] - q[4 * e + 3] + ref_twist[s], rest_twist[s],
                           twist_coef[s])
        wp.atomic_add(energy, slots[0], ob.value)
        wp.atomic_add(energy, slots[1], ot.value)
        o = regauge(add_diff(ob, ot), holonomy[e], holonomy[f], holonomy_hess[e], holonomy_hess[f], hessian)
        own = owns[s]
        if own[0] != 0:  # the stretch of edge e (an open rod's first edge)
            ks = stretch_coef[e]
            rest = rest_length[e]
            wp.atomic_add(energy, slots[2], stretch_energy(ne, rest, ks))
            o.ge = o.ge + stretch_gradient(te, ne, rest, ks)
            if hessian != 0:
                o.hee = o.hee + stretch_hessian(te, ne, rest, ks)
        if own[1] != 0:  # the stretch of edge f
            ks = stretch_coef[f]
            rest = rest_length[f]
            wp.atomic_add(energy, slots[2], stretch_energy(nf, rest, ks))
            o.gf = o.gf + stretch_gradient(tf, nf, rest, ks)
            if hessian != 0:
                o.hff = o.hff + stretch_hessian(tf, nf, rest, ks)
        scatter_stencil(s, o, dofs, pos, hessian, grad, hess)

    return stencil_terms_kernel


STENCIL_TERMS_KERNELS = {False: make_stencil_terms_kernel(False), True: make_stencil_terms_kernel(True)}
"""The fused kernel of the linear law (False) and of the tanh law (True)."""


def edge_owners(stencil_edges: np.ndarray, n_edges: int) -> np.ndarray | None:
    """(S, 2) int32 flags (owns e, owns f): every edge owned by exactly one stencil, as its f where it
    is some stencil's f, else as the e of its first stencil; None when some edge is in no stencil."""
    owns = np.zeros((len(stencil_edges), 2), dtype=np.int32)
    owner = np.full(n_edges, -1)
    for s, f in enumerate(stencil_edges[:, 1]):
        if owner[f] < 0:
            owner[f] = s
            owns[s, 1] = 1
    for s, e in enumerate(stencil_edges[:, 0]):
        if owner[e] < 0:
            owner[e] = s
            owns[s, 0] = 1
    return owns if np.all(owner >= 0) else None


class StencilTerms:
    """One launch for a bound bend and twist effect (and stretch, when every edge is in a stencil):
    ``members`` are the effects it replaces in :meth:`dersim.assembly.Assembly.evaluate`."""

    capturable = True

    def __init__(self, bend: Effect, twist: Effect, stretch: Effect | None) -> None:
        rod, dev = bend.rod, bend.device
        owns = edge_owners(np.asarray(rod.stencil_edges).reshape(-1, 2), rod.n_edges) if stretch else None
        if owns is None:
            stretch = None
            owns = np.zeros((rod.n_stencils, 2), dtype=np.int32)
        self.members = [m for m in (bend, twist, stretch) if m is not None]
        self.bend, self.twist, self.stretch = bend, twist, stretch
        self.owns = wp.array(owns, dtype=wp.vec2i, device=dev)
        self.slots = wp.vec3i(bend.slot, twist.slot, stretch.slot if stretch else 0)
        self.rest_length = stretch.rest_length if stretch else wp.zeros(rod.n_edges, dtype=wp.float64, device=dev)
        self.stretch_coef = stretch.stiffness if stretch else self.rest_length

    def accumulate(self, geometry, rest_kappa, buffers: Buffers, hessian: bool) -> None:
        b, t, g = self.bend, self.twist, geometry
        k0 = b._zero_kappa if rest_kappa is None else rest_kappa
        b.launch(STENCIL_TERMS_KERNELS[b.tanh], b.rod.n_stencils,
                 [g.q, b.stencil_edges, g.tangent, g.length, g.d1, g.d2, g.kb, g.ref_twist, g.holonomy,
                  g.holonomy_hess, k0, b.coef, b.voronoi, b.law_ky, b.law_alpha, t.rest_twist,
                  t.coef, self.owns, self.rest_length, self.stretch_coef, b.dofs, b.positions, self.slots,
                  int(bool(hessian))],
                 [buffers.energy, buffers.grad, buffers.hess])


def fuse(effects: list[Effect]) -> StencilTerms | None:
    """The fused launcher for bound effects that hold both bend and twist (on the same rod, with a
    stencil), else None."""
    by_name = {e.name: e for e in effects}
    bend, twist = by_name.get("bend"), by_name.get("twist")
    if bend is None or twist is None or bend.rod is not twist.rod or bend.rod.n_stencils == 0:
        return None
    stretch = by_name.get("stretch")
    return StencilTerms(bend, twist, stretch if stretch is not None and stretch.rod is bend.rod else None)
