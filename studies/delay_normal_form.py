"""The delayed loss of stability at a fold with inertia and damping: the normal form the delay law of
``dersim check`` is compared with, and its coefficients measured on a discrete branch.

Near a fold at κ20a = κ_f the critical mode's amplitude x (unit modal mass) obeys, with the Rayleigh
damping C = α M of the dynamics (``effects.damping_mass`` α, 1/time) and a ramp κ20a = κ_f + σ r t,

    x'' + α x' = a (κ_f − κ20a) σ − b x²,    λ(κ20a)² = 4 a b |κ_f − κ20a|  on the branch,

where λ is the generalized eigenvalue (ω², H v = λ M v) of the mode that vanishes at the fold and σ the
sign of the ramp. Scaling t = t₀ T, x = x₀ X with t₀ = (α² / (a b r))^{1/3} leaves one parameter,

    ε X'' + X' = −T − X²,   ε = 1 / (α t₀) = (a b r)^{1/3} / α^{5/3},

started on its slow manifold X = √(−T) at T → −∞; it blows up at T = T*(ε). The onset lags the fold by

    |κ_onset − κ_f| = r t₀ T*(ε) = (α² / (a b))^{1/3} r^{2/3} T*(ε(r)).

T*(0) = −a₁ = 2.338107… (the first zero of Airy's Ai: the overdamped normal form, lag ∝ r^{2/3}); as ε → ∞
(inertia dominates), T* ∝ ε^{2/5} and the lag ∝ r^{4/5}. The local exponent d log lag / d log r is
p(ε) = 2/3 + (1/3) d log T* / d log ε, which moves from 2/3 to 4/5 as ε grows: the delay law's exponent is
2/3 only when the passage is overdamped, ε ≪ 1.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.sparse.linalg import eigsh

AIRY_ESCAPE = 2.338107410459767  # −a₁, the first zero of Ai: T*(0)
OVERDAMPED_EXPONENT = 2.0 / 3.0
INERTIAL_EXPONENT = 4.0 / 5.0

_BLOW_UP = 1e10  # |X| taken as the escape: the time left from there is ≤ 2|X|/|X'| ~ 1e-5 of T*


def escape_time(epsilon: float) -> float:
    """T*(ε): where ε X'' + X' = −T − X² (started on X = √(−T), X' = −1/(2√(−T)) well before the fold,
    where the fast transient has decayed) escapes to X = −∞. Dimensionless; ε ≥ 0."""
    if not epsilon >= 0.0:
        raise ValueError(f"epsilon = {epsilon!r}: must be ≥ 0")
    t0 = -12.0 - 30.0 * epsilon ** 0.4  # far enough back for the leading-order manifold in both limits
    x0, v0 = math.sqrt(-t0), -0.5 / math.sqrt(-t0)

    def escaped(_t, y):
        return y[0] + _BLOW_UP

    escaped.terminal = True
    if epsilon == 0.0:
        sol = solve_ivp(lambda t, y: [-t - y[0] ** 2], (t0, 50.0), [x0], events=escaped, method="LSODA",
                        rtol=1e-12, atol=1e-12)
    else:
        sol = solve_ivp(lambda t, y: [y[1], (-t - y[0] ** 2 - y[1]) / epsilon], (t0, t0 + 1e4), [x0, v0],
                        events=escaped, method="DOP853" if epsilon > 1.0 else "LSODA", rtol=1e-12, atol=1e-12)
    return float(sol.t_events[0][0])


def local_exponent(epsilon: float, step: float = 0.05) -> float:
    """p(ε) = 2/3 + (1/3) d log T*/d log ε (central difference over log ε ± ``step``; ε > 0)."""
    up, down = escape_time(epsilon * math.exp(step)), escape_time(epsilon * math.exp(-step))
    return OVERDAMPED_EXPONENT + math.log(up / down) / (6.0 * step)


def inertia_parameter(ab: float, alpha: float, rate: float) -> float:
    """ε = (a b r)^{1/3} / α^{5/3}: the inertia of the passage against its damping (module docstring);
    ``ab`` in 1/time⁴ per unit of κ20a, ``alpha`` and ``rate`` (|dκ20a/dt|) in 1/time."""
    return (ab * rate) ** (1.0 / 3.0) / alpha ** (5.0 / 3.0)


def predicted_lag(ab: float, alpha: float, rate: float) -> float:
    """|κ_onset − κ_f| of the normal form: (α²/(a b))^{1/3} r^{2/3} T*(ε(r))."""
    return (alpha ** 2 / ab) ** (1.0 / 3.0) * rate ** (2.0 / 3.0) * escape_time(inertia_parameter(ab, alpha, rate))


def fold_coefficient(kappas: NDArray, eigenvalues: NDArray, kappa_fold: float) -> dict:
    """a·b from λ² = 4 a b |κ_f − κ| on a branch approaching its fold: the least-squares slope of λ²
    against |κ_f − κ| through the origin over the given points (generalized eigenvalues of the mode that
    vanishes at the fold, 1/time²), with the spread of the pointwise values λ²/(4|κ_f − κ|) that says
    how far the points are from the quadratic normal form's range (a spread near 0: inside it)."""
    d = np.abs(kappa_fold - np.asarray(kappas, dtype=np.float64))
    lam2 = np.asarray(eigenvalues, dtype=np.float64) ** 2
    if d.size < 2 or np.any(d <= 0.0):
        raise ValueError("fold_coefficient needs two or more points before the fold")
    pointwise = lam2 / (4.0 * d)
    return {"ab": float(np.sum(lam2 * d) / (4.0 * np.sum(d * d))), "pointwise": pointwise.tolist(),
            "distance_to_fold": d.tolist(), "spread": float((pointwise.max() - pointwise.min()) / pointwise.mean())}


def mass_weighted_eigenvalues(hessian: sp.spmatrix, mass: NDArray, count: int = 3) -> NDArray:
    """The ``count`` generalized eigenvalues λ (H v = λ M v) nearest 0 of a free-DoF Hessian with the
    diagonal mass ``mass`` (1/time² in the scene's units), ascending."""
    scale = sp.diags(1.0 / np.sqrt(np.asarray(mass, dtype=np.float64)))
    weighted = (scale @ (0.5 * (hessian + hessian.T)) @ scale).tocsc()
    return np.sort(eigsh(weighted, k=count, sigma=0.0, which="LM", return_eigenvectors=False))


__all__ = ["AIRY_ESCAPE", "INERTIAL_EXPONENT", "OVERDAMPED_EXPONENT", "escape_time", "fold_coefficient",
           "inertia_parameter", "local_exponent", "mass_weighted_eigenvalues", "predicted_lag"]
