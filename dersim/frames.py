"""Frames: the one place where tangents, reference frames, material frames, curvature binormals and
reference twists are computed (STYLE item 5).

Per edge j (docs/design.md §3, Bergou et al. 2010 §4–5):
    t_j = e_j/|e_j|,  u_j = P_{t⁰_j → t_j} u⁰_j (time-parallel transport from the step start),
    v_j = t_j × u_j,  d1 = cos θ u + sin θ v,  d2 = −sin θ u + cos θ v.
Per stencil (edges e → f):
    κb = 2 t_e × t_f / (1 + t_e·t_f),
    m_ref = m⁰_ref + wrap(∠_{t_f}(P_{t_e→t_f} u_e, u_f) − m⁰_ref),
so the reference twist is continued from its step-start value and may accumulate past ±π (a closed
rod's total twist keeps its 2π·n).  ``update`` never writes the step-start frames, so a line search just
re-evaluates; ``commit`` (once per accepted step) makes the current frames the new step start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from dersim.effects.base import LaunchCache, RodArrays
from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

# float64 constants (a bare Python float in a kernel is a float32 literal)
PI = wp.constant(wp.float64(math.pi))
TWO_PI = wp.constant(wp.float64(2.0 * math.pi))


@wp.func
def transport_direct(u: wp.vec3d, t0: wp.vec3d, t1: wp.vec3d) -> wp.vec3d:
    """Parallel transport of u ⟂ t0 onto t1 (rotation about t0 × t1), valid for t0·t1 > −1:
    P u = c u + b × u + (b·u) b / (1 + c), b = t0 × t1, c = t0·t1."""
    b = wp.cross(t0, t1)
    c = wp.dot(t0, t1)
    return c * u + wp.cross(b, u) + (wp.dot(b, u) / (wp.float64(1.0) + c)) * b


@wp.func
def perpendicular(t: wp.vec3d) -> wp.vec3d:
    """A unit vector ⟂ t, depending on t only (cross with the axis of t's smallest component)."""
    a = wp.vec3d(wp.float64(1.0), wp.float64(0.0), wp.float64(0.0))
    if wp.abs(t[1]) < wp.abs(t[0]) and wp.abs(t[1]) <= wp.abs(t[2]):
        a = wp.vec3d(wp.float64(0.0), wp.float64(1.0), wp.float64(0.0))
    elif wp.abs(t[2]) < wp.abs(t[0]) and wp.abs(t[2]) < wp.abs(t[1]):
        a = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(1.0))
    return wp.normalize(wp.cross(t, a))


@wp.func
def transport(u: wp.vec3d, t0: wp.vec3d, t1: wp.vec3d) -> wp.vec3d:
    """Parallel transport robust for nearly antiparallel tangents: for t0·t1 < 0 go through the
    midpoint w = (t0 + t1)/|t0 + t1| (same rotation axis, so the same map), or through a fixed unit
    vector ⟂ t0 when t1 ≈ −t0 (the axis is then undetermined and any great circle is a valid
    transport; the map stays a rotation)."""
    if wp.dot(t0, t1) >= wp.float64(0.0):
        return transport_direct(u, t0, t1)
    w = t0 + t1
    lw = wp.length(w)
    if lw > wp.float64(1.0e-6):
        w = w / lw
    else:
        w = perpendicular(t0)
    return transport_direct(transport_direct(u, t0, w), w, t1)


@wp.func
def wrap_angle(a: wp.float64) -> wp.float64:
    """a mapped into (−π, π]."""
    return a - TWO_PI * wp.ceil((a - PI) / TWO_PI)


@wp.func
def holonomy_rate(t0: wp.vec3d, t: wp.vec3d, ell: wp.float64) -> wp.vec3d:
    """∇φ(e) at the current e of φ, the angle about t(e') from u*(e') = P_{t→t(e')} u (transport
    from the current frame) to u(e') = P_{t0→t(e')} u0 (transport from the step start):
    ∇φ = G/|e|, G = −(t0 × t)/(1 + t0·t).  Zero at t = t0; set to zero at the antipode."""
    c1 = wp.float64(1.0) + wp.dot(t0, t)
    if c1 < wp.float64(1.0e-8):
        return wp.vec3d()
    return wp.cross(t0, t) / (-c1 * ell)


@wp.func
def holonomy_hessian(t0: wp.vec3d, t: wp.vec3d, ell: wp.float64) -> wp.mat33d:
    """∇²φ(e) for the φ of :func:`holonomy_rate` (symmetric):
    ∇²φ = [DG (I − t tᵀ) − G tᵀ]/|e|²,  DG = −[t0]ₓ/(1+c) + (t0×t) t0ᵀ/(1+c)² + [t]ₓ/2, c = t0·t
    (the tangential derivative of G − ω_t, with ω_a(t) = −(a×t)/(1+a·t) the twist rate of P_{a→t})."""
    c1 = wp.float64(1.0) + wp.dot(t0, t)
    if c1 < wp.float64(1.0e-8):
        return wp.mat33d()
    b = wp.cross(t0, t)
    G = b / (-c1)
    DG = wp.skew(t0) / (-c1) + wp.outer(b, t0) / (c1 * c1) + wp.float64(0.5) * wp.skew(t)
    eye = wp.identity(n=3, dtype=wp.float64)
    h = (DG * (eye - wp.outer(t, t)) - wp.outer(G, t)) / (ell * ell)
    return wp.float64(0.5) * (h + wp.transpose(h))


@wp.kernel
def edge_frames_kernel(
    q: wp.array(dtype=wp.float64),
    edge_vertices: wp.array2d(dtype=wp.int32),
    ref_tangent: wp.array(dtype=wp.vec3d),
    ref_u: wp.array(dtype=wp.vec3d),
    tangent: wp.array(dtype=wp.vec3d),
    length: wp.array(dtype=wp.float64),
    u_out: wp.array(dtype=wp.vec3d),
    v_out: wp.array(dtype=wp.vec3d),
    d1_out: wp.array(dtype=wp.vec3d),
    d2_out: wp.array(dtype=wp.vec3d),
    exact: int,
    holonomy_out: wp.array(dtype=wp.vec3d),
    holonomy_hess_out: wp.array(dtype=wp.mat33d),
):
    j = wp.tid()
    a = edge_vertices[j, 0] * 4
    b = edge_vertices[j, 1] * 4
    e = wp.vec3d(q[b] - q[a], q[b + 1] - q[a + 1], q[b + 2] - q[a + 2])
    ell = wp.length(e)
    t = e / ell
    t0 = ref_tangent[j]
    u = transport(ref_u[j], t0, t)
    u = wp.normalize(u - wp.dot(u, t) * t)
    v = wp.cross(t, u)
    th = q[4 * j + 3]
    c = wp.cos(th)
    s = wp.sin(th)
    tangent[j] = t
    length[j] = ell
    u_out[j] = u
    v_out[j] = v
    d1_out[j] = c * u + s * v
    d2_out[j] = c * v - s * u
    if exact != 0:
        holonomy_out[j] = holonomy_rate(t0, t, ell)
        holonomy_hess_out[j] = holonomy_hessian(t0, t, ell)
    else:
        holonomy_out[j] = wp.vec3d()
        holonomy_hess_out[j] = wp.mat33d()


@wp.kernel
def stencil_frames_kernel(
    stencil_edges: wp.array2d(dtype=wp.int32),
    tangent: wp.array(dtype=wp.vec3d),
    u: wp.array(dtype=wp.vec3d),
    ref_twist: wp.array(dtype=wp.float64),
    kb_out: wp.array(dtype=wp.vec3d),
    twist_out: wp.array(dtype=wp.float64),
):
    s = wp.tid()
    e = stencil_edges[s, 0]
    f = stencil_edges[s, 1]
    te = tangent[e]
    tf = tangent[f]
    kb_out[s] = (wp.float64(2.0) / (wp.float64(1.0) + wp.dot(te, tf))) * wp.cross(te, tf)
    pu = transport(u[e], te, tf)
    uf = u[f]
    ang = wp.atan2(wp.dot(wp.cross(pu, uf), tf), wp.dot(pu, uf))
    m0 = ref_twist[s]
    twist_out[s] = m0 + wrap_angle(ang - m0)


@dataclass
class ReferenceFrames:
    """Step-start frames, part of the time-stepping State.

    tangent: (E,) vec3d unit tangents t⁰.  u: (E,) vec3d reference directors u⁰ ⟂ t⁰.
    twist: (S,) float64 reference twists m⁰_ref (radians, continued, not wrapped).
    """

    tangent: wp.array
    u: wp.array
    twist: wp.array

    def assign(self, other: "ReferenceFrames") -> None:
        """Copy other's values into these arrays."""
        wp.copy(self.tangent, other.tangent)
        wp.copy(self.u, other.u)
        wp.copy(self.twist, other.twist)

    @classmethod
    def empty(cls, n_edges: int, n_stencils: int, device) -> "ReferenceFrames":
        return cls(wp.zeros(n_edges, dtype=wp.vec3d, device=device),
                   wp.zeros(n_edges, dtype=wp.vec3d, device=device),
                   wp.zeros(n_stencils, dtype=wp.float64, device=device))


@dataclass
class Geometry:
    """Current configuration as the effects read it (all device arrays, float64).

    q: (n_dof,) the DoF vector these frames were computed from.
    tangent, u, v, d1, d2: (E,) vec3d.  length: (E,) |e_j|.
    kb: (S,) vec3d curvature binormal.  ref_twist: (S,) reference twist m_ref.
    holonomy: (E,) vec3d ∇φ_j and holonomy_hess: (E,) mat33d ∇²φ_j, where φ_j(e_j) is the angle by
        which the step-start-transported u_j is turned about t_j from the frame transported from
        the current configuration.  The effects' formulas are the exact derivatives of the energy
        with frames transported from the *current* configuration (Bergou et al. 2010); with
        θ_j → θ_j + φ_j (:func:`dersim.effects.base.regauge`) they become the exact gradient and
        Hessian of the energy with frames transported from the step start, which is what ``update``
        evaluates.  Both are zero at the step start (and when the tracker is not ``exact``).
    """

    q: wp.array
    tangent: wp.array
    length: wp.array
    u: wp.array
    v: wp.array
    d1: wp.array
    d2: wp.array
    kb: wp.array
    ref_twist: wp.array
    holonomy: wp.array
    holonomy_hess: wp.array


def _perpendicular(t: np.ndarray) -> np.ndarray:
    """A unit vector ⟂ t (host side)."""
    a = np.array([1.0, 0.0, 0.0]) if abs(t[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = a - np.dot(a, t) * t
    return u / np.linalg.norm(u)


def _transport_np(u, t0, t1):
    b = np.cross(t0, t1)
    c = float(np.dot(t0, t1))
    if c < -1.0 + 1e-12:
        w = _perpendicular(t0)
        return _transport_np(_transport_np(u, t0, w), w, t1)
    return c * u + np.cross(b, u) + (np.dot(b, u) / (1.0 + c)) * b


class FrameTracker:
    """Computes the :class:`Geometry` of q from the step-start :attr:`reference` frames.

    ``reference`` may be replaced by (or ``assign``-ed from) a State's ReferenceFrames.
    exact: derivatives of the energy actually evaluated (frames transported from the step start);
    False gives the classic frame-updated DER gradient and Hessian (they agree at the step start).
    """

    def __init__(self, rod: RodArrays, device: str | None = None, exact: bool = True):
        self.rod = rod
        self.exact = bool(exact)
        self.device = wp.get_device(device)
        E, S, dev = rod.n_edges, rod.n_stencils, self.device
        self.edge_vertices = wp.array(rod.edge_vertices, dtype=wp.int32, device=dev)
        self.stencil_edges = wp.array(rod.stencil_edges.reshape(-1, 2), dtype=wp.int32, device=dev)
        self.reference = ReferenceFrames.empty(E, S, dev)
        self._launches = LaunchCache()
        self._views: dict[int, tuple] = {}
        z3 = lambda n: wp.zeros(n, dtype=wp.vec3d, device=dev)  # noqa: E731
        self.geometry = Geometry(
            q=wp.zeros(rod.n_dof, dtype=wp.float64, device=dev),
            tangent=z3(E), length=wp.zeros(E, dtype=wp.float64, device=dev), u=z3(E), v=z3(E),
            d1=z3(E), d2=z3(E), kb=z3(S), ref_twist=wp.zeros(S, dtype=wp.float64, device=dev),
            holonomy=z3(E), holonomy_hess=wp.zeros(E, dtype=wp.mat33d, device=dev))

    def update(self, q: wp.array) -> Geometry:
        """Frames of q, transported from the step-start reference (which is left unchanged)."""
        g, r, rod = self.geometry, self.reference, self.rod
        g.q = q
        self._launches.launch(edge_frames_kernel, rod.n_edges,
                              [q, self.edge_vertices, r.tangent, r.u],
                              [g.tangent, g.length, g.u, g.v, g.d1, g.d2, int(self.exact),
                               g.holonomy, g.holonomy_hess], self.device)
        if rod.n_stencils:
            self._launches.launch(stencil_frames_kernel, rod.n_stencils,
                                  [self.stencil_edges, g.tangent, g.u, r.twist],
                                  [g.kb, g.ref_twist], self.device)
        return g

    def commit(self) -> None:
        """Make the frames of the last ``update`` the new step-start frames."""
        g, r = self.geometry, self.reference
        for dst, src in ((r.tangent, g.tangent), (r.u, g.u), (r.twist, g.ref_twist)):
            if self.device.is_cpu:  # a NumPy copy of the shared memory: a few µs where wp.copy takes ~15
                np.copyto(self._host(dst), self._host(src))
            else:
                wp.copy(dst, src)

    def _host(self, array: wp.array) -> np.ndarray:
        """The NumPy view of a CPU array, cached (the array is kept with it, so its id is not reused)."""
        hit = self._views.get(id(array))
        if hit is None or hit[0] is not array:
            hit = self._views[id(array)] = (array, array.numpy())
        return hit[1]

    def initialize(self, q, d1=None) -> Geometry:
        """Reference frames for a new rod at configuration q (numpy or wp array, (n_dof,)).

        d1: (E, 3) directions; u_j is d1_j made ⟂ t_j (so θ = 0 makes the material d1 that field).
        Without d1, u is space-parallel transported along the rod from an arbitrary u_0.
        Each stencil's reference twist is the representative (mod 2π) of the angle between the
        transported u_e and u_f that puts the stencil's twist m_ref + θ_f − θ_e in (−π, π]: the
        smallest rotation the material frames allow. A resolved rod twists far less than π per
        stencil, so this recovers the twist of any state whose θ's were continued in time (a
        reference twist accumulated past ±π, compensated by the θ's, as a long run leaves it), and
        it puts turns stored in the θ's (a closed rod's θ running through 2πn) into the seam's
        stencil. (Wrapping m_ref alone would add ±2π to such a stencil's twist: an energy of
        (2π)² GJ / Δs out of nothing, and a closed rod whose total twist changed by a turn.)
        Returns the geometry (frames committed).
        """
        rod = self.rod
        qn = q.numpy() if isinstance(q, wp.array) else np.asarray(q, np.float64)
        x = np.zeros((rod.n_vertices, 3))
        idx = 4 * np.arange(rod.n_vertices)
        for k in range(3):
            x[:, k] = qn[idx + k]
        e = x[rod.edge_vertices[:, 1]] - x[rod.edge_vertices[:, 0]]
        t = e / np.linalg.norm(e, axis=1)[:, None]
        if d1 is not None:
            d = np.asarray(d1, np.float64).reshape(rod.n_edges, 3)
            u = d - np.sum(d * t, axis=1)[:, None] * t
            nu = np.linalg.norm(u, axis=1)
            if np.any(nu < 1e-8):
                raise ValueError("d1 is parallel to a tangent")
            u /= nu[:, None]
        else:
            u = np.zeros_like(t)
            u[0] = _perpendicular(t[0])
            for j in range(1, rod.n_edges):
                w = _transport_np(u[j - 1], t[j - 1], t[j])
                w -= np.dot(w, t[j]) * t[j]
                u[j] = w / np.linalg.norm(w)
        dev = self.device
        self.reference.tangent.assign(wp.array(t, dtype=wp.vec3d, device=dev))
        self.reference.u.assign(wp.array(u, dtype=wp.vec3d, device=dev))
        self.reference.twist.zero_()
        qa = q if isinstance(q, wp.array) else wp.array(qn, dtype=wp.float64, device=dev)
        self.update(qa)
        if rod.n_stencils:
            edges = np.asarray(rod.stencil_edges).reshape(-1, 2)
            theta = qn[4 * np.arange(rod.n_edges) + 3]
            m_ref = self.geometry.ref_twist.numpy()
            twist = m_ref + theta[edges[:, 1]] - theta[edges[:, 0]]
            wrapped = twist - 2.0 * math.pi * np.ceil((twist - math.pi) / (2.0 * math.pi))
            self.geometry.ref_twist.assign(wp.array(m_ref + (wrapped - twist), dtype=wp.float64, device=dev))
        self.commit()
        return self.geometry
