"""Gravity: ε_g = −Σ_i m_i g·x_i (linear in the positions: constant gradient, no Hessian)."""

from __future__ import annotations

import numpy as np
import warp as wp

from dersim.effects.base import Effect, register_effect
from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


@wp.func
def gravity_energy(x: wp.vec3d, m: wp.float64, g: wp.vec3d) -> wp.float64:
    """−m g·x."""
    return -m * wp.dot(g, x)


@wp.kernel
def gravity_kernel(
    q: wp.array(dtype=wp.float64),
    mass: wp.array(dtype=wp.float64),
    g: wp.vec3d,
    slot: int,
    energy: wp.array(dtype=wp.float64),
    grad: wp.array(dtype=wp.float64),
):
    i = wp.tid()
    x = wp.vec3d(q[4 * i], q[4 * i + 1], q[4 * i + 2])
    m = mass[i]
    wp.atomic_add(energy, slot, gravity_energy(x, m, g))
    for k in range(3):
        wp.atomic_add(grad, 4 * i + k, -m * g[k])


@register_effect
class GravityEffect(Effect):
    """Uniform gravity g on lumped vertex masses (``RodArrays.gravity``, default (0, 0, −1))."""

    name = "gravity"
    capturable = True

    def __init__(self, rod, device=None):
        super().__init__(rod, device)
        g = np.array([0.0, 0.0, -1.0]) if rod.gravity is None else np.asarray(rod.gravity, float)
        self.g = wp.vec3d(*g)
        self.mass = wp.array(rod.vertex_mass, dtype=wp.float64, device=self.device)

    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        if self.rod.n_vertices == 0 or not any(self.g):
            return
        self.launch(gravity_kernel, self.rod.n_vertices,
                    [geometry.q, self.mass, self.g, self.slot],
                    [buffers.energy, buffers.grad])
