"""Rod–rod self-contact: an IPC log-barrier on the gap between capsules of diameter t around
non-adjacent edges (Li et al. 2020; the codimensional form for rods, Li et al. 2021).

ε_c = Σ over pairs (a, b) of κ ℓ_ab ψ((d_ab − t)/d̂),  ℓ_ab = ½(|ē_a| + |ē_b|),

with d_ab the segment–segment distance of the edges' centrelines, ψ the barrier of
:mod:`dersim.effects.contact_barrier`, t = ``ContactParameters.thickness``, d̂ its ``activation`` and
κ its ``stiffness``; pairs closer than ``exclusion`` along the rod (always those sharing a vertex) are
left out. Only pairs within t + d̂ contribute; they are found by the grid broad phase
(:mod:`dersim.broadphase`), so the cost grows with the number of edges and of close pairs, not with
their square. A gap ≤ 0 (overlapping capsules) makes the energy +∞, which the line search rejects and
the CCD bound (:meth:`ContactEffect.step_bound`) never lets happen.

The pairs couple DoFs far apart along the rod, so their Hessian cannot live in the fixed CSR pattern:
each active pair's exact 12 × 12 Hessian (over its four vertices' positions) is computed by the same
kernel as the energy and gradient, projected onto the positive semidefinite cone (eigenvalues clipped
at 0, as in IPC), and handed to the solver as COO triplets (:meth:`ContactEffect.pair_hessian`).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from dersim.broadphase import overlapping_pairs, segment_boxes
from dersim.ccd import edge_edge_bound
from dersim.effects.base import Effect, register_effect
from dersim.effects.contact_params import vertex_positions
from dersim.effects.contact_barrier import (barrier, barrier_d1, barrier_d2, corner_sign,
                                            corner_weight, segment_closest)

wp.set_module_options({"enable_backward": False})


@wp.kernel
def pair_kernel(
    q: wp.array(dtype=wp.float64),
    pairs: wp.array2d(dtype=wp.int32),
    edge_vertices: wp.array2d(dtype=wp.int32),
    weight: wp.array(dtype=wp.float64),
    thickness: wp.float64,
    activation: wp.float64,
    stiffness: wp.float64,
    slot: int,
    hessian: int,
    energy: wp.array(dtype=wp.float64),
    grad: wp.array(dtype=wp.float64),
    blocks: wp.array3d(dtype=wp.float64),
    gap: wp.array(dtype=wp.float64),
):
    k = wp.tid()
    v = wp.vec4i(edge_vertices[pairs[k, 0], 0], edge_vertices[pairs[k, 0], 1],
                 edge_vertices[pairs[k, 1], 0], edge_vertices[pairs[k, 1], 1])
    x0 = wp.vec3d(q[4 * v[0]], q[4 * v[0] + 1], q[4 * v[0] + 2])
    x1 = wp.vec3d(q[4 * v[1]], q[4 * v[1] + 1], q[4 * v[1] + 2])
    x2 = wp.vec3d(q[4 * v[2]], q[4 * v[2] + 1], q[4 * v[2] + 2])
    x3 = wp.vec3d(q[4 * v[3]], q[4 * v[3] + 1], q[4 * v[3] + 2])
    c = segment_closest(x0, x1, x2, x3)
    s = c[0]
    u = c[1]
    ea = x1 - x0
    eb = x3 - x2
    r = x0 + s * ea - x2 - u * eb
    f = wp.dot(r, r)
    d = wp.sqrt(f)
    g = d - thickness
    gap[k] = g
    x = g / activation
    if g <= wp.float64(0.0) or x >= wp.float64(1.0):
        return
    w = stiffness * weight[k]
    wp.atomic_add(energy, slot, w * barrier(x))
    e_d = w * barrier_d1(x) / activation  # ∂ε/∂d
    for i in range(4):
        gi = (e_d * corner_weight(i, s, u) / d) * r  # ∂ε/∂x_i = e_d ∇d, ∇d = c_i r / d
        for a in range(3):
            wp.atomic_add(grad, 4 * v[i] + a, gi[a])
    if hessian == 0:
        return
    e_dd = w * barrier_d2(x) / (activation * activation)
    # inverse of ∂²f/∂y² over the free parameters y ⊂ (s, u): [[2A, −2B], [−2B, 2C]]
    A2 = wp.float64(2.0) * wp.dot(ea, ea)
    C2 = wp.float64(2.0) * wp.dot(eb, eb)
    B2 = -wp.float64(2.0) * wp.dot(ea, eb)
    i00 = wp.float64(0.0)
    i01 = wp.float64(0.0)
    i11 = wp.float64(0.0)
    if c[2] > wp.float64(0.5) and c[3] > wp.float64(0.5):
        det = A2 * C2 - B2 * B2
        i00 = C2 / det
        i01 = -B2 / det
        i11 = A2 / det
    elif c[2] > wp.float64(0.5):
        i00 = wp.float64(1.0) / A2
    elif c[3] > wp.float64(0.5):
        i11 = wp.float64(1.0) / C2
    alpha = (e_dd - e_d / d) / (wp.float64(4.0) * f)  # ∇²ε = α ∇f∇fᵀ + β ∇²f
    beta = e_d / (wp.float64(2.0) * d)
    eye = wp.identity(n=3, dtype=wp.float64)
    for i in range(4):
        ci = corner_weight(i, s, u)
        fsi = wp.float64(2.0) * (ci * ea + corner_sign(i, 1) * r)  # ∂²f/∂x_i∂s
        fui = -wp.float64(2.0) * (ci * eb + corner_sign(i, 0) * r)  # ∂²f/∂x_i∂u
        for j in range(4):
            cj = corner_weight(j, s, u)
            fsj = wp.float64(2.0) * (cj * ea + corner_sign(j, 1) * r)
            fuj = -wp.float64(2.0) * (cj * eb + corner_sign(j, 0) * r)
            hf = (wp.float64(2.0) * ci * cj) * eye - i00 * wp.outer(fsi, fsj) \
                - i01 * (wp.outer(fsi, fuj) + wp.outer(fui, fsj)) - i11 * wp.outer(fui, fuj)
            m = (alpha * wp.float64(4.0) * ci * cj) * wp.outer(r, r) + beta * hf
            for a in range(3):
                for b in range(3):
                    blocks[k, 3 * i + a, 3 * j + b] = m[a, b]


def project_psd(blocks: np.ndarray) -> np.ndarray:
    """Each symmetric block (P, n, n) with its negative eigenvalues set to zero."""
    sym = 0.5 * (blocks + np.swapaxes(blocks, 1, 2))
    lam, vec = np.linalg.eigh(sym)
    return (vec * np.maximum(lam, 0.0)[:, None, :]) @ np.swapaxes(vec, 1, 2)


@register_effect
class ContactEffect(Effect):
    """Self-contact between non-adjacent edges of one rod (capsules of diameter t)."""

    name = "contact"

    def __init__(self, rod, device=None):
        super().__init__(rod, device)
        if rod.contact is None:
            raise ValueError("the contact effect needs RodArrays.contact (ContactParameters)")
        self.params = rod.contact
        ev = rod.edge_vertices.astype(np.int64)
        self._ev = ev
        self.edge_vertices = wp.array(rod.edge_vertices.astype(np.int32), dtype=wp.int32,
                                      device=self.device)
        L = rod.rest_length
        self._start = np.concatenate([[0.0], np.cumsum(L)[:-1]])
        self._rest = L
        self._total = float(L.sum())
        self.margin = 0.5 * (self.params.thickness + self.params.activation)
        self._pair_dofs: np.ndarray | None = None
        self._pair_blocks: np.ndarray | None = None
        self.last_gap = np.inf
        #: Clip each pair's Hessian to PSD (IPC); False hands over the exact Hessian (for checks).
        self.project_hessian = True

    # -- pairs -------------------------------------------------------------------------------------
    def _allowed(self, pairs: np.ndarray) -> np.ndarray:
        """Mask of the candidate pairs far enough apart along the rod to contact."""
        i, j = pairs[:, 0], pairs[:, 1]
        ev = self._ev
        share = (ev[i, 0] == ev[j, 0]) | (ev[i, 0] == ev[j, 1]) | (ev[i, 1] == ev[j, 0]) \
            | (ev[i, 1] == ev[j, 1])
        gap = self._start[j] - (self._start[i] + self._rest[i])
        if self.rod.closed:
            gap = np.minimum(gap, self._total - (self._start[j] + self._rest[j]) + self._start[i])
        return ~share & (gap >= self.params.exclusion)

    def candidates(self, x: np.ndarray, dx: np.ndarray | None = None) -> np.ndarray:
        """(P, 2) edge pairs whose capsules may be within the activation distance at vertex positions
        x (N, 3) (with dx: at any point of the motion x → x + dx)."""
        a, b = x[self._ev[:, 0]], x[self._ev[:, 1]]
        da = db = None
        if dx is not None:
            da, db = dx[self._ev[:, 0]], dx[self._ev[:, 1]]
        lo, hi = segment_boxes(a, b, self.margin, da, db)
        pairs = overlapping_pairs(lo, hi)
        return pairs[self._allowed(pairs)] if len(pairs) else pairs

    # -- the Effect contract -----------------------------------------------------------------------
    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        pairs = self.candidates(vertex_positions(geometry.q.numpy(), self.rod.n_vertices))
        if hessian:
            self._pair_dofs = self._pair_blocks = None
        if len(pairs) == 0:
            self.last_gap = np.inf
            return
        dev = self.device
        P = len(pairs)
        weight = 0.5 * (self._rest[pairs[:, 0]] + self._rest[pairs[:, 1]])
        blocks = wp.zeros((P, 12, 12), dtype=wp.float64, device=dev) if hessian else \
            wp.zeros((1, 12, 12), dtype=wp.float64, device=dev)
        gap = wp.zeros(P, dtype=wp.float64, device=dev)
        p = self.params
        wp.launch(pair_kernel, dim=P,
                  inputs=[geometry.q, wp.array(pairs.astype(np.int32), dtype=wp.int32, device=dev),
                          self.edge_vertices, wp.array(weight, dtype=wp.float64, device=dev),
                          wp.float64(p.thickness), wp.float64(p.activation), wp.float64(p.stiffness),
                          self.slot, int(bool(hessian))],
                  outputs=[buffers.energy, buffers.grad, blocks, gap], device=dev)
        g = gap.numpy()
        self.last_gap = float(g.min())
        if self.last_gap <= 0.0:
            energy = buffers.energy.numpy()
            energy[self.slot] = np.inf
            if not dev.is_cpu:
                buffers.energy.assign(energy)
        if not hessian:
            return
        active = g < p.activation
        if not np.any(active):
            return
        v = self._ev[pairs[active]].reshape(-1, 4)
        self._pair_dofs = (4 * v[:, :, None] + np.arange(3)).reshape(-1, 12)
        raw = blocks.numpy()[active]
        self._pair_blocks = project_psd(raw) if self.project_hessian else raw

    def pair_hessian(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """COO (rows, cols, values) of the PSD-projected pair Hessians of the last evaluation with
        ``hessian``, or None when no pair was active."""
        if self._pair_dofs is None:
            return None
        d = self._pair_dofs
        rows = np.repeat(d, 12, axis=1).ravel()
        cols = np.tile(d, (1, 12)).ravel()
        return rows, cols, self._pair_blocks.ravel()

    def step_bound(self, q: np.ndarray, dq: np.ndarray) -> float:
        """Largest fraction ≤ 1 of the step dq from q (n_dof,) along which no capsule gap closes by
        more than 90 % (additive CCD over the pairs the swept boxes can bring together)."""
        n = self.rod.n_vertices
        pairs = self.candidates(vertex_positions(q, n), vertex_positions(dq, n))
        return edge_edge_bound(q, dq, pairs, self.edge_vertices, self.params.thickness, self.device)
