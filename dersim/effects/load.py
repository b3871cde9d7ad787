"""Point loads: ε_F = −Σ_i F_i·x_i for constant forces F_i (world axes) at the vertices (linear in the
positions: constant gradient, no Hessian)."""

from __future__ import annotations

import numpy as np
import warp as wp

from dersim.effects.base import Effect, register_effect

wp.set_module_options({"enable_backward": False})


@wp.kernel
def load_kernel(
    q: wp.array(dtype=wp.float64),
    force: wp.array(dtype=wp.vec3d),
    slot: int,
    energy: wp.array(dtype=wp.float64),
    grad: wp.array(dtype=wp.float64),
):
    i = wp.tid()
    x = wp.vec3d(q[4 * i], q[4 * i + 1], q[4 * i + 2])
    f = force[i]
    wp.atomic_add(energy, slot, -wp.dot(f, x))
    for k in range(3):
        wp.atomic_add(grad, 4 * i + k, -f[k])


@register_effect
class LoadEffect(Effect):
    """The scene's [[load]] point forces (``RodArrays.point_force``, (N, 3))."""

    name = "load"

    def __init__(self, rod, device=None):
        super().__init__(rod, device)
        force = np.zeros((rod.n_vertices, 3)) if rod.point_force is None else rod.point_force
        self.force = wp.array(np.asarray(force, np.float64), dtype=wp.vec3d, device=self.device)

    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        if self.rod.n_vertices == 0:
            return
        self.launch(load_kernel, self.rod.n_vertices, [geometry.q, self.force, self.slot],
                    [buffers.energy, buffers.grad])
