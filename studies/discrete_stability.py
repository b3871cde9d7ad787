"""Discrete stability as a bridge: the DER equilibrium of the same scene and the lowest eigenvalues of its
Hessian with the rigid modes removed, to compare with the conjugate-point label of the continuum state.

The scene is copied with the rigid-mode pins of the closed rod (vertex 0, two components of vertex 1,
θ_0 — exactly the six rigid modes), the elastic effects only, the continued parameters (O_c, every
crease angle γ, a constant κ20a on every actuated segment), and the continuum state sampled with its
collocation polynomials at the vertices (positions) and the edge midpoints (d1). Two stages take it to
the discrete equilibrium, stable or not, without a minimizer of ε over the whole rod:

1. **Sharp features relaxed locally.** Where the rest curvature changes over a width C below the mesh
   spacing (a crease, an actuation end) the sampled start is far from the discrete crease shape: forces
   ~10⁴–10⁵ and a few negative Hessian eigenvalues ~−10² localized there. ε is minimized over the DoFs
   of a few vertices around each such feature with every other DoF held (``dersim.equilibrium.
   newton_on_energy``); the held rod keeps the global soft modes, so an unstable state stays unstable.
2. **Newton on ∇ε = 0 over all free DoFs**, with Deuflhard's error-oriented damping (the natural
   monotonicity test: a trial step λΔq is accepted when the simplified correction H⁻¹∇ε(q + λΔq), with
   the same factorization, is shorter than (1 − λ/4)|Δq|). The test is affine invariant, so it is blind
   to the stretch stiffness EA/GJ ~ 10⁶ that makes |∇ε| useless as a merit (a linearized rotation
   stretches the edges to second order), and it has no preference between minima and saddles of ε.
   Frames are committed after every accepted step.

Converged when the Newton correction is below ``tol`` (max over the DoFs, in units of the facet length
and radians) after a full step; the gradient there sits at its round-off floor (~10⁻⁶ of forces whose
Hessian entries reach 10¹⁰). The Hessian restricted to the free DoFs is positive definite exactly when
the discrete equilibrium is stable; its number of negative eigenvalues is the discrete index, the
counterpart of the continuum conjugate-point index (``statics.stability``).

It sits in ``studies`` (above both engines): it is the bridge's other direction, static → discrete.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from numpy.typing import NDArray

from dersim.control import Control
from dersim.equilibrium import newton_on_energy, rigid_pins
from dersim.integrator import StepFailure
from dersim.initial import edge_tangents, orthonormalize
from dersim.model import Model, build_model
from dersim.system import RodSystem
from scenarios.spec import EffectsSpec, InitialSpec, Scene, ScheduleSpec
from statics.cache import static_solution
from statics.judge import Judge
from statics.rod import crease_weights, frames
import studies.starts  # noqa: F401  (registers the continuum static starts with the engine)


@dataclass
class DiscreteStability:
    """Lowest eigenvalues (ascending) of the free-DoF Hessian at the discrete equilibrium, the largest
    |∂ε/∂q| over the free DoFs reached, the Newton iterations, the elastic energy ε (bend + twist), the
    label, the DoF vector, whether Newton converged (label and index mean nothing otherwise), the index
    (negative eigenvalues of the free-DoF Hessian, the six rigid modes pinned), and the same count at
    the start after the local relaxation of stage 1 (a diagnostic: near a critical point, where an
    eigenvalue is small, the two may differ); the material directors d1 (E, 3) from which the twist
    angles in q are measured, and the eigenvectors of ``eigenvalues`` on all DoFs (n_dof, n_eigs; zero
    on the pins)."""

    eigenvalues: NDArray
    gradient_norm: float
    iterations: int
    energy: float
    stable: bool
    q: NDArray
    converged: bool = True
    index: int = 0
    start_index: int = 0
    d1: NDArray | None = None
    modes: NDArray | None = None


def discrete_stability(scene: Scene, state: str, vertices: int | None = None, **kw) -> DiscreteStability:
    """Discrete stability of the named cached static state of ``scene``."""

    rs, X, p = static_solution(scene, state)
    return discrete_stability_of(rs, X, p, vertices, **kw)


def discrete_scene(scene: Scene, p: NDArray, vertices: int | None = None) -> Scene:
    """``scene`` at the statics' parameters p = (O_c, γ (radians, the first crease's; every crease turns
    by its own ratio to it, as in ``statics.rod``), κ20a (every actuated segment, constant in time)), with
    the rigid-mode pins and the elastic effects only."""
    weights = crease_weights(scene)
    rest = replace(scene.rest, overcurvature=float(p[0]),
                   creases=tuple(replace(c, angle=float(p[1]) if w == 1.0 else math.pi - (math.pi - float(p[1])) * w)
                                 for c, w in zip(scene.rest.creases, weights)))
    actuation = tuple(replace(a, kappa20a=ScheduleSpec(times=(0.0,), values=(float(p[2]),)))
                      for a in scene.actuation)
    rod = scene.rod if vertices is None else replace(scene.rod, vertices=vertices)
    return replace(scene, rod=rod, rest=rest, actuation=actuation,
                   boundary=replace(scene.boundary, pin_rigid_modes=True),
                   effects=EffectsSpec(enabled=("stretch", "bend", "twist")),
                   initial=InitialSpec(shape="circle"))


def feature_dofs(model: Model, margin: int = 3) -> NDArray[np.int64]:
    """DoFs (positions of the vertices, twist of the edges) within ``margin`` vertices plus 4C of each
    sharp feature of the rest curvature: every crease centre and every actuation end."""
    scene = model.scene
    features = [(c.centre, c.C + 0.5 * c.plateau) for c in scene.rest.creases]
    features += [(math.fmod(s, model.length), a.C) for a in scene.actuation for s in (a.begin, a.end)]
    n = model.n_vertices
    h = float(np.min(model.rest_length))
    vertices = []
    for centre, width in features:
        d = np.abs((model.s - centre + 0.5 * model.length) % model.length - 0.5 * model.length)
        c = int(np.argmin(d))
        w = margin + int(math.ceil(4.0 * width / h))
        vertices.append(np.arange(c - w, c + w + 1) % n)
    if not vertices:
        return np.zeros(0, dtype=np.int64)
    v = np.unique(np.concatenate(vertices))
    edges = v[v < model.n_edges]
    return np.sort(np.concatenate([4 * v, 4 * v + 1, 4 * v + 2, 4 * edges + 3])).astype(np.int64)


def closed_tangents(t: NDArray, h: NDArray, sweeps: int = 6) -> NDArray:
    """The unit edge directions nearest ``t`` (E, 3) whose edges of lengths ``h`` close the ring:
    t_i ← (t_i + P_i c)/|t_i + P_i c| with P_i = I − t_i t_iᵀ and c solving Σ h_i P_i c = −Σ h_i t_i,
    repeated until the gap Σ h_i t_i is at round-off. Each direction turns by ~|c| (of the order of the
    gap over l), smoothly along s; no edge changes its length."""
    for _ in range(sweeps):
        gap = np.sum(h[:, None] * t, axis=0)
        if np.linalg.norm(gap) <= 1e-15 * float(np.sum(h)):
            break
        P = np.eye(3)[None] - t[:, :, None] * t[:, None, :]
        c = np.linalg.solve(np.sum(h[:, None, None] * P, axis=0), -gap)
        t = t + np.einsum("nij,j->ni", P, c)
        t = t / np.linalg.norm(t, axis=1)[:, None]
    return t


def sampled_start(rs, X: NDArray, model: Model) -> tuple[NDArray, NDArray]:
    """Vertex positions (N, 3) and edge directors d1 (E, 3) of the continuum state X on the model's mesh.

    Each edge is laid with its rest length along the continuum tangent d3 at its midpoint, from the
    continuum's vertex 0, so the turning between consecutive edges is the continuum's turning over the
    vertex's Voronoi cell, the quantity the discrete rest curvature integrates (a crease narrower than
    the mesh is not split between its vertex and the neighbours as chords of the continuum curve split
    it). The midpoint tangents do not close the ring: across a crease of width C < h the midpoint rule
    misses ∫t ds by up to ~h (gap 3.6×10⁻⁴ at n_c = 1, h = 2.5 C). The directions are turned to close
    it (``closed_tangents``) instead of spreading the gap over the vertices: spread, it strains the
    edges by up to the gap over l, a tension EA·strain ~ 10²–10³ GJ/l² that made the start Hessian
    indefinite (eigenvalues to −10⁴ at h = 7.5 C) and Newton fail (n_c = 1 and 3 at 200 vertices).
    """
    s_mid = model.s[model.edge_vertices[:, 0]] + 0.5 * model.rest_length
    _, x, d1, _ = rs.state_arrays(X, np.append(model.s[:1], s_mid))
    tangents = closed_tangents(frames(rs.col.evaluate(X, s_mid))[3], model.rest_length)
    steps = model.rest_length[:, None] * tangents
    pos = x[0] + np.vstack([np.zeros(3), np.cumsum(steps, axis=0)[:-1]])
    return pos, orthonormalize(d1[1:], edge_tangents(model, pos))


def discrete_stability_of(rs, X: NDArray, p: NDArray, vertices: int | None = None, n_eigs: int = 6,
                          tol: float = 1e-10, max_iter: int = 60) -> DiscreteStability:
    """Discrete stability of the continuum state X (of ``rs``: a RodStatics) at parameters p."""

    model = build_model(discrete_scene(rs.scene, p, vertices))
    x, d1 = sampled_start(rs, X, model)
    q = np.zeros(model.n_dof)
    model.positions(q)[:] = x
    system = RodSystem(model, q, d1)
    system.set_rest_kappa(Control.from_initial(model, q).rest_kappa(0.0))
    free = np.setdiff1d(np.arange(model.n_dof), rigid_pins(model))

    local = feature_dofs(model)
    if local.size:
        held = np.setdiff1d(np.arange(model.n_dof), local)
        try:
            q = newton_on_energy(system, model, q, held, 1e-9, 100).q.copy()
        except StepFailure:
            pass  # the global Newton starts from the sampled state; ``converged`` tells how it ended
        system.commit(q)

    def hessian(qq: NDArray) -> tuple[NDArray, sp.csc_matrix]:
        ev = system.evaluate(qq, True)
        H = sp.csr_matrix((ev.hessian_data.copy(), system.indices, system.indptr),
                          shape=(model.n_dof, model.n_dof))
        return ev.gradient[free].copy(), H[free][:, free].tocsc()

    def index_of(H: sp.csc_matrix) -> tuple[NDArray, int]:
        w = np.linalg.eigvalsh(0.5 * (H + H.T).toarray())
        return w, int(np.sum(w < 0.0))

    def modes_of(H: sp.csc_matrix) -> tuple[NDArray, NDArray]:
        w, V = np.linalg.eigh(0.5 * (H + H.T).toarray())
        full = np.zeros((model.n_dof, n_eigs))
        full[free] = V[:, :n_eigs]
        return w, full

    g, H = hessian(q)
    start_index = index_of(H)[1]
    converged, lam, it = False, 1.0, 0
    for it in range(1, max_iter + 1):
        lu = splu(H)
        dq = lu.solve(-g)
        norm = float(np.linalg.norm(dq))
        if np.max(np.abs(dq)) < tol * max(1.0, float(np.max(np.abs(q)))):
            converged = True
            break
        lam = min(1.0, 2.0 * lam)
        while True:
            trial = q.copy()
            trial[free] += lam * dq
            bar = lu.solve(-system.evaluate(trial, False).gradient[free])
            if np.linalg.norm(bar) <= (1.0 - 0.25 * lam) * norm or lam < 1e-4:
                break
            # Deuflhard's prediction of the damping from the observed nonlinearity, at least halved
            estimate = 0.5 * norm * lam * lam / max(float(np.linalg.norm(bar - (1.0 - lam) * dq)), 1e-300)
            lam = max(min(estimate, 0.5 * lam), 0.1 * lam)
        q = trial
        system.commit(q)
        g, H = hessian(q)
        if lam < 1e-4:
            break
    eig_all, modes = modes_of(H)
    index = int(np.sum(eig_all < 0.0))
    terms = system.energy_terms(q)
    eps = terms.get("bend", 0.0) + terms.get("twist", 0.0)
    d1_material, _ = system.material_frames(q)
    return DiscreteStability(eig_all[:n_eigs], float(np.max(np.abs(g))), it, eps, bool(eig_all[0] > 0.0),
                             q, converged, index, start_index, d1_material, modes)


def judge_branch(rs, cont, branch, vertices: int | None = None, every: int = 1, near: float = 0.0
                 ) -> list[dict]:
    """Both static judges side by side along a continued branch (``statics.continuation.Branch`` of
    ``cont``): at every ``every``-th point and the last, the continuum conjugate-point index and the
    discrete index. A row is {"lam", "continuum_index", "discrete_index", "converged", "near_special",
    "agree", "energy" (discrete ε), "continuum_energy", "eigenvalues"}; "near_special" marks points within ``near`` (in the parameter) of a fold or
    branch point, where the two discretizations place the critical point differently, and "agree" is
    False only for a converged point away from special points whose indices differ (the failure)."""
    specials = [s.point.lam for s in branch.specials]
    rows = []
    for i, pt in enumerate(branch.points):
        if i % every and i != len(branch.points) - 1:
            continue
        res = discrete_stability_of(rs, pt.X, cont.params(pt.lam), vertices=vertices)
        close = bool(min((abs(pt.lam - s) for s in specials), default=math.inf) < near)
        rows.append({"lam": float(pt.lam), "continuum_index": int(pt.info["index"]),
                     "discrete_index": res.index, "converged": bool(res.converged), "near_special": close,
                     "agree": bool(close or not res.converged or res.index == pt.info["index"]),
                     "energy": float(res.energy), "continuum_energy": float(pt.info["energy"]),
                     "eigenvalues": res.eigenvalues[:3].tolist()})
    return rows


def discrete_judge(vertices: int, every: int = 1, near: float = 3e-3) -> Judge:
    """The discrete Hessian as the statics' second judge (``dersim statics --discrete-index``): the index
    of ``discrete_stability_of`` with ``vertices`` vertices at every ``every``-th point, None where its
    Newton did not converge."""

    def index_of(rs, X: NDArray, p: NDArray) -> int | None:
        res = discrete_stability_of(rs, X, p, vertices=vertices)
        return res.index if res.converged else None

    return Judge(index_of, every, near)
