"""The effect contract, the rod arrays every effect reads, and the chain rule shared by all stencils.

An *effect* is one physical energy term (stretch, bend, twist, gravity, ...).  Each lives in its own
module with three layers (STYLE item 3): ``@wp.func`` per-stencil math, a ``@wp.kernel`` that indexes and
writes (outputs last), and a small launcher, ``Effect.accumulate``, that returns at once when there is
nothing to do.  Effects are found through the registry :func:`effect_class`; a built-in effect's module
(and so its Warp kernels) is imported only when that effect is asked for, and a Warp module is compiled
only at its first launch, so effects that a scene does not list cost nothing.

DoF layout (docs/design.md §3, fixed): vertex i position at ``q[4i:4i+3]``, edge j twist angle at ``q[4j+3]``.

The bend/twist stencil at vertex c (prev p, next n, edges e = p→c and f = c→n) has 11 local DoFs
``[x_p(3), θ_e, x_c(3), θ_f, x_n(3)]``.  Its math is written in *edge coordinates* (derivatives with
respect to the edge vectors e, f and the angles θ_e, θ_f, collected in :class:`StencilDiff`) and mapped
to the vertices by :func:`scatter_stencil` with x_p ← −∂/∂e, x_c ← ∂/∂e − ∂/∂f, x_n ← ∂/∂f.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import warp as wp

from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

#: Local offsets of the stencil's DoF groups in the 11-vector [x_p, θ_e, x_c, θ_f, x_n].
P0, TE, C0, TF, N0 = 0, 3, 4, 7, 8
STENCIL_DOFS = 11


# --------------------------------------------------------------------------------------------------
# Rod arrays: what the Model fills (numpy, host side).
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MomentLaw:
    """The bend effect's tanh moment law f(κ) = κ_y tanh(κ/κ_y) + α κ (``dersim.effects.bend``): κ_y
    (1/length) and α per curvature component (κ1, κ2); κ_y = 0 leaves a component linear."""

    kappa_y: tuple[float, float]
    alpha: tuple[float, float]


@dataclass
class RodArrays:
    """Topology, rest quantities and stiffness of one rod, as plain numpy arrays (host side).

    N vertices, E edges (N−1 open, N closed), S bend/twist stencils (N−2 open, N closed).
    Nondimensional units of docs/design.md §3 (GJ = 1, mass per unit length 1).

    Attributes:
        n_vertices: N.
        closed: whether edge N−1 joins vertex N−1 to vertex 0.
        edge_vertices: (E, 2) int32, edge j runs from ``edge_vertices[j, 0]`` to ``edge_vertices[j, 1]``.
        stencil_vertices: (S, 3) int32, [p, c, n] of each stencil.
        stencil_edges: (S, 2) int32, [e, f] with e = p→c and f = c→n.
        rest_length: (E,) float64, rest edge length |ē|.
        voronoi_length: (S,) float64, rest Voronoi length l̄ = (|ē_e| + |ē_f|)/2.
        stretch_stiffness: (E,) float64, k_s per edge (energy ½ k_s |ē| (|e|/|ē| − 1)²).
        bend_stiffness: (S, 2) float64, (a, b) per stencil.
        twist_stiffness: (S,) float64, twist stiffness per stencil (GJ = 1 by default).
        rest_twist: (S,) float64, rest twist m̄ per stencil (integrated, radians).
        vertex_mass: (N,) float64, lumped vertex masses (for gravity).
        gravity: (3,) float64 acceleration g, or None.
        contact: the contact effects' constants (``dersim.effects.contact_params.ContactParameters``),
            or None when neither ``contact`` nor ``plane`` is simulated.
        loads: the ``load`` effect's forces and moments (``dersim.effects.load.LoadArrays``), or None
            when the scene has no [[load]].
        bend_law: the bend effect's nonlinear moment law (:class:`MomentLaw`), or None
            for the linear one.
    """

    n_vertices: int
    closed: bool
    edge_vertices: np.ndarray
    stencil_vertices: np.ndarray
    stencil_edges: np.ndarray
    rest_length: np.ndarray
    voronoi_length: np.ndarray
    stretch_stiffness: np.ndarray
    bend_stiffness: np.ndarray
    twist_stiffness: np.ndarray
    rest_twist: np.ndarray
    vertex_mass: np.ndarray
    gravity: np.ndarray | None = None
    contact: object | None = None
    loads: object | None = None
    bend_law: object | None = None

    @property
    def n_edges(self) -> int:
        return len(self.edge_vertices)

    @property
    def n_stencils(self) -> int:
        return len(self.stencil_vertices)

    @property
    def n_dof(self) -> int:
        return 4 * self.n_vertices - (0 if self.closed else 1)

    @classmethod
    def build(
        cls,
        n_vertices: int,
        closed: bool,
        rest_length,
        bend_stiffness=(1.0, 1.0),
        stretch_stiffness=1.0,
        twist_stiffness=1.0,
        rest_twist=0.0,
        vertex_mass=None,
        gravity=None,
    ) -> "RodArrays":
        """Chain topology for N vertices; scalars broadcast (``bend_stiffness`` to (S, 2)).

        ``vertex_mass`` defaults to the lumped mass of unit mass per length (half of each adjacent
        rest edge).
        """
        N = int(n_vertices)
        if N < (3 if closed else 2):
            raise ValueError(f"n_vertices={N} too small for a {'closed' if closed else 'open'} rod")
        E = N if closed else N - 1
        ev = np.stack([np.arange(E), (np.arange(E) + 1) % N], axis=1).astype(np.int32)
        c = np.arange(N) if closed else np.arange(1, N - 1)
        sv = np.stack([(c - 1) % N, c, (c + 1) % N], axis=1).astype(np.int32)
        se = np.stack([(c - 1) % E if closed else c - 1, c], axis=1).astype(np.int32)
        S = len(c)
        L = np.broadcast_to(np.asarray(rest_length, np.float64), (E,)).copy()
        if np.any(L <= 0):
            raise ValueError("rest_length must be positive")
        vor = 0.5 * (L[se[:, 0]] + L[se[:, 1]]) if S else np.zeros(0)
        if vertex_mass is None:
            vertex_mass = np.zeros(N)
            np.add.at(vertex_mass, ev[:, 0], 0.5 * L)
            np.add.at(vertex_mass, ev[:, 1], 0.5 * L)
        return cls(
            n_vertices=N,
            closed=bool(closed),
            edge_vertices=ev,
            stencil_vertices=sv,
            stencil_edges=se,
            rest_length=L,
            voronoi_length=vor,
            stretch_stiffness=np.broadcast_to(np.asarray(stretch_stiffness, np.float64), (E,)).copy(),
            bend_stiffness=np.broadcast_to(np.asarray(bend_stiffness, np.float64), (S, 2)).copy(),
            twist_stiffness=np.broadcast_to(np.asarray(twist_stiffness, np.float64), (S,)).copy(),
            rest_twist=np.broadcast_to(np.asarray(rest_twist, np.float64), (S,)).copy(),
            vertex_mass=np.broadcast_to(np.asarray(vertex_mass, np.float64), (N,)).copy(),
            gravity=None if gravity is None else np.asarray(gravity, np.float64).reshape(3),
        )

    def stencil_dofs(self) -> np.ndarray:
        """(S, 11) int32 global DoFs [x_p(3), θ_e, x_c(3), θ_f, x_n(3)] of each stencil."""
        p, c, n = (self.stencil_vertices[:, k].astype(np.int64) for k in range(3))
        e, f = (self.stencil_edges[:, k].astype(np.int64) for k in range(2))
        cols = [4 * p, 4 * p + 1, 4 * p + 2, 4 * e + 3, 4 * c, 4 * c + 1, 4 * c + 2, 4 * f + 3,
                4 * n, 4 * n + 1, 4 * n + 2]
        return np.stack(cols, axis=1).astype(np.int32).reshape(-1, STENCIL_DOFS)

    def edge_dofs(self) -> np.ndarray:
        """(E, 6) int32 global DoFs [x_a(3), x_b(3)] of each edge's end vertices."""
        a, b = (self.edge_vertices[:, k].astype(np.int64) for k in range(2))
        cols = [4 * a, 4 * a + 1, 4 * a + 2, 4 * b, 4 * b + 1, 4 * b + 2]
        return np.stack(cols, axis=1).astype(np.int32).reshape(-1, 6)


# --------------------------------------------------------------------------------------------------
# Buffers the effects write into.
# --------------------------------------------------------------------------------------------------
@dataclass
class Buffers:
    """Outputs of one evaluation (device arrays, float64).

    energy: (n_effects,) one slot per effect, in the order of ``Assembly.effects``.
    grad: (n_dof,) dense gradient ∂ε/∂q.
    hess: (nnz,) CSR data of the Hessian over ``Assembly``'s fixed pattern.
    """

    energy: wp.array
    grad: wp.array
    hess: wp.array

    def zero(self) -> None:
        self.energy.zero_()
        self.grad.zero_()
        self.hess.zero_()


# --------------------------------------------------------------------------------------------------
# Chain rule in edge coordinates, shared by bend and twist.
# --------------------------------------------------------------------------------------------------
@wp.struct
class StencilDiff:
    """Value, gradient and Hessian of a scalar stencil function w.r.t. (e, f, θ_e, θ_f).

    he_te is ∂²/∂e∂θ_e, hf_tf is ∂²/∂f∂θ_f, etc.; hef is ∂²/∂e∂f (row e, column f).
    """

    value: wp.float64
    ge: wp.vec3d
    gf: wp.vec3d
    gte: wp.float64
    gtf: wp.float64
    hee: wp.mat33d
    hef: wp.mat33d
    hff: wp.mat33d
    he_te: wp.vec3d
    he_tf: wp.vec3d
    hf_te: wp.vec3d
    hf_tf: wp.vec3d
    htt_ee: wp.float64
    htt_ef: wp.float64
    htt_ff: wp.float64


@wp.func
def scalar_law(d: StencilDiff, value: wp.float64, g1: wp.float64, g2: wp.float64) -> StencilDiff:
    """Derivatives of φ(r) given r's derivatives d, with φ(r) = ``value``, φ′(r) = ``g1``,
    φ″(r) = ``g2``: ∇ = g1 ∇r, ∇² = g2 ∇r ∇rᵀ + g1 ∇²r."""
    o = StencilDiff()
    o.value = value
    o.ge = g1 * d.ge
    o.gf = g1 * d.gf
    o.gte = g1 * d.gte
    o.gtf = g1 * d.gtf
    o.hee = g2 * wp.outer(d.ge, d.ge) + g1 * d.hee
    o.hef = g2 * wp.outer(d.ge, d.gf) + g1 * d.hef
    o.hff = g2 * wp.outer(d.gf, d.gf) + g1 * d.hff
    o.he_te = g2 * d.gte * d.ge + g1 * d.he_te
    o.he_tf = g2 * d.gtf * d.ge + g1 * d.he_tf
    o.hf_te = g2 * d.gte * d.gf + g1 * d.hf_te
    o.hf_tf = g2 * d.gtf * d.gf + g1 * d.hf_tf
    o.htt_ee = g2 * d.gte * d.gte + g1 * d.htt_ee
    o.htt_ef = g2 * d.gte * d.gtf + g1 * d.htt_ef
    o.htt_ff = g2 * d.gtf * d.gtf + g1 * d.htt_ff
    return o


@wp.func
def square_law(d: StencilDiff, r: wp.float64, c: wp.float64) -> StencilDiff:
    """Derivatives of ½ c r² given r's derivatives d (r's value is passed as ``r``):
    ∇ = c r ∇r, ∇² = c (∇r ∇rᵀ + r ∇²r)."""
    return scalar_law(d, wp.float64(0.5) * c * r * r, c * r, c)


@wp.func
def add_diff(a: StencilDiff, b: StencilDiff) -> StencilDiff:
    """Sum of two stencil derivative sets."""
    o = StencilDiff()
    o.value = a.value + b.value
    o.ge = a.ge + b.ge
    o.gf = a.gf + b.gf
    o.gte = a.gte + b.gte
    o.gtf = a.gtf + b.gtf
    o.hee = a.hee + b.hee
    o.hef = a.hef + b.hef
    o.hff = a.hff + b.hff
    o.he_te = a.he_te + b.he_te
    o.he_tf = a.he_tf + b.he_tf
    o.hf_te = a.hf_te + b.hf_te
    o.hf_tf = a.hf_tf + b.hf_tf
    o.htt_ee = a.htt_ee + b.htt_ee
    o.htt_ef = a.htt_ef + b.htt_ef
    o.htt_ff = a.htt_ff + b.htt_ff
    return o


@wp.func
def regauge(d: StencilDiff, we: wp.vec3d, wf: wp.vec3d, He: wp.mat33d, Hf: wp.mat33d,
            hessian: int) -> StencilDiff:
    """Derivatives of F(e, f, θ_e + φ_e(e), θ_f + φ_f(f)) from those of F (chain rule), with
    ∇φ = w, ∇²φ = H per edge (:class:`dersim.frames.Geometry` ``holonomy``, ``holonomy_hess``):
    g_e += g_θe w_e;  H_ee += h_eθe w_eᵀ + w_e h_eθeᵀ + h_θeθe w_e w_eᵀ + g_θe H_e;
    H_ef += h_eθf w_fᵀ + w_e h_fθeᵀ + h_θeθf w_e w_fᵀ;  h_eθe += h_θeθe w_e;  h_fθe += h_θeθf w_f; …"""
    o = StencilDiff()
    o.value = d.value
    o.gte = d.gte
    o.gtf = d.gtf
    o.htt_ee = d.htt_ee
    o.htt_ef = d.htt_ef
    o.htt_ff = d.htt_ff
    o.ge = d.ge + d.gte * we
    o.gf = d.gf + d.gtf * wf
    if hessian != 0:
        o.hee = d.hee + wp.outer(d.he_te, we) + wp.outer(we, d.he_te) \
            + d.htt_ee * wp.outer(we, we) + d.gte * He
        o.hef = d.hef + wp.outer(d.he_tf, wf) + wp.outer(we, d.hf_te) + d.htt_ef * wp.outer(we, wf)
        o.hff = d.hff + wp.outer(d.hf_tf, wf) + wp.outer(wf, d.hf_tf) \
            + d.htt_ff * wp.outer(wf, wf) + d.gtf * Hf
        o.he_te = d.he_te + d.htt_ee * we
        o.he_tf = d.he_tf + d.htt_ef * we
        o.hf_te = d.hf_te + d.htt_ef * wf
        o.hf_tf = d.hf_tf + d.htt_ff * wf
    return o


@wp.func
def add_block33(hess: wp.array(dtype=wp.float64), pos: wp.array3d(dtype=wp.int32), s: int,
                i0: int, j0: int, m: wp.mat33d):
    """hess[pos[s, i0+i, j0+j]] += m[i, j] and the transposed block at (j0, i0)."""
    for i in range(3):
        for j in range(3):
            wp.atomic_add(hess, pos[s, i0 + i, j0 + j], m[i, j])
            if i0 != j0:
                wp.atomic_add(hess, pos[s, j0 + j, i0 + i], m[i, j])


@wp.func
def add_block31(hess: wp.array(dtype=wp.float64), pos: wp.array3d(dtype=wp.int32), s: int,
                i0: int, j: int, v: wp.vec3d):
    """Column block hess[(i0..i0+2, j)] += v and the transposed row block."""
    for i in range(3):
        wp.atomic_add(hess, pos[s, i0 + i, j], v[i])
        wp.atomic_add(hess, pos[s, j, i0 + i], v[i])


@wp.func
def scatter_stencil(s: int, d: StencilDiff, dofs: wp.array2d(dtype=wp.int32),
                    pos: wp.array3d(dtype=wp.int32), hessian: int,
                    grad: wp.array(dtype=wp.float64), hess: wp.array(dtype=wp.float64)):
    """Map edge-coordinate derivatives to the stencil's 11 DoFs and add them to grad and CSR data:
    x_p ← −∂/∂e, x_c ← ∂/∂e − ∂/∂f, x_n ← ∂/∂f (e = x_c − x_p, f = x_n − x_c)."""
    gp = -d.ge
    gc = d.ge - d.gf
    gn = d.gf
    for i in range(3):
        wp.atomic_add(grad, dofs[s, P0 + i], gp[i])
        wp.atomic_add(grad, dofs[s, C0 + i], gc[i])
        wp.atomic_add(grad, dofs[s, N0 + i], gn[i])
    wp.atomic_add(grad, dofs[s, TE], d.gte)
    wp.atomic_add(grad, dofs[s, TF], d.gtf)
    if hessian != 0:
        hfe = wp.transpose(d.hef)
        add_block33(hess, pos, s, P0, P0, d.hee)
        add_block33(hess, pos, s, P0, C0, d.hef - d.hee)
        add_block33(hess, pos, s, P0, N0, -d.hef)
        add_block33(hess, pos, s, C0, C0, d.hee - d.hef - hfe + d.hff)
        add_block33(hess, pos, s, C0, N0, d.hef - d.hff)
        add_block33(hess, pos, s, N0, N0, d.hff)
        add_block31(hess, pos, s, P0, TE, -d.he_te)
        add_block31(hess, pos, s, C0, TE, d.he_te - d.hf_te)
        add_block31(hess, pos, s, N0, TE, d.hf_te)
        add_block31(hess, pos, s, P0, TF, -d.he_tf)
        add_block31(hess, pos, s, C0, TF, d.he_tf - d.hf_tf)
        add_block31(hess, pos, s, N0, TF, d.hf_tf)
        wp.atomic_add(hess, pos[s, TE, TE], d.htt_ee)
        wp.atomic_add(hess, pos[s, TF, TF], d.htt_ff)
        wp.atomic_add(hess, pos[s, TE, TF], d.htt_ef)
        wp.atomic_add(hess, pos[s, TF, TE], d.htt_ef)


# --------------------------------------------------------------------------------------------------
# Launching.
# --------------------------------------------------------------------------------------------------
class LaunchCache:
    """``wp.launch`` with the argument packing done once: the recorded launch is replayed while the
    same arrays and scalars are passed again (the usual case: fixed buffers, one step after another).
    Arrays and other objects are keyed by identity (do not mutate a vector argument in place); the
    cache keeps them alive, so their ids cannot be reused while they are keys."""

    def __init__(self, max_entries: int = 16):
        self._entries: dict = {}
        self.max_entries = max_entries

    def launch(self, kernel, dim: int, inputs: list, outputs: list, device) -> None:
        args = (*inputs, *outputs)
        key = (kernel.key, dim, *(a if isinstance(a, (bool, int, float)) else id(a) for a in args))
        hit = self._entries.get(key)
        if hit is not None:
            hit[0].launch()
            return
        cmd = wp.launch(kernel, dim=dim, inputs=list(inputs), outputs=list(outputs), device=device,
                        record_cmd=True)
        cmd.launch()
        if len(self._entries) >= self.max_entries:  # drop the oldest (e.g. after buffers changed)
            self._entries.pop(next(iter(self._entries)))
        self._entries[key] = (cmd, args)


# --------------------------------------------------------------------------------------------------
# Effect base class and registry.
# --------------------------------------------------------------------------------------------------
class Effect(ABC):
    """One energy term.  Subclasses set ``name`` and implement ``accumulate`` (and, when they write a
    Hessian, ``dof_stencils``).

    Life cycle: construct from :class:`RodArrays` → the :class:`~dersim.assembly.Assembly` collects
    ``dof_stencils()`` and calls ``bind(assembly, slot)`` → ``accumulate(...)`` once per evaluation.
    """

    name: ClassVar[str] = ""
    #: Whether ``accumulate`` only launches kernels on arrays that live as long as the effect (no host
    #: work, no array replaced between calls), so that a recorded graph may replay it
    #: (``dersim.system.RodSystem``).
    capturable: ClassVar[bool] = False

    def __init__(self, rod: RodArrays, device: str | None = None):
        self.rod = rod
        self.device = wp.get_device(device)
        self.slot = -1
        self.positions: wp.array | None = None
        self._launches = LaunchCache()

    def launch(self, kernel, dim: int, inputs: list, outputs: list) -> None:
        """Launch one of this effect's kernels on its device (argument packing cached)."""
        self._launches.launch(kernel, dim, inputs, outputs, self.device)

    def dof_stencils(self) -> np.ndarray | None:
        """(n_stencils, n_local) int32 global DoFs whose Hessian block this effect writes, or None
        when it writes no Hessian (e.g. gravity)."""
        return None

    def bind(self, assembly, slot: int) -> None:
        """Receive the energy slot and the (n_stencils, n_local, n_local) int32 CSR positions."""
        self.slot = slot
        pos = assembly.positions(self)
        self.positions = None if pos is None else wp.array(pos, dtype=wp.int32, device=self.device)

    @abstractmethod
    def accumulate(self, geometry, rest_kappa, buffers: Buffers, hessian: bool) -> None:
        """Add this term's energy (into ``buffers.energy[slot]``), gradient and, when ``hessian``,
        Hessian, at the configuration described by ``geometry`` (a :class:`~dersim.frames.Geometry`)."""


_REGISTRY: dict[str, type[Effect]] = {}

#: Built-in effects and the module that defines each; imported on first request only.
BUILTIN_EFFECTS = {
    "stretch": "dersim.effects.stretch",
    "bend": "dersim.effects.bend",
    "twist": "dersim.effects.twist",
    "gravity": "dersim.effects.gravity",
    "contact": "dersim.effects.contact",
    "plane": "dersim.effects.contact_plane",
    "load": "dersim.effects.load",
}


#: Effects that one kernel evaluates together when all are listed, and the module with that kernel's
#: launcher (``fuse(effects)``, returning an object with ``members`` and ``accumulate``, or None);
#: imported on first request only.
FUSED_EFFECTS = {("bend", "twist"): "dersim.effects.stencil"}


def fused_terms(effects: list[Effect]) -> list:
    """The fused launchers (:data:`FUSED_EFFECTS`) that apply to the bound ``effects``."""
    names = {e.name for e in effects}
    out = []
    for group, module in FUSED_EFFECTS.items():
        if set(group) <= names:
            fused = importlib.import_module(module).fuse(effects)
            if fused is not None:
                out.append(fused)
    return out


def register_effect(cls: type[Effect]) -> type[Effect]:
    """Class decorator: make ``cls`` available as ``effect_class(cls.name)``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    _REGISTRY[cls.name] = cls
    return cls


def effect_class(name: str) -> type[Effect]:
    """The Effect class registered under ``name`` (importing a built-in's module on demand)."""
    if name not in _REGISTRY and name in BUILTIN_EFFECTS:
        importlib.import_module(BUILTIN_EFFECTS[name])
    try:
        return _REGISTRY[name]
    except KeyError:
        known = sorted(set(_REGISTRY) | set(BUILTIN_EFFECTS))
        raise ValueError(f"unknown effect {name!r}; known effects: {known}") from None


def make_effects(names, rod: RodArrays, device: str | None = None) -> list[Effect]:
    """Construct the effects listed in ``names`` (order kept, duplicates rejected)."""
    names = list(names)
    if len(set(names)) != len(names):
        raise ValueError(f"effects listed twice: {names}")
    return [effect_class(n)(rod, device) for n in names]
