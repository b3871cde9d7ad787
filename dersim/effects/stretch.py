"""Stretching: ε_s = Σ_j ½ k_s |ē_j| (|e_j|/|ē_j| − 1)²  (Bergou et al. 2010, eq. 1 with the
axial strain of each edge; docs/design.md §3)."""

from __future__ import annotations

import warp as wp

from dersim.effects.base import Effect, register_effect
from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


@wp.func
def stretch_energy(ell: wp.float64, rest: wp.float64, ks: wp.float64) -> wp.float64:
    """½ k_s |ē| (|e|/|ē| − 1)²."""
    eps = ell / rest - wp.float64(1.0)
    return wp.float64(0.5) * ks * rest * eps * eps


@wp.func
def stretch_gradient(t: wp.vec3d, ell: wp.float64, rest: wp.float64, ks: wp.float64) -> wp.vec3d:
    """∂ε/∂e = k_s (|e|/|ē| − 1) t."""
    return ks * (ell / rest - wp.float64(1.0)) * t


@wp.func
def stretch_hessian(t: wp.vec3d, ell: wp.float64, rest: wp.float64, ks: wp.float64) -> wp.mat33d:
    """∂²ε/∂e² = k_s [ t tᵀ/|ē| + (|e|/|ē| − 1)(I − t tᵀ)/|e| ]."""
    eps = ell / rest - wp.float64(1.0)
    tt = wp.outer(t, t)
    return ks * (tt / rest + (eps / ell) * (wp.identity(n=3, dtype=wp.float64) - tt))


@wp.kernel
def stretch_kernel(
    tangent: wp.array(dtype=wp.vec3d),
    length: wp.array(dtype=wp.float64),
    rest_length: wp.array(dtype=wp.float64),
    stiffness: wp.array(dtype=wp.float64),
    dofs: wp.array2d(dtype=wp.int32),
    pos: wp.array3d(dtype=wp.int32),
    slot: int,
    hessian: int,
    energy: wp.array(dtype=wp.float64),
    grad: wp.array(dtype=wp.float64),
    hess: wp.array(dtype=wp.float64),
):
    j = wp.tid()
    t = tangent[j]
    ell = length[j]
    rest = rest_length[j]
    ks = stiffness[j]
    wp.atomic_add(energy, slot, stretch_energy(ell, rest, ks))
    g = stretch_gradient(t, ell, rest, ks)
    for i in range(3):
        wp.atomic_add(grad, dofs[j, i], -g[i])
        wp.atomic_add(grad, dofs[j, 3 + i], g[i])
    if hessian != 0:
        h = stretch_hessian(t, ell, rest, ks)
        for a in range(3):
            for b in range(3):
                wp.atomic_add(hess, pos[j, a, b], h[a, b])
                wp.atomic_add(hess, pos[j, 3 + a, 3 + b], h[a, b])
                wp.atomic_add(hess, pos[j, a, 3 + b], -h[a, b])
                wp.atomic_add(hess, pos[j, 3 + a, b], -h[a, b])


@register_effect
class StretchEffect(Effect):
    """Axial stretching of every edge; local DoFs [x_a(3), x_b(3)]."""

    name = "stretch"
    capturable = True

    def __init__(self, rod, device=None):
        super().__init__(rod, device)
        dev = self.device
        self._dofs = rod.edge_dofs()
        self.dofs = wp.array(self._dofs, dtype=wp.int32, device=dev)
        self.rest_length = wp.array(rod.rest_length, dtype=wp.float64, device=dev)
        self.stiffness = wp.array(rod.stretch_stiffness, dtype=wp.float64, device=dev)

    def dof_stencils(self):
        return self._dofs

    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        n = self.rod.n_edges
        if n == 0:
            return
        self.launch(stretch_kernel, n,
                    [geometry.tangent, geometry.length, self.rest_length, self.stiffness,
                     self.dofs, self.positions, self.slot, int(bool(hessian))],
                    [buffers.energy, buffers.grad, buffers.hess])
