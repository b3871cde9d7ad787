"""Discrete stability as a bridge: the DER equilibrium of the same scene and the lowest eigenvalues of its
Hessian with the rigid modes removed, to compare with the conjugate-point label of the continuum state.

The scene is copied with the rigid-mode pins of the closed rod (vertex 0, two components of vertex 1,
θ_0 — exactly the six rigid modes), the elastic effects only, and ``[initial] shape = "static"`` for the
named state, so the engine's own initial-state code starts it from ``statics.cache.equilibrium_state``.
Newton's method on the free DoFs (frames committed after every accepted iterate, backtracking on ε)
relaxes it to the discrete equilibrium; the Hessian there, restricted to the free DoFs, is
positive definite exactly when the discrete equilibrium is stable.

This is the one statics module that imports the engine (``dersim.model``, ``dersim.system``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.linalg import spsolve

from scenarios.spec import EffectsSpec, InitialSpec, Scene


@dataclass
class DiscreteStability:
    """Lowest eigenvalues (ascending) of the free-DoF Hessian at the discrete equilibrium, the gradient
    norm reached, the Newton iterations, the elastic energy ε (bend + twist) and the label."""

    eigenvalues: NDArray
    gradient_norm: float
    iterations: int
    energy: float
    stable: bool
    q: NDArray


def discrete_stability(scene: Scene, state: str, vertices: int | None = None, **kw) -> DiscreteStability:
    """Discrete stability of the named cached static state of ``scene``."""
    from statics.cache import static_solution

    rs, X, p = static_solution(scene, state)
    return discrete_stability_of(rs, X, p, vertices, **kw)


def discrete_stability_of(rs, X: NDArray, p: NDArray, vertices: int | None = None, n_eigs: int = 6,
                          tol: float = 1e-7, max_iter: int = 40) -> DiscreteStability:
    """Discrete stability of the continuum state X (of ``rs``: a RodStatics) at parameters p."""
    from dersim.control import Control
    from dersim.initial import edge_tangents, orthonormalize
    from dersim.model import build_model
    from dersim.system import RodSystem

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
    free = np.setdiff1d(np.arange(model.n_dof), model.fixed_dofs)
    q = q0.copy()
    def evaluate(qq, hess=True):
        ev = system.evaluate(qq, hess)
        H = sp.csr_matrix((ev.hessian_data.copy(), system.indices, system.indptr),
                          shape=(model.n_dof, model.n_dof)) if hess else None
        return ev.energy, ev.gradient.copy(), H

    e, g, H = evaluate(q)
    it = 0
    for it in range(1, max_iter + 1):
        gf = g[free]
        if np.max(np.abs(gf)) < tol:
            break
        Hff = H[free][:, free].tocsc()
        dq = np.zeros_like(q)
        dq[free] = spsolve(Hff, -gf)
        step = 1.0
        while step > 1e-6:
            e_new, g_new, _ = evaluate(q + step * dq, False)
            if e_new <= e + 1e-4 * step * float(gf @ dq[free]) or step < 1e-3:
                break
            step *= 0.5
        q = q + step * dq
        system.commit(q)
        e, g, H = evaluate(q)
    Hff = H[free][:, free].toarray()
    Hff = 0.5 * (Hff + Hff.T)
    eig = np.linalg.eigvalsh(Hff)[:n_eigs]
    terms = system.energy_terms(q)
    eps = terms.get("bend", 0.0) + terms.get("twist", 0.0)
    return DiscreteStability(eig, float(np.max(np.abs(g[free]))), it, eps, bool(eig[0] > 0.0), q)
