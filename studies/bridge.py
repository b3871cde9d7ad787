"""The dynamics → statics bridge: a discrete rod state as a converged continuum equilibrium.

From a discrete closed-rod state (vertex positions, material directors d1, d2 per edge, at arclengths
s), :func:`continuum_from_discrete` builds the start for the collocation problem of the same scene
(``statics.route.RodStatics``) and converges it with Newton:

* **rigid alignment**: the state is moved so that at s = 0 (the clamp, the middle of a facet) it sits
  at the origin with d1 = z, d2 = −y, d3 = x, the clamp conditions (S7);
* **frame**: each edge's frame (d1, d2, d3) as the unit quaternion q with R(q) = [d3, −d2, d1], kept
  sign-continuous along s; a closed strip that is continuously deformable into the circle ends at
  q(l) = −q(0) (its frame turns once, an odd number of times 2π), which (S7) prescribes;
* **moments** from the discrete strains: M1 = a(κ1 − κ̄1)/ℓ, M2 = b(κ2 − κ̄2)/ℓ, M3 = τ/ℓ per vertex,
  with κ_i = κb·d_i the integrated discrete curvatures, κ̄ the discrete rest curvature (creases and
  actuation, exactly as the engine uses it), τ the angle from d1 parallel-transported onto the next
  edge to that edge's d1, and ℓ the Voronoi length;
* **forces**: without distributed loads the lab-frame force n is one constant vector and the lab
  moment satisfies m(s) = m(0) − r(s) × n; (m(0), n) are fitted to the discrete moments by least
  squares and N_i = n·d_i;
* μ = 0 (Healey–Mehta's multiplier vanishes on every solution).

The report gives the Newton iterations, the RMS and largest distances between the discrete vertices and
the continuum centreline at the same arclengths (relative to l, after the clamp alignment, so without
any further fitting), and both energies ε (the paper's normalized energy, docs/design.md §3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.sparse.linalg import splu
from scipy.spatial.transform import Rotation

from statics.route import RodStatics


class BridgeError(ValueError):
    """The discrete state cannot be posed as, or does not converge to, a continuum equilibrium."""


@dataclass(frozen=True)
class DiscreteState:
    """A discrete closed-rod state: vertex arclengths s (n,), positions x (n, 3), edge directors d1, d2
    (n, 3) (edge i joins vertex i to i+1 mod n), the discrete rest curvature κ̄ (n, 2) per vertex
    (integrated, radians, the engine's 2 tan(ψ/2) measure), the Voronoi lengths (n,), the stiffnesses
    (a, b), and the actuation κ20a of each segment (radians)."""

    s: NDArray[np.float64]
    x: NDArray[np.float64]
    d1: NDArray[np.float64]
    d2: NDArray[np.float64]
    rest_kappa: NDArray[np.float64]
    voronoi: NDArray[np.float64]
    kappa20a: NDArray[np.float64]
    length: float


@dataclass
class BridgeResult:
    """X the converged collocation unknowns at parameters p; X0 the start built from the discrete state;
    Newton's iterations and whether it converged; the distances (RMS and max over the vertices,
    relative to l) of the start and of the solution from the discrete centreline; both energies."""

    X: NDArray[np.float64]
    X0: NDArray[np.float64]
    p: NDArray[np.float64]
    converged: bool
    iterations: int
    start_distance: float
    distance_rms: float
    distance_max: float
    energy_discrete: float
    energy_continuum: float

    def report(self) -> dict:
        return {"converged": self.converged, "newton_iterations": self.iterations,
                "start_distance_rms": self.start_distance, "distance_rms": self.distance_rms,
                "distance_max": self.distance_max, "energy_discrete": self.energy_discrete,
                "energy_continuum": self.energy_continuum,
                "energy_relative_difference": abs(self.energy_continuum - self.energy_discrete)
                / max(abs(self.energy_continuum), 1e-300)}


def discrete_state(model, q: NDArray[np.float64], d1: NDArray[np.float64], d2: NDArray[np.float64],
                   kappa20a: NDArray[np.float64]) -> DiscreteState:
    """The bridge's view of an engine state: ``model`` a ``dersim.model.Model`` of a closed rod, q its
    DoF vector, d1, d2 (E, 3) its material directors, κ20a per actuated segment."""
    if not model.closed:
        raise BridgeError("rod.closed = false: the continuum statics treats closed annuli only")
    kappa20a = np.asarray(kappa20a, dtype=float).reshape(-1)
    rest = np.zeros((model.n_vertices, 2))
    voronoi = np.zeros(model.n_vertices)
    centres = model.stencil_vertices[:, 1]
    rest[centres] = model.rest.discrete(kappa20a)
    voronoi[centres] = model.voronoi_length
    return DiscreteState(s=np.asarray(model.s, dtype=float), x=np.array(model.positions(q), dtype=float),
                         d1=np.asarray(d1, dtype=float), d2=np.asarray(d2, dtype=float), rest_kappa=rest,
                         voronoi=voronoi, kappa20a=kappa20a, length=float(model.length))


def statics_parameters(rs: RodStatics, kappa20a: NDArray[np.float64]) -> NDArray[np.float64]:
    """The statics' p = (O_c, γ, κ20a) of the scene with the state's actuation: the statics takes one κ20a
    for every actuated segment, so a state whose segments differ cannot be posed."""
    p = rs.rod.scene_params()
    k = np.asarray(kappa20a, dtype=float).reshape(-1)
    if k.size:
        if np.ptp(k) > 1e-12 * max(1.0, float(np.max(np.abs(k)))):
            raise BridgeError(f"kappa20a = {k.tolist()}: the statics continues one κ20a for every actuated "
                              "segment; this state's segments differ")
        p[2] = float(k[0])
    return p


CLAMP = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
"""The clamp frame (S7) as rows d1, d2, d3: d1 = z, d2 = −y, d3 = x at s = 0."""


def _vertex_strains(st: DiscreteState) -> tuple[NDArray, NDArray]:
    """Integrated (κ1, κ2, τ) per vertex (n, 3) (radians) and the vertex frames (n, 3, 3) as rows
    d1, d2, d3 (mean of the two edges', orthonormalized)."""
    ev = np.roll(st.x, -1, axis=0) - st.x
    t = ev / np.linalg.norm(ev, axis=1, keepdims=True)
    te, tf = np.roll(t, 1, axis=0), t  # vertex i sits between edge i−1 (e) and edge i (f)
    d1e, d1f = np.roll(st.d1, 1, axis=0), st.d1
    d2e, d2f = np.roll(st.d2, 1, axis=0), st.d2
    kb = 2.0 * np.cross(te, tf) / (1.0 + np.sum(te * tf, axis=1))[:, None]
    k1 = 0.5 * np.sum(kb * (d1e + d1f), axis=1)
    k2 = 0.5 * np.sum(kb * (d2e + d2f), axis=1)
    # twist: d1 of edge e parallel-transported onto edge f, then the signed angle to d1 of edge f about tf
    d1t = _transport(d1e, te, tf)
    tw = np.arctan2(np.sum(np.cross(d1t, d1f) * tf, axis=1), np.sum(d1t * d1f, axis=1))
    F = np.stack([d1e + d1f, d2e + d2f, te + tf], axis=1)
    return np.stack([k1, k2, tw], axis=1), _orthonormal_rows(F)


def _clamp_aligned(st: DiscreteState) -> tuple[NDArray, NDArray, NDArray]:
    """(strains (n, 3), positions (n, 3), vertex frames (n, 3, 3)) with the rigid motion that puts
    vertex 0 at the origin and its frame on the clamp's."""
    strains, frames = _vertex_strains(st)
    R = CLAMP.T @ frames[0]
    return strains, (st.x - st.x[0]) @ R.T, frames @ R.T


def _transport(v: NDArray, a: NDArray, b: NDArray) -> NDArray:
    """Parallel transport of v (⊥ a) from unit tangent a to unit tangent b (the rotation about a × b)."""
    axis = np.cross(a, b)
    c = np.sum(a * b, axis=1)
    out = v.copy()
    k = 1.0 / (1.0 + c)
    ok = c > -1.0 + 1e-12
    # Rodrigues for the rotation taking a to b: v c + (axis × v) + axis (axis·v)/(1 + c)
    out[ok] = (v[ok] * c[ok, None] + np.cross(axis[ok], v[ok])
               + axis[ok] * (np.sum(axis[ok] * v[ok], axis=1) * k[ok])[:, None])
    return out


def _orthonormal_rows(F: NDArray) -> NDArray:
    """Rows (d1, d2, d3) made orthonormal and right-handed, d3 kept as the tangent direction."""
    d3 = F[:, 2] / np.linalg.norm(F[:, 2], axis=1, keepdims=True)
    d1 = F[:, 0] - np.sum(F[:, 0] * d3, axis=1)[:, None] * d3
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    return np.stack([d1, np.cross(d3, d1), d3], axis=1)


def _quaternions(frames: NDArray) -> NDArray:
    """Scalar-first unit quaternions q with R(q) = [d3, −d2, d1] (columns) for frames (P, 3, 3) given as
    rows (d1, d2, d3), sign-continuous along the list."""
    R = np.stack([frames[:, 2], -frames[:, 1], frames[:, 0]], axis=2)
    xyzw = Rotation.from_matrix(R).as_quat()
    q = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    for i in range(1, q.shape[0]):
        if np.dot(q[i], q[i - 1]) < 0.0:
            q[i] = -q[i]
    return q


def continuum_start(rs: RodStatics, st: DiscreteState, p: NDArray[np.float64]) -> NDArray[np.float64]:
    """The collocation unknowns X (of ``rs.col``) built from the discrete state, before Newton."""
    rod, l = rs.rod, st.length
    if abs(l - rod.l) > 1e-9 * l:
        raise BridgeError(f"rod.length = {l} of the state differs from the scene's {rod.l}")
    handed = np.einsum("ij,ij->i", np.cross(st.d1, st.d2), np.roll(st.x, -1, axis=0) - st.x)
    if np.any(handed <= 0.0):
        raise BridgeError(f"the directors of {int(np.sum(handed <= 0.0))} edges are not right-handed "
                          "(d1 × d2 must point along the edge)")
    if st.s[0] != 0.0:
        raise BridgeError("the discrete mesh must have a vertex at s = 0 (the clamp)")
    strains, x, frames = _clamp_aligned(st)
    # moments per vertex from the discrete strains
    ell = st.voronoi
    M = np.empty((st.s.size, 3))
    M[:, 0] = rod.a * (strains[:, 0] - st.rest_kappa[:, 0]) / ell
    M[:, 1] = rod.b * (strains[:, 1] - st.rest_kappa[:, 1]) / ell
    M[:, 2] = strains[:, 2] / ell
    m_lab = np.einsum("pi,pij->pj", M, frames)
    # m(s) = m0 − r(s) × n: least squares for (m0, n), weighted by the Voronoi lengths
    A = np.zeros((st.s.size, 3, 6))
    A[:, :, :3] = np.eye(3)
    A[:, :, 3:] = -_hat(x)
    w = np.sqrt(ell)[:, None, None]
    sol = np.linalg.lstsq((w * A).reshape(-1, 6), (w[:, :, 0] * m_lab).reshape(-1), rcond=None)[0]
    n_lab = sol[3:]
    q = _quaternions(frames)
    q = q * np.sign(q[0, 0])
    if np.dot(q[-1], q[0]) > 0.0:
        raise BridgeError("the state's frame closes with q(l) = +q(0): it is not a closed strip of the "
                          "scene's topology (an even number of frame turns)")
    # periodic extension to [0, l]: the vertex at s = 0 reappears at s = l with q → −q
    s_ext = np.append(st.s, l)
    x_ext = np.vstack([x, x[:1]])
    q_ext = np.vstack([q, -q[:1]])
    M_ext = np.vstack([M, M[:1]])
    N_ext = np.einsum("pij,j->pi", np.vstack([frames, frames[:1]]), n_lab)
    spline_x = CubicSpline(s_ext, x_ext, bc_type="periodic")
    spline_M = CubicSpline(s_ext, M_ext, bc_type="periodic")
    spline_N = CubicSpline(s_ext, N_ext, bc_type="periodic")
    spline_q = CubicSpline(s_ext, q_ext)

    def fun(s: NDArray) -> NDArray:
        Y = np.zeros((s.size, rod.n))
        Y[:, 0:3] = spline_N(s)
        Y[:, 3:6] = spline_M(s)
        qq = spline_q(s)
        Y[:, 6:10] = qq / np.linalg.norm(qq, axis=1, keepdims=True)
        Y[:, 10:13] = spline_x(s)
        return Y

    return rs.col.from_function(fun, np.zeros(rod.n_z))


def _hat(v: NDArray) -> NDArray:
    out = np.zeros(v.shape + (3,))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def discrete_energy(st: DiscreteState, a: float, b: float) -> float:
    """ε = ½ Σ [a(κ1 − κ̄1)² + b(κ2 − κ̄2)² + τ²]/ℓ of the discrete state (bend + twist)."""
    strains, _ = _vertex_strains(st)
    d = strains[:, :2] - st.rest_kappa
    return float(0.5 * np.sum((a * d[:, 0] ** 2 + b * d[:, 1] ** 2 + strains[:, 2] ** 2) / st.voronoi))


def continuum_from_discrete(rs: RodStatics, st: DiscreteState, tol: float = 1e-10,
                            max_iter: int = 40) -> BridgeResult:
    """Converge the continuum equilibrium nearest the discrete state (Newton with backtracking on the
    residual norm from the start of :func:`continuum_start`)."""
    p = statics_parameters(rs, st.kappa20a)
    X0 = continuum_start(rs, st, p)
    X, ok, it = damped_newton(rs, X0, p, tol, max_iter)
    x_c = rs.state_arrays(X, st.s)[1]
    x_0 = rs.state_arrays(X0, st.s)[1]
    _, x_d, _ = _clamp_aligned(st)
    d = np.linalg.norm(x_c - x_d, axis=1) / st.length
    d0 = np.linalg.norm(x_0 - x_d, axis=1) / st.length
    return BridgeResult(X=X, X0=X0, p=p, converged=ok, iterations=it,
                        start_distance=float(np.sqrt(np.mean(d0 ** 2))),
                        distance_rms=float(np.sqrt(np.mean(d ** 2))), distance_max=float(d.max()),
                        energy_discrete=discrete_energy(st, rs.rod.a, rs.rod.b),
                        energy_continuum=rs.energy(X))


def damped_newton(rs: RodStatics, X: NDArray, p: NDArray, tol: float = 1e-10, max_iter: int = 40
                  ) -> tuple[NDArray, bool, int]:
    """Newton on the collocation residual G(X; p) = 0 with backtracking on ‖G‖ (a start built from a
    discrete state is close but not inside Newton's quadratic basin everywhere). Converged when the
    step is below tol (relative) and max |G| < 1e-8."""
    col = rs.col
    X = X.copy()
    r = col.residual(X, p)
    norm = float(np.linalg.norm(r))
    for it in range(1, max_iter + 1):
        dX = splu(col.jacobian(X, p)).solve(-r)
        step = 1.0
        while True:
            X_try = X + step * dX
            r_try = col.residual(X_try, p)
            n_try = float(np.linalg.norm(r_try))
            if np.isfinite(n_try) and (n_try < (1.0 - 1e-4 * step) * norm or step < 1e-3
                                       or np.max(np.abs(r_try)) < 1e-9):
                break
            step *= 0.5
        X, r, norm = X_try, r_try, n_try
        if not np.all(np.isfinite(X)):
            return X, False, it
        if step == 1.0 and np.max(np.abs(dX)) < tol * (1.0 + np.max(np.abs(X))) and np.max(np.abs(r)) < 1e-8:
            return X, True, it
    return X, bool(np.max(np.abs(r)) < 1e-8), max_iter


__all__ = ["BridgeError", "BridgeResult", "DiscreteState", "continuum_from_discrete",
           "continuum_start", "discrete_state", "statics_parameters"]
