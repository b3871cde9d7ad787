"""The conjugate-point test of SI section 4 (eqs. S9–S11; Bretl & Borum 2014, Borum & Bretl 2020).

For an equilibrium (M, N, κ) solve D′ = FD, P′ = QD + HP with D(0) = I, P(0) = 0 on s ∈ [0, l]; the
equilibrium of the clamped–clamped rod is stable when det P ≠ 0 on (0, l]. In the body basis
(d3, d1, d2) of the test, m = (M3, M1, M2), n = (N3, N1, N2), u = (τ, κ1, κ2), c = (1, a, b):

    F = [[−[u]× + [m]× C⁻¹, −[e1]×], [[n]× C⁻¹, −[u]×]],   Q = [[C⁻¹, 0], [0, 0]],
    H = [[−[u]×, 0], [−[e1]×, −[u]×]],

which written out entry by entry is exactly the paper's (S10, S11) (κ1 = M1/a + κ10, κ2 = M2/b + κ20).

Numerics. The linear system Z′ = 𝒜(s) Z, Z = [D; P] (12×6) is integrated with the same m-stage Gauss
method on the same mesh as the collocation (𝒜 at the collocation points), so the crease is resolved as
well as the equilibrium itself; the per-interval transfer matrices are formed in one batch. After every
interval Z is re-orthonormalized (Z = QR, Z ← Q) and sign det R, log|det R| are accumulated, so det P
keeps full relative accuracy even where it is tiny. Near s = 0, det P vanishes like a power of s (the
rows of P start at orders s, s, s, s², s², s³ in the planar case); the test therefore reads the sign of
det P from the first mesh point on, where it is already well determined, and reports the scaled
profile log|det P| for plotting. The number of sign changes on (s_1, l] is the number of conjugate
points (the Morse index of the second variation); 0 means stable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from statics.collocation import Collocation


def _hat(v: NDArray) -> NDArray:
    """(P, 3) → (P, 3, 3) cross-product matrices [v]×."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def jacobi_matrix(m: NDArray, n: NDArray, u: NDArray, c: NDArray) -> NDArray:
    """𝒜 = [[F, 0], [Q, H]] (P, 12, 12) for body-basis moments m, forces n, strains u, stiffness c."""
    P = m.shape[0]
    ci = np.diag(1.0 / c)
    uh = _hat(u)
    e1h = _hat(np.array([1.0, 0.0, 0.0]))
    A = np.zeros((P, 12, 12))
    A[:, 0:3, 0:3] = -uh + _hat(m) @ ci
    A[:, 0:3, 3:6] = -e1h
    A[:, 3:6, 0:3] = _hat(n) @ ci
    A[:, 3:6, 3:6] = -uh
    A[:, 6:9, 0:3] = ci
    A[:, 6:9, 6:9] = -uh
    A[:, 9:12, 6:9] = -e1h
    A[:, 9:12, 9:12] = -uh
    return A


@dataclass
class ConjugateTest:
    """Result: s (mesh points t_1 … t_N), sign and log|det P| there, the conjugate points (s where det P
    changes sign), index = their number, stable = index == 0, and the end value's log10 relative size."""

    s: NDArray
    sign: NDArray
    logdet: NDArray
    conjugate_points: NDArray
    index: int
    stable: bool


def conjugate_point_test(col: Collocation, X: NDArray, body_state) -> ConjugateTest:
    """Run the test on the converged collocation solution X.

    ``body_state(s, Y) -> (m, n, u, c)`` maps the problem's variables at the collocation points to the
    body-basis moments, forces and strains (each (P, 3)) and the stiffnesses c (3,).
    """
    s, Y = col.stage_values(X)
    m, n, u, c = body_state(s, Y)
    N, k = col.N, col.m
    Am = jacobi_matrix(m, n, u, c).reshape(N, k, 12, 12)
    h = col.mesh.h
    Abut, bw = col.mesh.A, col.mesh.b
    # stage system per interval: (I − h 𝔸 (A⊗I)) K = 𝔸 (1⊗I)
    big = np.zeros((N, 12 * k, 12 * k))
    rhs = np.zeros((N, 12 * k, 12))
    for i in range(k):
        rhs[:, 12 * i:12 * i + 12] = Am[:, i]
        for j in range(k):
            big[:, 12 * i:12 * i + 12, 12 * j:12 * j + 12] = ((i == j) * np.eye(12)[None]
                                                              - h[:, None, None] * Abut[i, j] * Am[:, i])
    K = np.linalg.solve(big, rhs)
    Phi = np.eye(12)[None] + h[:, None, None] * sum(bw[i] * K[:, 12 * i:12 * i + 12] for i in range(k))
    Z = np.zeros((12, 6))
    Z[:6] = np.eye(6)
    acc_sign, acc_log = 1.0, 0.0
    signs = np.empty(N)
    logs = np.empty(N)
    for j in range(N):
        Z = Phi[j] @ Z
        Qf, R = np.linalg.qr(Z)
        dR = np.diag(R)
        acc_sign *= float(np.prod(np.sign(dR)))
        acc_log += float(np.sum(np.log(np.abs(dR))))
        Z = Qf
        sgn, ld = np.linalg.slogdet(Z[6:])
        signs[j] = sgn * acc_sign
        logs[j] = ld + acc_log
    t = col.mesh.t[1:]
    change = np.nonzero(signs[1:] * signs[:-1] < 0)[0]
    cps = np.array([_zero(t[i], t[i + 1], signs[i], logs[i], logs[i + 1]) for i in change])
    return ConjugateTest(t, signs, logs, cps, int(change.size), bool(change.size == 0))


def _zero(s0: float, s1: float, sg: float, l0: float, l1: float) -> float:
    """Linear interpolation of det P between two mesh points of opposite sign."""
    d0 = sg * 1.0
    d1 = -sg * float(np.exp(np.clip(l1 - l0, -50, 50)))
    return s0 + (s1 - s0) * d0 / (d0 - d1)
