"""Contact with a rigid plane (a table): ε_p = Σ_i κ ℓ_i ψ((n·x_i − c − t/2)/d̂).

The plane is n·x = c (``ContactParameters.plane_normal`` n, unit, and ``plane_offset`` c); the rod is
the capsule of diameter t, whose distance to a plane is attained at a vertex, so each vertex i carries
the barrier ψ of :mod:`dersim.effects.contact_barrier` on its gap n·x_i − c − t/2, weighted by its
Voronoi length ℓ_i (half of each adjacent rest edge) and the stiffness κ. Its Hessian κ ℓ_i ψ''/d̂² n nᵀ
is positive semidefinite and sits in the vertex's own 3 × 3 block, so it joins the fixed CSR pattern
like the other effects. A gap ≤ 0 makes the energy +∞; :meth:`PlaneEffect.step_bound` keeps every step
short of it.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from dersim.ccd import plane_bound
from dersim.effects.base import Effect, register_effect
from dersim.effects.contact_barrier import barrier, barrier_d1, barrier_d2
from dersim.effects.contact_params import vertex_positions
from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def plane_kernel(
    q: wp.array(dtype=wp.float64),
    weight: wp.array(dtype=wp.float64),
    normal: wp.vec3d,
    offset: wp.float64,
    activation: wp.float64,
    stiffness: wp.float64,
    pos: wp.array3d(dtype=wp.int32),
    slot: int,
    hessian: int,
    energy: wp.array(dtype=wp.float64),
    grad: wp.array(dtype=wp.float64),
    hess: wp.array(dtype=wp.float64),
):
    i = wp.tid()
    x = wp.vec3d(q[4 * i], q[4 * i + 1], q[4 * i + 2])
    g = wp.dot(normal, x) - offset  # offset includes the radius t/2
    y = g / activation
    if g <= wp.float64(0.0) or y >= wp.float64(1.0):
        return
    w = stiffness * weight[i]
    wp.atomic_add(energy, slot, w * barrier(y))
    e_g = w * barrier_d1(y) / activation
    for a in range(3):
        wp.atomic_add(grad, 4 * i + a, e_g * normal[a])
    if hessian != 0:
        h = (w * barrier_d2(y) / (activation * activation)) * wp.outer(normal, normal)
        for a in range(3):
            for b in range(3):
                wp.atomic_add(hess, pos[i, a, b], h[a, b])


@register_effect
class PlaneEffect(Effect):
    """The rod (capsule of diameter t) resting on, or bouncing off, a rigid plane."""

    name = "plane"

    def __init__(self, rod, device=None):
        super().__init__(rod, device)
        if rod.contact is None:
            raise ValueError("the plane effect needs RodArrays.contact (ContactParameters)")
        p = rod.contact
        self.params = p
        self.normal = np.asarray(p.plane_normal, dtype=np.float64)
        if not np.linalg.norm(self.normal) > 0.0:
            raise ValueError(f"effects.plane_normal = {list(p.plane_normal)}: must be a nonzero vector")
        self.offset = p.plane_offset + 0.5 * p.thickness
        n = rod.n_vertices
        self._dofs = (4 * np.arange(n)[:, None] + np.arange(3)).astype(np.int32)
        ell = np.zeros(n)
        np.add.at(ell, rod.edge_vertices[:, 0], 0.5 * rod.rest_length)
        np.add.at(ell, rod.edge_vertices[:, 1], 0.5 * rod.rest_length)
        self.weight = wp.array(ell, dtype=wp.float64, device=self.device)
        self._constants = [wp.vec3d(*self.normal), wp.float64(self.offset), wp.float64(p.activation),
                           wp.float64(p.stiffness)]

    def dof_stencils(self):
        return self._dofs

    def gaps(self, q: np.ndarray) -> np.ndarray:
        """Each vertex's gap n·x − c − t/2 at q (n_dof,) (length; negative: below the table)."""
        return vertex_positions(q, self.rod.n_vertices) @ self.normal - self.offset

    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        self.launch(plane_kernel, self.rod.n_vertices,
                    [geometry.q, self.weight, *self._constants, self.positions, self.slot,
                     int(bool(hessian))],
                    [buffers.energy, buffers.grad, buffers.hess])
        if np.min(self.gaps(geometry.q.numpy())) <= 0.0:
            energy = buffers.energy.numpy()
            energy[self.slot] = np.inf
            if not self.device.is_cpu:
                buffers.energy.assign(energy)

    def min_gap(self, q: np.ndarray) -> float:
        """The smallest vertex gap to the plane at q (length)."""
        return float(np.min(self.gaps(q)))

    def step_bound(self, q: np.ndarray, dq: np.ndarray) -> float:
        """Largest fraction ≤ 1 of the step dq from q along which no vertex gap closes by more than
        90 % (exact: the gaps are linear in the step)."""
        n = self.rod.n_vertices
        return plane_bound(self.gaps(q), vertex_positions(dq, n) @ self.normal)
