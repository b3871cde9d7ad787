"""Discrete stability as a bridge: the DER equilibrium of the same scene and the lowest eigenvalues of its
Hessian with the rigid modes removed, to compare with the conjugate-point label of the continuum state.

The scene is copied with the rigid-mode pins of the closed rod (vertex 0, two components of vertex 1,
θ_0 — exactly the six rigid modes), the elastic effects only, the continued parameters (O_c, every
crease angle γ, a constant κ20a on every actuated segment), and the continuum state sampled at the
edge midpoints (tangents and d1; ``sampled_start``: each edge laid along the continuum tangent with
its rest length, the directions turned by ~gap/l to close the ring, so no edge is stretched). Two
stages take it to the discrete equilibrium, stable or not, without a minimizer of ε over the whole rod:

1. **Sharp features relaxed locally.** Where the rest curvature changes over a width C below the mesh
   spacing (a crease, an actuation end) the sampled start is far from the discrete crease shape: forces
   ~10⁴–10⁵ and a few negative Hessian eigenvalues ~−10² localized there. ε is minimized over the DoFs
   of the vertices within a distance of each such feature with every other DoF held (``dersim.
   equilibrium.newton_on_energy``); the held rod keeps the global soft modes, so an unstable state
   stays unstable.
2. **Newton on ∇ε = 0**, with Deuflhard's error-oriented damping (the natural monotonicity test: a
   trial step λΔq is accepted when the simplified correction H⁻¹∇ε(q + λΔq), with the same
   factorization, is shorter than (1 − λ/4)|Δq|). The test is affine invariant, so it is blind to the
   stretch stiffness EA/GJ ~ 10⁶ that makes |∇ε| useless as a merit (a linearized rotation stretches
   the edges to second order), and it has no preference between minima and saddles of ε. Frames are
   committed after every accepted step. Three tries, each from the relaxed start afresh:
   a. **in the invariant subspace of the state's rotation symmetry** (``cyclic_symmetry``: the largest
      C_m that maps the mesh and the sampled state onto themselves, ``studies.discrete_symmetry``;
      vertex i + k·N/m moves by R^k δx_i, twists repeat, vertex 0 moves radially to remove the two
      rigid motions that commute with R). Where the discrete continuation projects every iterate onto
      the symmetric states (``symmetrize``), this Newton never leaves them. On a symmetric saddle near a double branch
      point the full Newton is ill-conditioned: the gradient's round-off (~10⁻⁶) along the soft
      symmetry-breaking pair (eigenvalues ~10⁻⁴–10⁻³) gives corrections ~10⁻², and the iteration left
      the saddle (n_c = 5, O_c = 1.294). In the subspace those modes are absent. The result is accepted
      when the full gradient is at its round-off floor (``ROUNDOFF_FLOOR``);
   b. over all free DoFs (states without a symmetry, or where a. failed);
   c. from the engine's minimizer of ε (line search, Levenberg–Marquardt shifts) when its minimum lies
      within ``MINIMIZER_DISTANCE`` of the start, confirmed by b. from there: it reaches a stable
      discrete state whose shape is farther from the sample than Newton's basin (coarse meshes: n_c = 3,
      200 vertices, h = 7.5 C, O_c = 3). Its index is 0 by construction, so against a continuum saddle
      it shows as a disagreement, never as agreement.

Converged when the Newton correction is below ``tol`` (max over the DoFs, in units of the facet length
and radians) after a full step; the gradient there sits at its round-off floor (~10⁻⁶ of forces whose
Hessian entries reach 10¹⁰). The Hessian restricted to the free DoFs is positive definite exactly when
the discrete equilibrium is stable; its number of negative eigenvalues is the discrete index, the
counterpart of the continuum conjugate-point index (``statics.stability``), counted by LAPACK's banded
eigenvalue solver after a reverse Cuthill–McKee ordering (bandwidth ~18; the lowest modes by
shift-invert Lanczos). Where no try converges, ``reason`` says so, with the mesh spacing in units of C
and whether the vertex count prevented the symmetric subspace.

It sits in ``studies`` (above both engines): it is the bridge's other direction, static → discrete.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from scipy.linalg import eigvals_banded
from scipy.sparse.csgraph import reverse_cuthill_mckee
from scipy.sparse.linalg import eigsh, splu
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
from studies.discrete_symmetry import rigid_fit, state_order
import studies.starts  # noqa: F401  (registers the continuum static starts with the engine)


MINIMIZER_DISTANCE = 2e-2
"""Largest RMS vertex move (relative to l) of the minimizer fallback from the relaxed start for its
minimum to be taken as the sampled state's discrete counterpart (the discovery's deduplication
distance)."""

ROUNDOFF_FLOOR = 100.0
"""A state converged in an invariant subspace is an equilibrium when max|∂ε/∂q| over the free DoFs is
below this many machine epsilons times the largest row sum of |H||q| (the force error of positions
rounded to machine precision; measured ratios at converged states 0.17–6.5)."""


@dataclass
class DiscreteStability:
    """Lowest eigenvalues (ascending) of the free-DoF Hessian at the discrete equilibrium, the largest
    |∂ε/∂q| over the free DoFs reached, the Newton iterations, the elastic energy ε (bend + twist), the
    label, the DoF vector, whether Newton converged (label and index mean nothing otherwise), the index
    (negative eigenvalues of the free-DoF Hessian, the six rigid modes pinned), and the same count at
    the start after the local relaxation of stage 1 (a diagnostic: near a critical point, where an
    eigenvalue is small, the two may differ); the material directors d1 (E, 3) from which the twist
    angles in q are measured, and the eigenvectors of ``eigenvalues`` on all DoFs (n_dof, n_eigs; zero
    on the pins); ``method``, the stage-2 path that converged ("C<m> subspace", "full", "minimizer
    start"; empty when none did), and ``reason``, why it did not converge (with the mesh spacing in
    units of C; empty when it did)."""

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
    method: str = ""
    reason: str = ""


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
    """DoFs (positions of the vertices, twist of the edges) within ``margin`` + ½ vertex spacings plus 4C
    of each sharp feature of the rest curvature: every crease centre and every actuation end. The
    window is a distance, not a count from the nearest vertex, so that features equal under a rotation
    of the mesh get windows equal under it (``cyclic_symmetry``)."""
    scene = model.scene
    features = [(c.centre, c.C + 0.5 * c.plateau) for c in scene.rest.creases]
    features += [(math.fmod(s, model.length), a.C) for a in scene.actuation for s in (a.begin, a.end)]
    h = float(np.min(model.rest_length))
    vertices = []
    for centre, width in features:
        d = np.abs((model.s - centre + 0.5 * model.length) % model.length - 0.5 * model.length)
        w = margin + int(math.ceil(4.0 * width / h))
        vertices.append(np.flatnonzero(d <= (w + 0.5) * h))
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


@dataclass
class CyclicSymmetry:
    """The rotation by which the sampled state maps onto itself shifted by ``shift`` vertices:
    x_{i+shift} − c = R (x_i − c), d1_{e+shift} = R d1_e, with the rest curvature, rest lengths and
    stiffnesses of the mesh invariant under the shift (``order`` = N/shift copies)."""

    shift: int
    order: int
    rotation: NDArray
    centre: NDArray

    def basis(self, model: Model, x: NDArray) -> sp.csc_matrix:
        """Columns (n_dof, ·) spanning the invariant displacements (vertex i + k·shift moves by R^k δx_i,
        edge twists repeat) with the two rigid motions that commute with R (translation along its axis,
        rotation about it) removed: vertex 0 moves only radially, off the axis."""
        w, v = np.linalg.eig(self.rotation)
        axis = np.real(v[:, int(np.argmin(np.abs(w - 1.0)))])
        y0 = x[0] - self.centre
        radial = y0 - (y0 @ axis) * axis
        powers = [np.linalg.matrix_power(self.rotation, k) for k in range(self.order)]
        rows, cols, vals = [], [], []
        col = 0
        for i in range(self.shift):
            directions = [radial / np.linalg.norm(radial)] if i == 0 else list(np.eye(3))
            for d in directions:
                for k, Rk in enumerate(powers):
                    rows += [4 * (i + k * self.shift) + a for a in range(3)]
                    cols += [col] * 3
                    vals += list(Rk @ d)
                col += 1
            rows += [4 * (i + k * self.shift) + 3 for k in range(self.order)]
            cols += [col] * self.order
            vals += [1.0] * self.order
            col += 1
        return sp.csc_matrix((vals, (rows, cols)), shape=(model.n_dof, col))


def cyclic_symmetry(model: Model, x: NDArray, d1: NDArray) -> CyclicSymmetry | None:
    """The largest rotation symmetry of the sampled state (x, d1) on this mesh
    (``studies.discrete_symmetry.state_order``: the mesh repeats under the relabelling, and the state's
    relabelled copy fits onto it rigidly), with its rotation R fitted about the centroid; None when the
    state or the mesh has none."""
    order = state_order(model, x, d1)
    if order == 1:
        return None
    shift = model.n_vertices // order
    rotation, _ = rigid_fit(np.roll(x, -shift, axis=0), x)
    return CyclicSymmetry(shift, order, rotation, x.mean(axis=0))


def _newton(system: RodSystem, model: Model, q: NDArray, B: sp.csc_matrix, tol: float, max_iter: int
            ) -> tuple[NDArray, bool, int]:
    """Newton on Bᵀ∇ε = 0 over the displacements q + B y (B: the free DoFs, or an invariant subspace)
    with Deuflhard's error-oriented damping (module docstring); (q, converged, iterations)."""
    BT = B.T.tocsr()

    def reduced(qq: NDArray) -> tuple[NDArray, sp.csc_matrix]:
        ev = system.evaluate(qq, True)
        H = sp.csr_matrix((ev.hessian_data.copy(), system.indices, system.indptr),
                          shape=(model.n_dof, model.n_dof))
        return BT @ ev.gradient, (BT @ H @ B).tocsc()

    g, H = reduced(q)
    converged, lam, it = False, 1.0, 0
    for it in range(1, max_iter + 1):
        lu = splu(H)
        dy = lu.solve(-g)
        dq = B @ dy
        norm = float(np.linalg.norm(dy))
        if np.max(np.abs(dq)) < tol * max(1.0, float(np.max(np.abs(q)))):
            converged = True
            break
        lam = min(1.0, 2.0 * lam)
        while True:
            trial = q + lam * dq
            bar = lu.solve(-(BT @ system.evaluate(trial, False).gradient))
            if np.linalg.norm(bar) <= (1.0 - 0.25 * lam) * norm or lam < 1e-4:
                break
            # Deuflhard's prediction of the damping from the observed nonlinearity, at least halved
            estimate = 0.5 * norm * lam * lam / max(float(np.linalg.norm(bar - (1.0 - lam) * dy)), 1e-300)
            lam = max(min(estimate, 0.5 * lam), 0.1 * lam)
        q = trial
        system.commit(q)
        g, H = reduced(q)
        if lam < 1e-4:
            break
    return q, converged, it


def _band(H: sp.spmatrix) -> NDArray:
    """The lower band storage (LAPACK's) of the symmetric part of H under a reverse Cuthill–McKee
    ordering (the same eigenvalues): a closed rod's Hessian couples each DoF to those of the next two
    vertices, so the ordering leaves a bandwidth of ~20 whatever the vertex count."""
    H = (0.5 * (H + H.T)).tocsr()
    perm = reverse_cuthill_mckee(H, symmetric_mode=True)
    P = H[perm][:, perm].tocoo()
    lower = P.row >= P.col
    ab = np.zeros((int(np.max(P.row[lower] - P.col[lower])) + 1, H.shape[0]))
    ab[P.row[lower] - P.col[lower], P.col[lower]] = P.data[lower]
    return ab


def negative_count(H: sp.spmatrix) -> int:
    """The number of negative eigenvalues of the symmetric sparse H (banded symmetric eigenvalues,
    O(n b²) instead of a dense eigensolve's O(n³): 7 s instead of 96 s at 4000 DoFs)."""
    return int(np.sum(eigvals_banded(_band(H), lower=True, select="v", select_range=(-np.inf, 0.0)) < 0.0))


def lowest_modes(H: sp.spmatrix, k: int) -> tuple[NDArray, NDArray]:
    """The k lowest eigenvalues (ascending) of the symmetric sparse H and their eigenvectors (n, k):
    the lowest from the banded solver, then shift-invert Lanczos just below it."""
    k = min(k, H.shape[0] - 1)
    low = float(eigvals_banded(_band(H), lower=True, select="i", select_range=(0, 0))[0])
    w, v = eigsh(0.5 * (H + H.T), k=k, sigma=low - 1e-3 * max(1.0, abs(low)), which="LM")
    order = np.argsort(w)
    return w[order], v[:, order]


def discrete_stability_of(rs, X: NDArray, p: NDArray, vertices: int | None = None, n_eigs: int = 6,
                          tol: float = 1e-10, max_iter: int = 60) -> DiscreteStability:
    """Discrete stability of the continuum state X (of ``rs``: a RodStatics) at parameters p."""

    model = build_model(discrete_scene(rs.scene, p, vertices))
    x, d1 = sampled_start(rs, X, model)
    q = np.zeros(model.n_dof)
    model.positions(q)[:] = x
    system = RodSystem(model, q, d1)
    rest_kappa = Control.from_initial(model, q).rest_kappa(0.0)
    system.set_rest_kappa(rest_kappa)
    pins = rigid_pins(model)
    free = np.setdiff1d(np.arange(model.n_dof), pins)
    symmetry = cyclic_symmetry(model, x, d1)

    local = feature_dofs(model)
    if local.size:
        held = np.setdiff1d(np.arange(model.n_dof), local)
        try:
            q = newton_on_energy(system, model, q, held, 1e-9, 100).q.copy()
        except StepFailure:
            pass  # the global Newton starts from the sampled state; ``converged`` tells how it ended
        system.commit(q)
    start_q = q.copy()
    model.thetas(start_q)[:] = 0.0
    start_d1 = system.material_frames(q)[0]

    def restart() -> tuple[RodSystem, NDArray]:
        # the relaxed start afresh: Newton's reference frames are transported along its path
        fresh = RodSystem(model, start_q, start_d1)
        fresh.set_rest_kappa(rest_kappa)
        return fresh, start_q.copy()

    def free_hessian(qq: NDArray) -> tuple[NDArray, sp.csr_matrix]:
        ev = system.evaluate(qq, True)
        H = sp.csr_matrix((ev.hessian_data.copy(), system.indices, system.indptr),
                          shape=(model.n_dof, model.n_dof))
        return ev.gradient[free].copy(), H[free][:, free], H

    def at_floor(qq: NDArray) -> bool:
        # the full gradient at its round-off floor: ~ machine epsilon times the largest |H||q| row sum
        g, _, H = free_hessian(qq)
        return float(np.max(np.abs(g))) <= ROUNDOFF_FLOOR * np.finfo(float).eps * float(np.max(abs(H) @ np.abs(qq)))

    start_index = negative_count(free_hessian(q)[1])
    all_free = sp.identity(model.n_dof, format="csc")[:, free]
    converged, method, it = False, "", 0
    if symmetry is not None:
        q, converged, it = _newton(system, model, q, symmetry.basis(model, model.positions(q.copy())), tol,
                                   max_iter)
        converged = converged and at_floor(q)
        method = f"C{symmetry.order} subspace"
    if not converged:
        system, q = restart()
        q, converged, it = _newton(system, model, q, all_free, tol, max_iter)
        method = "full"
    if not converged:
        system, q = restart()
        try:
            q = newton_on_energy(system, model, q, pins, 1e-9, 200).q.copy()
            system.commit(q)
            moved = np.sqrt(np.mean(np.sum((model.positions(q.copy()) - model.positions(start_q.copy())) ** 2,
                                           axis=1))) / model.length
            if moved < MINIMIZER_DISTANCE:
                q, converged, it = _newton(system, model, q, all_free, tol, max_iter)
                method = "minimizer start"
        except StepFailure:
            pass
    g, H, _ = free_hessian(q)
    index = negative_count(H)
    eigenvalues, V = lowest_modes(H, n_eigs)
    modes = np.zeros((model.n_dof, n_eigs))
    modes[free] = V
    terms = system.energy_terms(q)
    eps = terms.get("bend", 0.0) + terms.get("twist", 0.0)
    d1_material, _ = system.material_frames(q)
    h_over_c = float(np.min(model.rest_length)) / min((c.C for c in rs.scene.rest.creases), default=math.inf)
    n_c = len(rs.scene.rest.creases)
    reason = "" if converged else (
        f"Newton did not converge from the sampled state (max |∂ε/∂q| = {float(np.max(np.abs(g))):.3g}); "
        f"the mesh spacing is {h_over_c:.3g} C" + (" (coarser than 2.5 C: the crease is under-resolved, ask for "
                                                   "more vertices)" if h_over_c > 2.5 else "")
        + (f"; {model.n_vertices} vertices are not a multiple of the {n_c} creases, so the state's rotation "
           f"symmetry C{n_c} could not be used" if n_c > 1 and model.n_vertices % n_c else ""))
    return DiscreteStability(eigenvalues, float(np.max(np.abs(g))), it, eps, index == 0, q, converged, index,
                             start_index, d1_material, modes, method if converged else "", reason)


def judge_branch(rs, cont, branch, vertices: int | None = None, every: int = 1, near: float = 0.0
                 ) -> list[dict]:
    """Both static judges side by side along a continued branch (``statics.continuation.Branch`` of
    ``cont``): at every ``every``-th point and the last, the continuum conjugate-point index and the
    discrete index. A row is {"lam", "continuum_index", "discrete_index", "converged", "near_special",
    "agree", "energy" (discrete ε), "continuum_energy", "eigenvalues"}; "near_special" marks points
    within ``near`` (in the parameter) of a fold or branch point, where the two discretizations place the
    critical point differently, and "agree" is False for a point away from special points whose indices
    differ or whose discrete Newton did not converge (both are failures of the bridge)."""
    specials = [s.point.lam for s in branch.specials]
    rows = []
    for i, pt in enumerate(branch.points):
        if i % every and i != len(branch.points) - 1:
            continue
        res = discrete_stability_of(rs, pt.X, cont.params(pt.lam), vertices=vertices)
        close = bool(min((abs(pt.lam - s) for s in specials), default=math.inf) < near)
        rows.append({"lam": float(pt.lam), "continuum_index": int(pt.info["index"]),
                     "discrete_index": res.index, "converged": bool(res.converged), "near_special": close,
                     "agree": bool(close or (res.converged and res.index == pt.info["index"])),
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
