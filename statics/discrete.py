"""Discrete stability as a bridge: the DER equilibrium of the same scene and the lowest eigenvalues of its
Hessian with the rigid modes removed, to compare with the conjugate-point label of the continuum state.

The scene is copied with the rigid-mode pins of the closed rod (vertex 0, two components of vertex 1,
θ_0 — exactly the six rigid modes), the elastic effects only, and ``[initial] shape = "static"`` for the
named state, so the engine's own initial-state code starts it from ``statics.cache.equilibrium_state``.
Newton on the free DoFs with backtracking on |∇ε| (frames committed every iterate; it converges to
unstable equilibria as well) relaxes it to the discrete equilibrium, with the engine's own static solve
(``dersim.equilibrium``: line search and Levenberg–Marquardt shifts, minima only) as the fallback; the Hessian there, restricted to the free DoFs, is
positive definite exactly when the discrete equilibrium is stable.

This is the one statics module that imports the engine (``dersim.model``, ``dersim.system``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from numpy.typing import NDArray

from scenarios.spec import EffectsSpec, InitialSpec, Scene


@dataclass
class DiscreteStability:
    """Lowest eigenvalues (ascending) of the free-DoF Hessian at the discrete equilibrium, the gradient
    norm reached, the Newton iterations, the elastic energy ε (bend + twist), the label, and whether
    Newton converged (|∇ε| ≤ 1e-8 of its starting value; the label means nothing otherwise)."""

    eigenvalues: NDArray
    gradient_norm: float
    iterations: int
    energy: float
    stable: bool
    q: NDArray
    converged: bool = True


def discrete_stability(scene: Scene, state: str, vertices: int | None = None, **kw) -> DiscreteStability:
    """Discrete stability of the named cached static state of ``scene``."""
    from statics.cache import static_solution

    rs, X, p = static_solution(scene, state)
    return discrete_stability_of(rs, X, p, vertices, **kw)


def discrete_stability_of(rs, X: NDArray, p: NDArray, vertices: int | None = None, n_eigs: int = 6,
                          tol: float = 1e-10, max_iter: int = 60) -> DiscreteStability:
    """Discrete stability of the continuum state X (of ``rs``: a RodStatics) at parameters p."""
    from dersim.control import Control
    from dersim.equilibrium import STATIC_STEP, rigid_pins
    from dersim.initial import edge_tangents, orthonormalize
    from dersim.integrator import ImplicitStepper, NewtonOptions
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
    fixed = rigid_pins(model)
    free = np.setdiff1d(np.arange(model.n_dof), fixed)

    def evaluate(qq):
        ev = system.evaluate(qq, True)
        H = sp.csr_matrix((ev.hessian_data.copy(), system.indices, system.indptr),
                          shape=(model.n_dof, model.n_dof))
        return ev.gradient.copy(), H

    # plain Newton first (it converges to unstable equilibria too), frames committed every iterate
    q = q0.copy()
    g, H = evaluate(q)
    g0 = max(1.0, float(np.max(np.abs(g[free]))))
    tol = tol * g0  # relative to the starting gradient
    it = 0
    for it in range(1, max_iter + 1):
        if np.max(np.abs(g[free])) < tol:
            break
        dq = np.zeros_like(q)
        dq[free] = splu(H[free][:, free].tocsc()).solve(-g[free])
        # backtracking on |∇ε| (a merit function for saddles as well as minima)
        g_norm = float(np.linalg.norm(g[free]))
        step = 1.0
        while step > 1e-4:
            g_try = system.evaluate(q + step * dq, False).gradient
            if np.linalg.norm(g_try[free]) < (1.0 - 1e-4 * step) * g_norm:
                break
            step *= 0.5
        q = q + step * dq
        system.commit(q)
        g, H = evaluate(q)
    if not np.max(np.abs(g[free])) <= 1e-8 * g0:
        # the engine's own static solve (line search, Levenberg–Marquardt): finds minima only
        system.reinitialize(q0, d1)
        stepper = ImplicitStepper(system=system, mass=model.mass_diagonal, fixed=fixed,
                                  scheme="implicit_euler",
                                  options=NewtonOptions(tolerance=tol, max_iterations=200))
        q_newton = q
        try:
            result = stepper.step(q0, np.zeros_like(q0), STATIC_STEP, q0[fixed])
            q = result.q
            it += result.newton_iterations
        except Exception:  # StepFailure: no minimum near the continuum state; keep Newton's iterate
            q = q_newton
            system.reinitialize(q0, d1)
            system.commit(q)
        system.commit(q)
        g, H = evaluate(q)
    Hff = H[free][:, free].toarray()
    Hff = 0.5 * (Hff + Hff.T)
    eig = np.linalg.eigvalsh(Hff)[:n_eigs]
    terms = system.energy_terms(q)
    eps = terms.get("bend", 0.0) + terms.get("twist", 0.0)
    g_end = float(np.max(np.abs(g[free])))
    return DiscreteStability(eig, g_end, it, eps, bool(eig[0] > 0.0), q, bool(g_end <= 1e-8 * g0))
