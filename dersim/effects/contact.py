"""Rod–rod self-contact: an IPC log-barrier on the gap between capsules of diameter t around
non-adjacent parts of the centreline (Li et al. 2020; the codimensional form for rods, Li et al. 2021).

ε_c = Σ_edge pairs (a, b) m(χ_ab) κ ℓ_ab ψ((d_ab − t)/d̂) + Σ_vertex–edge pairs (v, b) κ ℓ_v ψ((d_vb − t)/d̂),

with d the segment–segment (point–segment) distance of the centrelines, ψ the barrier and m the
near-parallel mollifier of :mod:`dersim.effects.contact_barrier`, ℓ_ab = ½(|ē_a| + |ē_b|), ℓ_v the
vertex's Voronoi length, t = ``ContactParameters.thickness``, d̂ its ``activation`` and κ its
``stiffness``; pairs closer than ``exclusion`` along the rod (always those sharing a vertex) are left
out. Only pairs within t + d̂ contribute; they are found by the sort-and-sweep broad phase
(:mod:`dersim.broadphase`), so the cost grows with the number of edges and of close pairs, not with
their square. A gap ≤ 0 (overlapping capsules) makes the energy +∞, which the line search rejects and
the CCD bound (:meth:`ContactEffect.step_bound`) never lets happen.

The pairs couple DoFs far apart along the rod, so their Hessian cannot live in the fixed CSR pattern:
each active pair's exact 12 × 12 Hessian (over its four vertices' positions) is computed by the same
kernel as the energy and gradient and handed to the solver as COO triplets
(:meth:`ContactEffect.pair_hessian`), exact or projected onto the positive semidefinite cone
(eigenvalues clipped at 0, as in IPC) when the solver asks for it (:mod:`dersim.contact_solve`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from dersim.broadphase import overlapping_pairs, segment_boxes
from dersim.ccd import quad_bound
from dersim.effects.base import Effect, register_effect
from dersim.effects.contact_params import vertex_positions
from dersim.effects.contact_barrier import (barrier, barrier_d1, barrier_d2, corner_sign,
                                            corner_weight, mollifier, segment_closest)
from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def pair_kernel(
    q: wp.array(dtype=wp.float64),
    quads: wp.array2d(dtype=wp.int32),
    mollify: wp.array(dtype=wp.int32),
    weight: wp.array(dtype=wp.float64),
    eps_chi: wp.array(dtype=wp.float64),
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
    v = wp.vec4i(quads[k, 0], quads[k, 1], quads[k, 2], quads[k, 3])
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
    b = w * barrier(x)
    b_d = w * barrier_d1(x) / activation  # ∂b/∂d
    A = wp.dot(ea, ea)
    B = wp.dot(ea, eb)
    C = wp.dot(eb, eb)
    m = wp.vec3d(wp.float64(1.0), wp.float64(0.0), wp.float64(0.0))
    xa = wp.vec3d()  # ∂χ/∂e_a, ∂χ/∂e_b of χ = |e_a|²|e_b|² − (e_a·e_b)²
    xb = wp.vec3d()
    if mollify[k] != 0:
        m = mollifier(A * C - B * B, eps_chi[k])
        xa = wp.float64(2.0) * (C * ea - B * eb)
        xb = wp.float64(2.0) * (A * eb - B * ea)
    wp.atomic_add(energy, slot, m[0] * b)
    for i in range(4):
        gi = m[0] * (b_d * corner_weight(i, s, u) / d) * r \
            + (b * m[1]) * (corner_sign(i, 1) * xa + corner_sign(i, 0) * xb)
        for a in range(3):
            wp.atomic_add(grad, 4 * v[i] + a, gi[a])
    if hessian == 0:
        return
    b_dd = w * barrier_d2(x) / (activation * activation)
    # inverse of ∂²f/∂y² over the free parameters y ⊂ (s, u): [[2A, −2B], [−2B, 2C]]
    i00 = wp.float64(0.0)
    i01 = wp.float64(0.0)
    i11 = wp.float64(0.0)
    if c[2] > wp.float64(0.5) and c[3] > wp.float64(0.5):
        det = wp.float64(4.0) * (A * C - B * B)
        i00 = wp.float64(2.0) * C / det
        i01 = wp.float64(2.0) * B / det
        i11 = wp.float64(2.0) * A / det
    elif c[2] > wp.float64(0.5):
        i00 = wp.float64(0.5) / A
    elif c[3] > wp.float64(0.5):
        i11 = wp.float64(0.5) / C
    alpha = (b_dd - b_d / d) / (wp.float64(4.0) * f)  # ∇²b = α ∇f∇fᵀ + β ∇²f
    beta = b_d / (wp.float64(2.0) * d)
    eye = wp.identity(n=3, dtype=wp.float64)
    two = wp.float64(2.0)
    xaa = two * C * eye - two * wp.outer(eb, eb)  # ∂²χ/∂e_a², ∂²χ/∂e_b², ∂²χ/∂e_a∂e_b
    xbb = two * A * eye - two * wp.outer(ea, ea)
    xab = wp.float64(4.0) * wp.outer(ea, eb) - two * wp.outer(eb, ea) - two * B * eye
    for i in range(4):
        ci = corner_weight(i, s, u)
        ai = corner_sign(i, 1)
        bi = corner_sign(i, 0)
        fsi = two * (ci * ea + ai * r)  # ∂²f/∂x_i∂s
        fui = -two * (ci * eb + bi * r)  # ∂²f/∂x_i∂u
        gbi = (b_d * ci / d) * r
        gxi = ai * xa + bi * xb
        for j in range(4):
            cj = corner_weight(j, s, u)
            aj = corner_sign(j, 1)
            bj = corner_sign(j, 0)
            fsj = two * (cj * ea + aj * r)
            fuj = -two * (cj * eb + bj * r)
            hf = (two * ci * cj) * eye - i00 * wp.outer(fsi, fsj) \
                - i01 * (wp.outer(fsi, fuj) + wp.outer(fui, fsj)) - i11 * wp.outer(fui, fuj)
            hb = (alpha * wp.float64(4.0) * ci * cj) * wp.outer(r, r) + beta * hf
            mat = m[0] * hb
            if m[1] != wp.float64(0.0):
                gbj = (b_d * cj / d) * r
                gxj = aj * xa + bj * xb
                hx = (ai * aj) * xaa + (ai * bj) * xab + (bi * aj) * wp.transpose(xab) + (bi * bj) * xbb
                mat = mat + m[1] * (wp.outer(gxi, gbj) + wp.outer(gbi, gxj)) \
                    + b * (m[2] * wp.outer(gxi, gxj) + m[1] * hx)
            for a in range(3):
                for e in range(3):
                    blocks[k, 3 * i + a, 3 * j + e] = mat[a, e]


def project_psd(blocks: np.ndarray) -> np.ndarray:
    """Each symmetric block (P, n, n) with its negative eigenvalues set to zero."""
    sym = 0.5 * (blocks + np.swapaxes(blocks, 1, 2))
    lam, vec = np.linalg.eigh(sym)
    return (vec * np.maximum(lam, 0.0)[:, None, :]) @ np.swapaxes(vec, 1, 2)


@dataclass
class Pairs:
    """Candidate contact pairs as vertex quadruples [x0, x1, x2, x3] (edge–edge: two edges; point–edge:
    x0 = x1 the point), with each pair's mollifier flag, length weight ℓ and ε_χ."""

    quads: np.ndarray
    mollify: np.ndarray
    weight: np.ndarray
    eps_chi: np.ndarray

    def __len__(self) -> int:
        return len(self.quads)


@register_effect
class ContactEffect(Effect):
    """Self-contact between non-adjacent edges of one rod (capsules of diameter t)."""

    name = "contact"

    def __init__(self, rod, device=None):
        super().__init__(rod, device)
        if rod.contact is None:
            raise ValueError("the contact effect needs RodArrays.contact (ContactParameters)")
        self.params = rod.contact
        self._ev = rod.edge_vertices.astype(np.int64)
        L = rod.rest_length
        self._rest = L
        self._start = np.concatenate([[0.0], np.cumsum(L)[:-1]])  # arclength of each edge's start
        self._total = float(L.sum())
        n = rod.n_vertices
        self._vertex_s = np.zeros(n)
        self._vertex_s[self._ev[:, 0]] = self._start
        if not rod.closed:
            self._vertex_s[n - 1] = self._total
        self._voronoi = np.zeros(n)
        np.add.at(self._voronoi, self._ev[:, 0], 0.5 * L)
        np.add.at(self._voronoi, self._ev[:, 1], 0.5 * L)
        self.margin = 0.5 * (self.params.thickness + self.params.activation)
        self._pair_dofs: np.ndarray | None = None
        self._pair_blocks: np.ndarray | None = None
        self._pair_exact: np.ndarray | None = None
        self.last_gap = np.inf
        #: ``pair_hessian()`` clips each pair's Hessian to PSD (IPC); False: always the exact one.
        self.project_hessian = True

    # -- pairs -------------------------------------------------------------------------------------
    def _along(self, s: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Rest arclength from the points at arclength s to edge j (0 when s lies on the edge)."""
        S, L = self._start[j], self._rest[j]
        if self.rod.closed:
            T = self._total
            into = np.mod(s - S, T)
            return np.where(into <= L, 0.0, np.minimum(T - into, into - L))
        return np.maximum(np.maximum(S - s, s - (S + L)), 0.0)

    def candidates(self, x: np.ndarray, dx: np.ndarray | None = None) -> Pairs:
        """Edge–edge and point–edge pairs whose capsules may be within the activation distance at
        vertex positions x (N, 3) (with dx: at any point of the motion x → x + dx), leaving out pairs
        closer than ``exclusion`` along the rod."""
        ev = self._ev
        E = len(ev)
        a, b = x[ev[:, 0]], x[ev[:, 1]]
        da = db = None
        if dx is not None:
            da, db = dx[ev[:, 0]], dx[ev[:, 1]]
        lo_e, hi_e = segment_boxes(a, b, self.margin, da, db)
        lo_v, hi_v = segment_boxes(x, x, self.margin, dx, dx)
        pairs = overlapping_pairs(np.vstack([lo_e, lo_v]), np.vstack([hi_e, hi_v]))
        i, j = pairs[:, 0], pairs[:, 1]
        excl = self.params.exclusion
        ee_i, ee_j = i[j < E], j[j < E]
        apart = np.minimum(self._along(self._start[ee_i], ee_j),
                           self._along(self._start[ee_i] + self._rest[ee_i], ee_j))
        keep = (apart >= excl) & ~self._share(ee_i, ee_j)
        ee_i, ee_j = ee_i[keep], ee_j[keep]
        pe = (i < E) & (j >= E)
        pe_e, pe_v = i[pe], j[pe] - E
        keep = (self._along(self._vertex_s[pe_v], pe_e) >= excl) & (ev[pe_e, 0] != pe_v) \
            & (ev[pe_e, 1] != pe_v)
        pe_e, pe_v = pe_e[keep], pe_v[keep]
        quads = np.concatenate([np.stack([ev[ee_i, 0], ev[ee_i, 1], ev[ee_j, 0], ev[ee_j, 1]], axis=1),
                                np.stack([pe_v, pe_v, ev[pe_e, 0], ev[pe_e, 1]], axis=1)])
        La, Lb = self._rest[ee_i], self._rest[ee_j]
        return Pairs(quads=quads.astype(np.int32),
                     mollify=np.concatenate([np.ones(len(ee_i)), np.zeros(len(pe_v))]).astype(np.int32),
                     weight=np.concatenate([0.5 * (La + Lb), self._voronoi[pe_v]]),
                     eps_chi=np.concatenate([1e-3 * La ** 2 * Lb ** 2, np.zeros(len(pe_v))]))

    def _share(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        ev = self._ev
        return (ev[i, 0] == ev[j, 0]) | (ev[i, 0] == ev[j, 1]) | (ev[i, 1] == ev[j, 0]) \
            | (ev[i, 1] == ev[j, 1])

    # -- the Effect contract -----------------------------------------------------------------------
    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        pairs = self.candidates(vertex_positions(geometry.q.numpy(), self.rod.n_vertices))
        if hessian:
            self._pair_dofs = self._pair_blocks = self._pair_exact = None
        if len(pairs) == 0:
            self.last_gap = np.inf
            return
        dev = self.device
        P = len(pairs)
        blocks = wp.zeros((P if hessian else 1, 12, 12), dtype=wp.float64, device=dev)
        gap = wp.zeros(P, dtype=wp.float64, device=dev)
        p = self.params
        wp.launch(pair_kernel, dim=P,
                  inputs=[geometry.q, wp.array(pairs.quads, dtype=wp.int32, device=dev),
                          wp.array(pairs.mollify, dtype=wp.int32, device=dev),
                          wp.array(pairs.weight, dtype=wp.float64, device=dev),
                          wp.array(pairs.eps_chi, dtype=wp.float64, device=dev),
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
        v = pairs.quads[active].astype(np.int64)
        self._pair_dofs = (4 * v[:, :, None] + np.arange(3)).reshape(-1, 12)
        self._pair_exact = blocks.numpy()[active]
        self._pair_blocks = None  # projected on first request (the exact blocks usually suffice)

    def pair_hessian(self, exact: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """COO (rows, cols, values) of the pair Hessians of the last evaluation with ``hessian``: PSD-
        projected, or with ``exact`` as computed; None when no pair was active."""
        if self._pair_dofs is None:
            return None
        d = self._pair_dofs
        rows = np.repeat(d, 12, axis=1).ravel()
        cols = np.tile(d, (1, 12)).ravel()
        if exact or not self.project_hessian:
            return rows, cols, self._pair_exact.ravel()
        if self._pair_blocks is None:
            self._pair_blocks = project_psd(self._pair_exact)
        return rows, cols, self._pair_blocks.ravel()

    def min_gap(self, q: np.ndarray) -> float:
        """The smallest capsule gap d − t among the pairs within reach at the last evaluation (+∞ when
        none is; ``q`` must be the configuration last evaluated)."""
        return self.last_gap

    def step_bound(self, q: np.ndarray, dq: np.ndarray) -> float:
        """Largest fraction ≤ 1 of the step dq from q (n_dof,) along which no capsule gap closes by
        more than 90 % (additive CCD over the pairs the swept boxes can bring together)."""
        n = self.rod.n_vertices
        pairs = self.candidates(vertex_positions(q, n), vertex_positions(dq, n))
        return quad_bound(q, dq, pairs.quads, self.params.thickness, self.device)
