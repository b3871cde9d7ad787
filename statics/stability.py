"""The conjugate-point test of SI section 4 (eqs. S9–S11; Bretl & Borum 2014, Borum & Bretl 2020),
counted with multiplicity.

For an equilibrium (M, N, κ) solve D′ = FD, P′ = QD + HP with D(0) = I, P(0) = 0 on s ∈ [0, l]; the
equilibrium of the clamped–clamped rod is stable when P(s) is nonsingular on (0, l], and its Morse index
(the number of negative directions of the second variation) is Σ dim ker P(s*) over the conjugate points
s* ∈ (0, l). In the body basis (d3, d1, d2) of the test, m = (M3, M1, M2), n = (N3, N1, N2),
u = (τ, κ1, κ2), c = (1, a, b):

    F = [[−[u]× + [m]× C⁻¹, −[e1]×], [[n]× C⁻¹, −[u]×]],   Q = [[C⁻¹, 0], [0, 0]],
    H = [[−[u]×, 0], [−[e1]×, −[u]×]],

which written out entry by entry is exactly the paper's (S10, S11) (κ1 = M1/a + κ10, κ2 = M2/b + κ20).

Multiplicity. The Jacobi fields span a Lagrangian subspace: DᵀP − PᵀD = PᵀK P with
K(m, n) = −[[[m]×, [n]×], [[n]×, 0]] (the Lie-bracket term of the left-trivialized symplectic form), so
the shifted frame D̃ = D + ½KP satisfies D̃ᵀP = PᵀD̃, and [D̃; P] with orthonormal columns makes
W = D̃ + iP unitary. The eigenvalues e^{iθ_k} of WᵀW = (I − 2PᵀP) + 2i D̃ᵀP (the Souriau map of the
Lagrangian plane) give P's singular values σ_k = |sin(θ_k/2)| and their signs: the signed singular values
ς_k = sin(θ_k/2) = sign(v_kᵀ D̃ᵀP v_k) σ_k (v_k the right singular vectors of P). A conjugate point of
multiplicity k is where k of the ς cross zero at once; every crossing goes from − to + (the crossing form
there is (D̃v)ᵀQ(D̃v) ≥ 0), all six ς leave 0 upwards at s = 0, and a crossing of θ through ±π (ς jumping
between ±1) is no conjugate point. det P = ±Π σ_k: a double conjugate point is a double zero of det P
and keeps its sign, which is why counting sign changes of det P (kept as ``det_sign_changes``, the
old criterion and a cross-check) misses it.

Numerics. The linear system Z′ = 𝒜(s) Z, Z = [D; P] (12×6) is integrated with the same m-stage Gauss
method on the same mesh as the collocation (𝒜 at the collocation points), so the crease is resolved as
well as the equilibrium itself. The block-triangular structure of 𝒜 splits the stage systems into one
6m×6m solve (for F) and two 3m×3m solves (for H), all intervals in one batch. The transfer matrices are
multiplied in blocks of about √N intervals (batched across blocks), Z is re-orthonormalized (QR) at
every block end, and sign det R, log|det R| are accumulated, so det P keeps full relative accuracy even
where it is tiny. ς is computed at every mesh point (in the variables (Λ⁻¹D̃, ΛP), Λ = √(α c) on the
rotations and √α on the positions, α = 1 + ½ max|K|: a symplectic rescaling that spreads the ς without
moving their zeros). Intervals where the numbers of ς in (−½, 0) or [0, ½) change, or the ς move by
more than 0.1, are examined: the count on an interval is (number of ς in (−w, 0) at its start) −
(number at its end), with w ∈ [0.1, 0.9] chosen farthest from every |ς| at both ends; where that is not
unambiguous (the counts in (−w, 0) and [0, w) do not balance, or the ς moved by more than w's distance
to them), the interval is halved with the dense output of the Gauss method (its collocation
polynomial), up to ``max_depth`` times. Every crossing is located on the dense output by regula falsi,
and crossings closer than ``merge_tol`` are one conjugate point with their number as multiplicity.
Near s = 0 all ς vanish like powers of s; counting starts at the first mesh point, where they are
already positive.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from statics.collocation import Collocation

WINDOW = 0.5  # ς window (−w, w) of the screen: |θ| < π/3
BAND = 0.95  # |ς| above which a ς may jump between ±1
END_STEP = 0.1  # largest move of a ς(l) between two points for which no_end_crossing may say so


def _hat(v: NDArray) -> NDArray:
    """(..., 3) → (..., 3, 3) cross-product matrices [v]×."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


E1 = _hat(np.array([1.0, 0.0, 0.0]))


def jacobi_matrix(m: NDArray, n: NDArray, u: NDArray, c: NDArray) -> NDArray:
    """𝒜 = [[F, 0], [Q, H]] (P, 12, 12) for body-basis moments m, forces n, strains u, stiffness c."""
    P = m.shape[0]
    ci = np.diag(1.0 / c)
    uh = _hat(u)
    A = np.zeros((P, 12, 12))
    A[:, 0:3, 0:3] = -uh + _hat(m) @ ci
    A[:, 0:3, 3:6] = -E1
    A[:, 3:6, 0:3] = _hat(n) @ ci
    A[:, 3:6, 3:6] = -uh
    A[:, 6:9, 0:3] = ci
    A[:, 6:9, 6:9] = -uh
    A[:, 9:12, 6:9] = -E1
    A[:, 9:12, 9:12] = -uh
    return A


def symplectic_shift(m: NDArray, n: NDArray) -> NDArray:
    """K(m, n) (..., 6, 6) with DᵀP − PᵀD = PᵀKP along the Jacobi fields (antisymmetric)."""
    K = np.zeros(m.shape[:-1] + (6, 6))
    K[..., 0:3, 0:3] = -_hat(m)
    K[..., 0:3, 3:6] = -_hat(n)
    K[..., 3:6, 0:3] = -_hat(n)
    return K


@dataclass
class ConjugateTest:
    """Result of the test.

    s: mesh points t_1 … t_N; sign, logdet: sign and log|det P| there (P of the Jacobi fields with
    D(0) = I, accumulated through the re-orthonormalizations); sigma (N, 6): the signed singular values
    ς_k = sin(θ_k/2) ∈ (−1, 1] of P, ascending (|ς| are the singular values of P in the orthonormalized
    Lagrangian frame); conjugate_points: the distinct conjugate points s* (ascending) and multiplicity
    their dim ker P(s*); index = Σ multiplicity (the Morse index), stable = index == 0;
    det_sign_changes: the number of sign changes of det P on (t_1, l] (the old count, which misses a
    double zero); backward: crossings of a ς from + to − (the theory allows none; a nonzero count flags
    a numerically doubtful state)."""

    s: NDArray
    sign: NDArray
    logdet: NDArray
    conjugate_points: NDArray
    index: int
    stable: bool
    multiplicity: NDArray
    sigma: NDArray
    det_sign_changes: int
    backward: int


class _Transfer:
    """Gauss stage derivatives of Z′ = 𝒜Z on every interval, for transfers and the dense output."""

    def __init__(self, col: Collocation, m: NDArray, n: NDArray, u: NDArray, c: NDArray):
        N, k = col.N, col.m
        self.N, self.k = N, k
        self.h = col.mesh.h
        self.c_nodes = col.mesh.c
        a_but, bw = col.mesh.A, col.mesh.b
        h = self.h
        ci = 1.0 / c
        self.m = m.reshape(N, k, 3)
        self.n = n.reshape(N, k, 3)
        U = _hat(u).reshape(N, k, 3, 3)
        F = np.zeros((N, k, 6, 6))
        F[..., 0:3, 0:3] = -U + _hat(self.m) * ci[None, None, None, :]
        F[..., 0:3, 3:6] = -E1
        F[..., 3:6, 0:3] = _hat(self.n) * ci[None, None, None, :]
        F[..., 3:6, 3:6] = -U
        hA = h[:, None, None, None, None] * a_but[None, :, None, :, None]
        # D-stages: (I − h 𝔸⊗F) KD = F (D0 = I)
        MF = np.eye(6 * k) - (hA * F[:, :, :, None, :]).reshape(N, 6 * k, 6 * k)
        KD = np.linalg.solve(MF, F.reshape(N, 6 * k, 6)).reshape(N, k, 6, 6)
        Dst = np.eye(6) + h[:, None, None, None] * np.einsum("il,jlab->jiab", a_but, KD)
        # P-stages, rotation rows p1 then position rows p2, both with the matrix I + h 𝔸⊗[u]×
        MU = np.linalg.inv(np.eye(3 * k) + (hA * U[:, :, :, None, :]).reshape(N, 3 * k, 3 * k))
        # P(0) = [0 I]: the rotation rows' stages get C⁻¹D − [u]× P1(0), the positions' −[e1]× P1 − [u]× P2(0)
        rhs1 = np.zeros((N, k, 3, 12))
        rhs1[..., :6] = ci[None, None, :, None] * Dst[:, :, 0:3, :]
        rhs1[..., 6:9] = -U
        KP1 = (MU @ rhs1.reshape(N, 3 * k, 12)).reshape(N, k, 3, 12)
        P1st = h[:, None, None, None] * np.einsum("il,jlab->jiab", a_but, KP1)
        P1st[..., 6:9] += np.eye(3)
        rhs2 = np.zeros((N, k, 3, 12))
        rhs2[..., 1, :] = P1st[..., 2, :]
        rhs2[..., 2, :] = -P1st[..., 1, :]
        rhs2[..., 9:12] -= U
        KP2 = (MU @ rhs2.reshape(N, 3 * k, 12)).reshape(N, k, 3, 12)
        K = np.zeros((N, k, 12, 12))
        K[:, :, 0:6, 0:6] = KD
        K[:, :, 6:9] = KP1
        K[:, :, 9:12] = KP2
        self.K = K
        self._L, self._IL = _lagrange_coefficients(tuple(self.c_nodes))
        self.Phi = np.eye(12) + h[:, None, None] * np.einsum("i,jiab->jab", bw, K)

    def _lagrange(self, x: NDArray) -> NDArray:
        """(len(x), k) Lagrange basis on the Gauss nodes at x ∈ [0, 1]."""
        return np.vander(x, self.k) @ self._L.T

    def _integrated_lagrange(self, x: NDArray) -> NDArray:
        """(len(x), k) ∫_0^x L_i, the dense-output weights of the Gauss method."""
        return np.vander(x, self.k + 1) @ self._IL.T

    def shift_at_end(self) -> NDArray:
        """K(m, n) (N, 6, 6) at the right end t_{j+1} of every interval (stage values extrapolated)."""
        L = self._lagrange(np.array([1.0]))[0]
        return symplectic_shift(np.einsum("i,jia->ja", L, self.m), np.einsum("i,jia->ja", L, self.n))

    def dense(self, j: NDArray | int, x: NDArray, Zj: NDArray) -> tuple[NDArray, NDArray]:
        """Z(t_j + x h_j) (len(x), 12, 6) from Z(t_j) = Zj (12, 6), and K(m, n) there (len(x), 6, 6);
        with j an array (one interval per x) Zj is (len(x), 12, 6), one start per x."""
        j = np.asarray(j)
        W = self._integrated_lagrange(x)
        L = self._lagrange(x)
        if j.ndim == 0:
            Phi = np.eye(12) + self.h[j] * np.einsum("xi,iab->xab", W, self.K[j])
            return Phi @ Zj, symplectic_shift(L @ self.m[j], L @ self.n[j])
        Phi = np.eye(12) + self.h[j][:, None, None] * np.einsum("xi,xiab->xab", W, self.K[j])
        return Phi @ Zj, symplectic_shift(np.einsum("xi,xia->xa", L, self.m[j]),
                                          np.einsum("xi,xia->xa", L, self.n[j]))


@lru_cache(maxsize=8)
def _lagrange_coefficients(nodes: tuple[float, ...]) -> tuple[NDArray, NDArray]:
    """The Lagrange basis on ``nodes`` and its integral from 0, as polynomial coefficients (highest
    first), one row per node."""
    c = np.array(nodes)
    L = np.array([np.poly(np.delete(c, i)) / np.prod(c[i] - np.delete(c, i)) for i in range(c.size)])
    return L, np.array([np.polyint(row) for row in L])


def _chain(Phi: NDArray, Z0: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Z at t_1 … t_N (N, 12, 6), well conditioned but not orthonormal, with the sign and log of the
    accumulated R factors (N,), so that det P(t_j) = sign_j e^{log_j} det Z_j[6:]."""
    N = Phi.shape[0]
    L = max(1, int(np.sqrt(N)))
    while True:
        nb = -(-N // L)
        Pb = np.concatenate([Phi, np.broadcast_to(np.eye(12), (nb * L - N, 12, 12))]).reshape(nb, L, 12, 12)
        C = np.empty_like(Pb)
        C[:, 0] = Pb[:, 0]
        for i in range(1, L):
            C[:, i] = Pb[:, i] @ C[:, i - 1]
        starts = np.empty((nb, 12, 6))
        diag = np.empty((nb, 6))  # diag R of every block end's QR
        Z = Z0
        for b in range(nb):
            starts[b] = Z
            # LAPACK's QR directly (numpy's np.linalg.qr calls the same two routines, with an overhead
            # eight times their cost at this size)
            qr, tau = lapack.dgeqrf(C[b, -1] @ Z)[:2]
            diag[b] = np.diag(qr)
            Z = lapack.dorgqr(qr, tau)[0]
        d = np.abs(diag)
        if np.max(np.log(d.max(axis=1) / d.min(axis=1))) < np.log(1e6) or L == 1:
            break
        L = max(1, L // 2)
    # the sign and log of the R factors accumulated before every block
    sgn = np.concatenate([[1.0], np.cumprod(np.prod(np.sign(diag), axis=1))[:-1]])
    lg = np.concatenate([[0.0], np.cumsum(np.sum(np.log(d), axis=1))[:-1]])
    Zall = (C @ starts[:, None]).reshape(nb * L, 12, 6)[:N]
    return Zall, np.repeat(sgn, L)[:N], np.repeat(lg, L)[:N]


def signed_singular_values(Z: NDArray, K: NDArray, scale: NDArray) -> NDArray:
    """ς (..., 6), ascending, for Jacobi frames Z (..., 12, 6) with shifts K (..., 6, 6).

    The Lagrangian frame [D̃; P] = [D + ½KP; P] is taken in the variables (Λ⁻¹D̃, ΛP) with
    Λ = diag(scale) (a symplectic change of variables: it moves the ς but not their zeros)."""
    Zt = np.empty_like(Z)
    Zt[..., 0:6, :] = (Z[..., 0:6, :] + 0.5 * K @ Z[..., 6:12, :]) / scale[:, None]
    Zt[..., 6:12, :] = Z[..., 6:12, :] * scale[:, None]
    Q, _ = np.linalg.qr(Zt)
    D, P = Q[..., 0:6, :], Q[..., 6:12, :]
    s2, V = np.linalg.eigh(np.swapaxes(P, -1, -2) @ P)
    S = np.swapaxes(D, -1, -2) @ P
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    sgn = np.sign(np.einsum("...ak,...ab,...bk->...k", V, S, V))
    sgn[sgn == 0] = 1.0
    return np.sort(sgn * np.sqrt(np.clip(s2, 0.0, None)), axis=-1)


def _window_counts(sig: NDArray, w: float | NDArray) -> tuple[NDArray, NDArray]:
    """Numbers of ς in (−w, 0) and in [0, w) (w a number, or one per row of sig)."""
    w = np.asarray(w)[..., None]
    return (np.sum((sig > -w) & (sig < 0.0), axis=-1), np.sum((sig >= 0.0) & (sig < w), axis=-1))


def _best_window(a: NDArray, b: NDArray) -> tuple[float | NDArray, float | NDArray]:
    """The window half-width w ∈ [0.1, 0.9] farthest from every |ς| at both ends, and that distance
    (numbers for rows a, b (6,); arrays for stacks (..., 6))."""
    ws = np.linspace(0.1, 0.9, 41)
    mags = np.abs(np.concatenate([a, b], axis=-1))
    gap = np.min(np.abs(mags[..., None, :] - ws[:, None]), axis=-1)
    i = np.argmax(gap, axis=-1)
    if gap.ndim == 1:
        return float(ws[i]), float(gap[i])
    return ws[i], np.take_along_axis(gap, i[..., None], axis=-1)[..., 0]


def _motion(a: NDArray, b: NDArray) -> NDArray:
    """A proxy for how far the ς moved between rows a and b (..., 6): the Hausdorff distance of the two
    sets of ς with |ς| < BAND (ς near ±1 may jump between ±1, where θ passes π: no conjugate point)."""
    d = np.abs(a[..., :, None] - b[..., None, :])
    ina = np.abs(a) < BAND
    inb = np.abs(b) < BAND
    da = np.where(ina, np.min(np.where(inb[..., None, :], d, np.inf), axis=-1), 0.0)
    db = np.where(inb, np.min(np.where(ina[..., :, None], d, np.inf), axis=-2), 0.0)
    out = np.maximum(np.max(da, axis=-1), np.max(db, axis=-1))
    return np.where(np.isfinite(out), out, 2.0)


@dataclass
class JacobiFrames:
    """The Jacobi frames of one equilibrium at the mesh points t_1 … t_N, before any count: the
    transfers ``tr`` (with their dense output), Z (N, 12, 6) and sign, log|det P| there (accumulated
    through the re-orthonormalizations), the symplectic shift K(m, n) at every interval's end and the
    scale of the ς. ``end`` gives ς(l) and log|det P(l)| from these alone (one frame instead of N and no
    halving): what a point next to one with a full test needs to tell whether its index can differ."""

    tr: _Transfer
    Z: NDArray
    signs: NDArray
    logs: NDArray
    Kend: NDArray
    scale: NDArray

    def end(self) -> tuple[NDArray, float]:
        """(ς(l) (6,), ascending; log|det P(l)|), the same numbers as the full test's last row."""
        sig = signed_singular_values(self.Z[-1:], self.Kend[-1:], self.scale)[0]
        return sig, float(self.logs[-1])


def jacobi_frames(col: Collocation, X: NDArray, body_state) -> JacobiFrames:
    """The Jacobi frames of the converged collocation solution X (``body_state`` as for
    ``conjugate_point_test``)."""
    s, Y = col.stage_values(X)
    m, n, u, c = body_state(s, Y)
    tr = _Transfer(col, m, n, u, c)
    Z0 = np.zeros((12, 6))
    Z0[:6] = np.eye(6)
    Z, acc_sign, acc_log = _chain(tr.Phi, Z0)
    sgn, ld = np.linalg.slogdet(Z[:, 6:])
    Kend = tr.shift_at_end()
    alpha = 1.0 + 0.5 * float(np.max(np.abs(Kend)))
    scale = np.concatenate([np.sqrt(c) * np.sqrt(alpha), np.full(3, np.sqrt(alpha))])
    return JacobiFrames(tr, Z, sgn * acc_sign, ld + acc_log, Kend, scale)


def conjugate_point_test(col: Collocation, X: NDArray, body_state, merge_tol: float = 1e-6,
                         max_depth: int = 8, frames: JacobiFrames | None = None) -> ConjugateTest:
    """Run the test on the converged collocation solution X.

    ``body_state(s, Y) -> (m, n, u, c)`` maps the problem's variables at the collocation points to the
    body-basis moments, forces and strains (each (P, 3)) and the stiffnesses c (3,). ``merge_tol``
    (arclength units) joins crossings into one conjugate point of higher multiplicity; ``max_depth``
    bounds the halvings of an interval whose count is ambiguous. ``frames``: those of X, where the
    caller has them already (``jacobi_frames``).
    """
    fr = jacobi_frames(col, X, body_state) if frames is None else frames
    tr, Z, signs, logs, scale = fr.tr, fr.Z, fr.signs, fr.logs, fr.scale
    sig = signed_singular_values(Z, fr.Kend, scale)
    t = col.mesh.t[1:]
    det_changes = int(np.count_nonzero(signs[1:] * signs[:-1] < 0))
    lo, hi = _window_counts(sig, WINDOW)
    cand = np.nonzero((np.diff(lo) != 0) | (np.diff(hi) != 0) | (_motion(sig[:-1], sig[1:]) > 0.1))[0]
    # interval j = i + 1 runs from t_j (row i) to t_{j+1} (row i + 1)
    crossings, backward = _count(tr, cand + 1, Z[cand], scale, sig[cand], sig[cand + 1], max_depth)
    crossings = [col.mesh.t[j] + x * tr.h[j] for j, x in crossings]
    cps, mult = _group(np.sort(np.array(crossings)), merge_tol)
    index = int(mult.sum())
    return ConjugateTest(t, signs, logs, cps, index, index == 0, mult, sig, det_changes, backward)


def _count(tr: _Transfer, js: NDArray, Zs: NDArray, scale: NDArray, a: NDArray, b: NDArray, depth: int
           ) -> tuple[list[tuple[int, float]], int]:
    """Up-crossings of ς on the intervals js (Z at their starts Zs (I, 12, 6), ς a and b at their ends
    (I, 6)), each located as (interval, fraction of it), and the number of down-crossings.

    On a part [x0, x1] of an interval the count is (ς in (−w, 0) at x0) − (ς in (−w, 0) at x1) with the
    window w of ``_best_window``; where the counts in (−w, 0) and [0, w) do not balance, or the ς moved
    by more than w's distance to them, the part is halved (dense output), at most ``depth`` times. The
    halving is breadth first: every part of one level is evaluated in one batch."""
    js = np.asarray(js, dtype=int)
    Zs = np.asarray(Zs)
    x0, x1 = np.zeros(js.size), np.ones(js.size)
    start = np.arange(js.size)  # row of Zs each part belongs to
    ups: list[tuple[int, float]] = []
    down = 0
    while js.size:
        w, gap = _best_window(a, b)
        la, ha = _window_counts(a, w)
        lb, hb = _window_counts(b, w)
        split = (((la - lb) != (hb - ha)) | (_motion(a, b) >= gap)) if depth > 0 else np.zeros(js.size, bool)
        for i in np.flatnonzero(~split):
            net = int(la[i] - lb[i])
            down += max(-net, 0)
            ups += [(int(js[i]), _locate(tr, int(js[i]), Zs[start[i]], scale, float(x0[i]), float(x1[i]),
                                         a[i], b[i], float(w[i]), r)) for r in range(max(net, 0))]
        if not split.any():
            break
        js, x0, x1, a, b, start = js[split], x0[split], x1[split], a[split], b[split], start[split]
        xm = 0.5 * (x0 + x1)
        Zm, Km = tr.dense(js, xm, Zs[start])
        mid = signed_singular_values(Zm, Km, scale)
        js, start = np.concatenate([js, js]), np.concatenate([start, start])
        x0, x1 = np.concatenate([x0, xm]), np.concatenate([xm, x1])
        a, b = np.concatenate([a, mid]), np.concatenate([mid, b])
        depth -= 1
    return ups, down


def _locate(tr: _Transfer, j: int, Zj: NDArray, scale: NDArray, x0: float, x1: float, a: NDArray,
            b: NDArray, w: float, r: int, iters: int = 40) -> float:
    """The r-th (0-based) up-crossing of ς through 0 on [x0, x1], by regula falsi (Illinois) on the
    r-th largest of the ς in (−w, 0) at x0."""
    below = int(np.sum(a <= -w))
    pos = below + int(_window_counts(a, w)[0]) - 1 - r

    def value(sig: NDArray) -> float:
        return float(sig[pos])

    fa, fb = value(a), value(b)
    lo, hi = x0, x1
    side = 0
    for _ in range(iters):
        if fb == fa or hi - lo < 1e-12 * (x1 - x0 + 1.0):
            break
        x = hi - fb * (hi - lo) / (fb - fa)
        if not lo < x < hi:
            x = 0.5 * (lo + hi)
        Zx, Kx = tr.dense(j, np.array([x]), Zj)
        fx = value(signed_singular_values(Zx, Kx, scale)[0])
        if fx < 0.0:
            lo, fa = x, fx
            if side == -1:
                fb *= 0.5
            side = -1
        else:
            hi, fb = x, fx
            if side == 1:
                fa *= 0.5
            side = 1
        if abs(fx) < 1e-13:
            break
    return 0.5 * (lo + hi)


def _group(cr: NDArray, tol: float) -> tuple[NDArray, NDArray]:
    """Sorted crossings → (distinct conjugate points, multiplicities): crossings closer than tol merge."""
    if cr.size == 0:
        return np.zeros(0), np.zeros(0, dtype=int)
    pts, mult = [cr[0]], [1]
    for x in cr[1:]:
        if x - pts[-1] <= tol:
            mult[-1] += 1
        else:
            pts.append(x)
            mult.append(1)
    return np.array(pts), np.array(mult, dtype=int)


def end_crossings(a: NDArray, b: NDArray) -> tuple[float, list[int], int] | None:
    """The ς at s = l that cross zero between two nearby equilibria (ς(l) ascending, a before and b
    after), or None when that is not unambiguous.

    Returns (w, positions, direction): the crossing ς are ``window(ς, w)[positions]`` (the ς in
    (−w, w), ascending), w ∈ [0.1, 0.9] the half-width farthest from every |ς| at both ends, so that a ς
    jumping between ±1 (θ through π: no conjugate point) stays outside; direction +1 when they go − → +
    (each puts one conjugate point into (0, l) through s = l: index +1), −1 the reverse. None when a ς
    enters or leaves the window (the net count leaving (−w, 0) differs from that arriving in [0, w)).
    An empty list of positions means no ς crossed."""
    w, _ = _best_window(a, b)
    la, ha = (int(x) for x in _window_counts(a, w))
    lb, hb = (int(x) for x in _window_counts(b, w))
    net = la - lb
    if net != hb - ha:
        return None
    if net >= 0:
        return w, list(range(la - net, la)), 1
    return w, list(range(la, la - net)), -1


def no_end_crossing(a: NDArray, b: NDArray) -> bool:
    """Whether no ς(l) can have crossed zero between two nearby equilibria (ς(l) ascending, a before
    and b after): the ς have the same signs at both, each moved by less than ``END_STEP`` (the
    screen's threshold for a ς that moved: no ς jumped between ±1 and none passed zero and back), and
    ``end_crossings`` finds none, unambiguously."""
    if not np.array_equal(np.sign(a), np.sign(b)) or not np.max(np.abs(b - a)) < END_STEP:
        return False
    ends = end_crossings(a, b)
    return ends is not None and not ends[1]


def window(sig: NDArray, w: float) -> NDArray:
    """The ς with |ς| < w, ascending (ς ascending)."""
    return sig[np.abs(sig) < w]
