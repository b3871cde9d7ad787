"""Discrete stability as a bridge: the DER equilibrium of the same scene and the lowest eigenvalues of its
Hessian with the rigid modes removed, to compare with the conjugate-point label of the continuum state.

The scene is copied with the rigid-mode pins of the closed rod (vertex 0, two components of vertex 1,
θ_0 — exactly the six rigid modes), the elastic effects only, and ``[initial] shape = "static"`` for the
named state, so the engine's own initial-state code starts it from ``statics.cache.equilibrium_state``.
Newton on ∇ε = 0 over the free DoFs relaxes it to the discrete equilibrium, stable or not: the merit is
½|∇ε|², whose minima include saddles of ε, with backtracking on the Newton step and Levenberg–Marquardt
steps on the merit where Newton does not lower it (frames committed every iterate); no minimizer of ε is
used, so an unstable state is not carried off to a stable one. The Hessian there, restricted to the
free DoFs, is positive definite exactly when the discrete equilibrium is stable, and its number of
negative eigenvalues is the discrete index.

It sits in ``studies`` (above both engines): it is the bridge's other direction, static → discrete.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from numpy.typing import NDArray

from dersim.control import Control
from dersim.equilibrium import rigid_pins
from dersim.initial import edge_tangents, orthonormalize
from dersim.model import build_model
from dersim.system import RodSystem
from scenarios.spec import EffectsSpec, InitialSpec, Scene
from statics.cache import static_solution
import studies.starts  # noqa: F401  (registers the continuum static starts with the engine)


@dataclass
class DiscreteStability:
    """Lowest eigenvalues (ascending) of the free-DoF Hessian at the discrete equilibrium, the gradient
    norm reached, the Newton iterations, the elastic energy ε (bend + twist), the label, whether
    Newton converged (|∇ε| ≤ 1e-8 of its starting value; label and index mean nothing otherwise), and
    the index: the number of negative eigenvalues of the free-DoF Hessian (the six rigid modes pinned),
    the discrete counterpart of the continuum conjugate-point index."""

    eigenvalues: NDArray
    gradient_norm: float
    iterations: int
    energy: float
    stable: bool
    q: NDArray
    converged: bool = True
    index: int = 0


def discrete_stability(scene: Scene, state: str, vertices: int | None = None, **kw) -> DiscreteStability:
    """Discrete stability of the named cached static state of ``scene``."""

    rs, X, p = static_solution(scene, state)
    return discrete_stability_of(rs, X, p, vertices, **kw)


def discrete_stability_of(rs, X: NDArray, p: NDArray, vertices: int | None = None, n_eigs: int = 6,
                          tol: float = 1e-10, max_iter: int = 60) -> DiscreteStability:
    """Discrete stability of the continuum state X (of ``rs``: a RodStatics) at parameters p."""

    scene = rs.scene
    rest = replace(scene.rest, overcurvature=float(p[0]),
                   creases=tuple(replace(c, angle=float(p[1])) for c in scene.rest.creases))
    if abs(p[2] - rs.rod.rest.kappa20a) > 0:
        raise ValueError("discrete_stability_of: κ20a continuation states are not supported")
    rod = scene.rod if vertices is None else replace(scene.rod, vertices=vertices)
    sc = replace(scene, rod=rod, rest=rest, boundary=replace(scene.boundary, pin_rigid_modes=True),
                 effects=EffectsSpec(enabled=("stretch", "bend", "twist")),
                 initial=InitialSpec(shape="circle"))
    model = build_model(sc)
    s_mid = model.s[model.edge_vertices[:, 0]] + 0.5 * model.rest_length
    _, x, _, _ = rs.state_arrays(X, model.s)
    _, _, d1, _ = rs.state_arrays(X, s_mid)
    q0 = np.zeros(model.n_dof)
    model.positions(q0)[:] = x
    d1 = orthonormalize(d1, edge_tangents(model, x))
    system = RodSystem(model, q0, d1)
    system.set_rest_kappa(Control.from_initial(model, q0).rest_kappa(0.0))
    fixed = rigid_pins(model)
    free = np.setdiff1d(np.arange(model.n_dof), fixed)

    def evaluate(qq):
        ev = system.evaluate(qq, True)
        H = sp.csr_matrix((ev.hessian_data.copy(), system.indices, system.indptr),
                          shape=(model.n_dof, model.n_dof))
        return ev.gradient.copy(), H

    # Newton on ∇ε = 0 with the merit φ = ½|∇ε|² (saddles are its minima as much as minima of ε are):
    # the full Newton step when it lowers φ by backtracking, else a Levenberg–Marquardt step on φ,
    # (HᵀH + μI) dq = −Hᵀg, with μ adapted; frames committed every accepted iterate
    q = q0.copy()
    g, H = evaluate(q)
    g0 = max(1.0, float(np.max(np.abs(g[free]))))
    tol = tol * g0  # relative to the starting gradient
    mu = 1e-6
    it = 0
    for it in range(1, max_iter + 1):
        gf = g[free]
        if np.max(np.abs(gf)) < tol:
            break
        Hf = H[free][:, free].tocsc()
        g_norm = float(np.linalg.norm(gf))

        def merit(dqf: NDArray) -> float:
            dq = np.zeros_like(q)
            dq[free] = dqf
            return float(np.linalg.norm(system.evaluate(q + dq, False).gradient[free]))

        accepted = None
        try:
            dn = splu(Hf).solve(-gf)
            step = 1.0
            while step > 1e-3:
                if merit(step * dn) < (1.0 - 1e-4 * step) * g_norm:
                    accepted = step * dn
                    break
                step *= 0.5
        except RuntimeError:  # exactly singular H
            pass
        if accepted is None:
            HtH = (Hf.T @ Hf).tocsc()
            Htg = Hf.T @ gf
            scale = float(np.max(np.abs(HtH.diagonal())))
            for _ in range(30):
                dl = splu((HtH + mu * scale * sp.identity(free.size, format="csc")).tocsc()).solve(-Htg)
                if merit(dl) < g_norm:
                    accepted = dl
                    mu = max(mu / 10.0, 1e-12)
                    break
                mu *= 10.0
        if accepted is None:
            break
        q = q.copy()
        q[free] += accepted
        system.commit(q)
        g, H = evaluate(q)
    Hff = H[free][:, free].toarray()
    Hff = 0.5 * (Hff + Hff.T)
    eig_all = np.linalg.eigvalsh(Hff)
    terms = system.energy_terms(q)
    eps = terms.get("bend", 0.0) + terms.get("twist", 0.0)
    g_end = float(np.max(np.abs(g[free])))
    return DiscreteStability(eig_all[:n_eigs], g_end, it, eps, bool(eig_all[0] > 0.0), q,
                             bool(g_end <= 1e-8 * g0), int(np.sum(eig_all < 0.0)))
