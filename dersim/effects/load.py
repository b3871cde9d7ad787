"""Point loads: forces and moments at vertices, each times its [[load]] schedule's factor f(t).

**Forces.** ε_F = −f Σ F·x_v for the force F at vertex v (world axes; linear in the positions:
constant gradient, no Hessian).

**Moments.** A point moment M at vertex v acts on the material frame of the adjacent edge (an end
vertex of an open rod), or half of it on each of the two adjacent edges (every other vertex). A dead
moment in three dimensions has no potential (its work depends on the path of finite rotations), so
the effect uses the conservative moment whose potential is

    ε_M = −f M·ψ,   ψ = α n + Θ t,

with ψ the *swing–twist* coordinates of the edge's material frame (t, d1) relative to its frame
(t₀, d1₀) in the scene's initial state: the swing α n is the rotation vector of the shortest rotation
taking t₀ to t (α = ∠(t₀, t) ∈ [0, π), n = t₀ × t/|t₀ × t|), the twist Θ the angle about t from the
swung initial director P_{t₀→t} d1₀ to d1. Its work conjugate: a virtual rotation δω of the frame
changes ψ by δω + O(|ψ| |δω|), so ε_M applies exactly M (the dead moment) wherever the frame has
turned about a fixed axis parallel to M — a planar bend by a moment normal to the plane (α n ∥ M,
Θ = 0) and a twist about the tangent (t = t₀ ∥ M) at any angle — and M + O(|ψ|) otherwise. The
end of a cantilever under a moment about the width axis therefore rolls up into the circular arc
of radius b/M to any tip angle below π, and a twisting moment T turns the end by T L/GJ. Limits: the
swing must stay below π (t = −t₀ is the potential's singularity) and |Θ| below π (Θ is measured in
(−π, π]).

**Derivatives.** With c = t₀·t, f_s(c) = α/sin α, m = M × t₀: M·α n = f_s(c) m·t, so with g_t, H_t its
gradient and Hessian in t (extended off the sphere),
    g_t = f_s′ (m·t) t₀ + f_s m,   H_t = f_s″ (m·t) t₀t₀ᵀ + f_s′ (t₀mᵀ + mt₀ᵀ),
and through t = e/|e| (P = I − ttᵀ): ∇_e = P g_t/|e|, ∇²_e = [P H_t P − (g_t·t) P − (P g_t)tᵀ −
t(P g_t)ᵀ]/|e|². The twist Θ = θ + β(e), where β is the angle from the swung initial director to the
reference director u; under a change of e both are parallel-transported frames, so
∇β = ∇φ_s − ∇φ₀ and ∇²β = ∇²φ_s − ∇²φ₀ with φ the holonomy of ``dersim.frames`` (φ_s from the step
start's tangent, ``Geometry.holonomy``; φ₀ from t₀), and (M·t) Θ is differentiated by the product
rule (∂/∂θ = M·t, ∂²/∂e∂θ = P M/|e|). Near α = 0 f_s, f_s′, f_s″ come from their series in α
(1 + α²/6 + 7α⁴/360, −(1/3 + 2α²/15 + 2α⁴/63), 4/15 + 6α²/35 + 13α⁴/210), below α = 10⁻²,
where the closed forms lose digits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from dersim.effects.base import Effect, register_effect
from dersim.frames import holonomy_hessian, holonomy_rate, transport
from dersim.kernel_options import KERNEL_OPTIONS
from scenarios.schedule import evaluate

wp.set_module_options(KERNEL_OPTIONS)

#: Below this swing angle α the swing coefficients come from their series.
SERIES_ANGLE = 1.0e-2


@dataclass
class LoadArrays:
    """The [[load]] entries as the load effect reads them (host side, numpy).

    L loads (one schedule factor each), F force entries, T moment entries (one per loaded edge).
    factors0: (L,) the factors at t = 0; force_vertex (F,), force (F, 3), force_load (F,) the load
    each force belongs to; torque_edge (T,), torque (T, 3) the share of the moment on that edge,
    torque_load (T,); tangent0, director0 (T, 3): the edge's unit tangent and material director d1
    in the initial state, from which ψ is measured (module docstring).
    """

    factors0: np.ndarray
    force_vertex: np.ndarray
    force: np.ndarray
    force_load: np.ndarray
    torque_edge: np.ndarray
    torque: np.ndarray
    torque_load: np.ndarray
    tangent0: np.ndarray
    director0: np.ndarray

    @classmethod
    def build(cls, loads, n_vertices: int, closed: bool, edge_vertices: np.ndarray,
              q0: np.ndarray | None, d1: np.ndarray | None) -> "LoadArrays":
        """From the scene's ``LoadSpec``s; ``q0`` (n_dof,) and ``d1`` (E, 3) are the initial state and
        the director field its twist angles are measured from (needed when a load has a moment)."""
        fv, fo, fl, te, to, tl = [], [], [], [], [], []
        n_edges = len(edge_vertices)
        for k, load in enumerate(loads):
            if any(load.force):
                fv.append(load.vertex)
                fo.append(load.force)
                fl.append(k)
            if any(load.torque):
                for edge, share in _adjacent_edges(load.vertex, n_vertices, n_edges, closed):
                    te.append(edge)
                    to.append(share * np.asarray(load.torque, np.float64))
                    tl.append(k)
        tangent0, director0 = np.zeros((len(te), 3)), np.zeros((len(te), 3))
        if te:
            if q0 is None or d1 is None:
                raise ValueError("a [[load]] moment needs the initial state (q0, d1) to anchor it")
            for i, j in enumerate(te):
                a, b = edge_vertices[j]
                t = q0[4 * b:4 * b + 3] - q0[4 * a:4 * a + 3]
                t = t / np.linalg.norm(t)
                u = d1[j] - np.dot(d1[j], t) * t
                u = u / np.linalg.norm(u)
                theta = q0[4 * j + 3]
                tangent0[i] = t
                director0[i] = np.cos(theta) * u + np.sin(theta) * np.cross(t, u)
        ints = lambda x: np.asarray(x, dtype=np.int32).reshape(-1)  # noqa: E731
        vecs = lambda x: np.asarray(x, dtype=np.float64).reshape(-1, 3)  # noqa: E731
        return cls(factors0=np.array([evaluate(load.schedule, 0.0) for load in loads], dtype=np.float64),
                   force_vertex=ints(fv), force=vecs(fo), force_load=ints(fl), torque_edge=ints(te),
                   torque=vecs(to), torque_load=ints(tl), tangent0=tangent0, director0=director0)


def _adjacent_edges(v: int, n_vertices: int, n_edges: int, closed: bool) -> list[tuple[int, float]]:
    """The edges a moment at vertex v acts on, with their shares of it."""
    if closed:
        return [((v - 1) % n_edges, 0.5), (v, 0.5)]
    if v == 0:
        return [(0, 1.0)]
    if v == n_vertices - 1:
        return [(n_edges - 1, 1.0)]
    return [(v - 1, 0.5), (v, 0.5)]


@wp.kernel
def force_kernel(
    q: wp.array(dtype=wp.float64),
    vertex: wp.array(dtype=wp.int32),
    force: wp.array(dtype=wp.vec3d),
    load: wp.array(dtype=wp.int32),
    factor: wp.array(dtype=wp.float64),
    slot: int,
    energy: wp.array(dtype=wp.float64),
    grad: wp.array(dtype=wp.float64),
):
    k = wp.tid()
    i = vertex[k]
    x = wp.vec3d(q[4 * i], q[4 * i + 1], q[4 * i + 2])
    f = factor[load[k]] * force[k]
    wp.atomic_add(energy, slot, -wp.dot(f, x))
    for c in range(3):
        wp.atomic_add(grad, 4 * i + c, -f[c])


@wp.func
def swing_coefficients(alpha: wp.float64, c: wp.float64, s: wp.float64) -> wp.vec3d:
    """(f_s, f_s′, f_s″) of f_s(c) = α/sin α, c = cos α, s = sin α (derivatives in c)."""
    if alpha < wp.float64(SERIES_ANGLE):
        a2 = alpha * alpha
        f = wp.float64(1.0) + a2 / wp.float64(6.0) + wp.float64(7.0) * a2 * a2 / wp.float64(360.0)
        fp = -(wp.float64(1.0) / wp.float64(3.0) + wp.float64(2.0) * a2 / wp.float64(15.0)
               + wp.float64(2.0) * a2 * a2 / wp.float64(63.0))
        fpp = (wp.float64(4.0) / wp.float64(15.0) + wp.float64(6.0) * a2 / wp.float64(35.0)
               + wp.float64(13.0) * a2 * a2 / wp.float64(210.0))
        return wp.vec3d(f, fp, fpp)
    f = alpha / s
    fp = (c * f - wp.float64(1.0)) / (s * s)
    fpp = (f + wp.float64(3.0) * c * fp) / (s * s)
    return wp.vec3d(f, fp, fpp)


@wp.kernel
def torque_kernel(
    tangent: wp.array(dtype=wp.vec3d),
    length: wp.array(dtype=wp.float64),
    d1: wp.array(dtype=wp.vec3d),
    holonomy: wp.array(dtype=wp.vec3d),
    holonomy_hess: wp.array(dtype=wp.mat33d),
    edge: wp.array(dtype=wp.int32),
    torque: wp.array(dtype=wp.vec3d),
    load: wp.array(dtype=wp.int32),
    factor: wp.array(dtype=wp.float64),
    tangent0: wp.array(dtype=wp.vec3d),
    director0: wp.array(dtype=wp.vec3d),
    dofs: wp.array2d(dtype=wp.int32),
    pos: wp.array3d(dtype=wp.int32),
    slot: int,
    hessian: int,
    energy: wp.array(dtype=wp.float64),
    grad: wp.array(dtype=wp.float64),
    hess: wp.array(dtype=wp.float64),
):
    k = wp.tid()
    j = edge[k]
    t = tangent[j]
    ell = length[j]
    moment = factor[load[k]] * torque[k]
    t0 = tangent0[k]
    eye = wp.identity(n=3, dtype=wp.float64)
    proj = eye - wp.outer(t, t)
    # twist Θ: from the swung initial director to d1, about t
    w = transport(director0[k], t0, t)
    theta = wp.atan2(wp.dot(t, wp.cross(w, d1[j])), wp.dot(w, d1[j]))
    # swing α n = f_s(c) (t0 × t)
    c = wp.dot(t0, t)
    s = wp.length(wp.cross(t0, t))
    coef = swing_coefficients(wp.atan2(s, c), c, s)
    m = wp.cross(moment, t0)
    mt = wp.dot(m, t)
    mom_t = wp.dot(moment, t)
    wp.atomic_add(energy, slot, -coef[0] * mt - mom_t * theta)
    # swing part −f_s (m·t): gradient and Hessian in t, then through t = e/|e|
    g_t = -coef[1] * mt * t0 - coef[0] * m
    pg = proj * g_t
    g_e = pg / ell
    # twist part −(M·t) Θ
    grad_mt = (proj * moment) / ell
    grad_beta = holonomy[j] - holonomy_rate(t0, t, ell)
    g_e = g_e - theta * grad_mt - mom_t * grad_beta
    g_theta = -mom_t
    for a in range(3):
        wp.atomic_add(grad, dofs[k, a], -g_e[a])
        wp.atomic_add(grad, dofs[k, 3 + a], g_e[a])
    wp.atomic_add(grad, dofs[k, 6], g_theta)
    if hessian != 0:
        h_t = -coef[2] * mt * wp.outer(t0, t0) - coef[1] * (wp.outer(t0, m) + wp.outer(m, t0))
        inv2 = wp.float64(1.0) / (ell * ell)
        h_e = (proj * h_t * proj - wp.dot(g_t, t) * proj - wp.outer(pg, t) - wp.outer(t, pg)) * inv2
        pm = proj * moment
        h_mt = (-mom_t * proj - wp.outer(pm, t) - wp.outer(t, pm)) * inv2
        h_beta = holonomy_hess[j] - holonomy_hessian(t0, t, ell)
        h_e = h_e - theta * h_mt - (wp.outer(grad_mt, grad_beta) + wp.outer(grad_beta, grad_mt)) \
            - mom_t * h_beta
        h_e_theta = -grad_mt
        for a in range(3):
            for b in range(3):
                wp.atomic_add(hess, pos[k, a, b], h_e[a, b])
                wp.atomic_add(hess, pos[k, 3 + a, 3 + b], h_e[a, b])
                wp.atomic_add(hess, pos[k, a, 3 + b], -h_e[a, b])
                wp.atomic_add(hess, pos[k, 3 + a, b], -h_e[a, b])
            wp.atomic_add(hess, pos[k, a, 6], -h_e_theta[a])
            wp.atomic_add(hess, pos[k, 6, a], -h_e_theta[a])
            wp.atomic_add(hess, pos[k, 3 + a, 6], h_e_theta[a])
            wp.atomic_add(hess, pos[k, 6, 3 + a], h_e_theta[a])


@register_effect
class LoadEffect(Effect):
    """The scene's [[load]] forces and moments (``RodArrays.loads``, a :class:`LoadArrays`); moment
    entries have local DoFs [x_a(3), x_b(3), θ_j] of their edge j = a → b."""

    name = "load"

    def __init__(self, rod, device=None):
        super().__init__(rod, device)
        loads = rod.loads
        if loads is None:
            loads = LoadArrays.build((), rod.n_vertices, rod.closed, rod.edge_vertices, None, None)
        dev = self.device
        self.n_forces, self.n_torques = len(loads.force_vertex), len(loads.torque_edge)
        self.factor = wp.array(loads.factors0 if loads.factors0.size else np.zeros(1), dtype=wp.float64,
                               device=dev)
        self._factor_host = self.factor.numpy()
        self.force_vertex = wp.array(loads.force_vertex, dtype=wp.int32, device=dev)
        self.force = wp.array(loads.force, dtype=wp.vec3d, device=dev)
        self.force_load = wp.array(loads.force_load, dtype=wp.int32, device=dev)
        self.torque_edge = wp.array(loads.torque_edge, dtype=wp.int32, device=dev)
        self.torque = wp.array(loads.torque, dtype=wp.vec3d, device=dev)
        self.torque_load = wp.array(loads.torque_load, dtype=wp.int32, device=dev)
        self.tangent0 = wp.array(loads.tangent0, dtype=wp.vec3d, device=dev)
        self.director0 = wp.array(loads.director0, dtype=wp.vec3d, device=dev)
        ev = rod.edge_vertices[loads.torque_edge].astype(np.int64).reshape(-1, 2)
        a, b = ev[:, 0], ev[:, 1]
        self._dofs = np.stack([4 * a, 4 * a + 1, 4 * a + 2, 4 * b, 4 * b + 1, 4 * b + 2,
                               4 * loads.torque_edge.astype(np.int64) + 3], axis=1).astype(np.int32)
        self.dofs = wp.array(self._dofs, dtype=wp.int32, device=dev)

    def dof_stencils(self):
        return self._dofs if self.n_torques else None

    def set_factors(self, factors: np.ndarray) -> None:
        """The loads' schedule factors (L,) for the next evaluations."""
        self._factor_host[:len(factors)] = factors

    def accumulate(self, geometry, rest_kappa, buffers, hessian):
        if self.n_forces:
            self.launch(force_kernel, self.n_forces,
                        [geometry.q, self.force_vertex, self.force, self.force_load, self.factor, self.slot],
                        [buffers.energy, buffers.grad])
        if self.n_torques:
            self.launch(torque_kernel, self.n_torques,
                        [geometry.tangent, geometry.length, geometry.d1, geometry.holonomy,
                         geometry.holonomy_hess, self.torque_edge, self.torque, self.torque_load,
                         self.factor, self.tangent0, self.director0, self.dofs, self.positions,
                         self.slot, int(bool(hessian))],
                        [buffers.energy, buffers.grad, buffers.hess])
