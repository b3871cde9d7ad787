"""The collocation Jacobian solved in O(mesh) work: stage condensation, then segment condensation.

The Jacobian of the collocation equations (``statics.collocation``), optionally bordered by one column g
(∂G/∂λ) and one row wᵀ with corner c (the pseudo-arclength condition), is reduced in two exact steps.

1. **Stages.** Interval j's stage equations, S_j dY_j − (1 ⊗ I) dy_j − h_j (A ⊗ I) Jz_j dz + g_j dλ = r_j
   with S_j = I − h_j (A ⊗ I) blockdiag(J_j1 … J_jm) (mn × mn), are solved for dY_j in one batched dense
   solve. What remains on the mesh values is one block row per interval,

       Γ_j y_j + y_{j+1} + F_j w = c_j,        w = (z, λ),

   (Γ_j ≈ −(transfer matrix of the interval)), the boundary rows B_a y_0 + B_b y_N + B_w w = c_b and the
   border row Σ_j ω_jᵀ y_j + ω_wᵀ w = c_λ.
2. **Segments.** The mesh is cut into K segments of L intervals. Inside a segment the block rows give the
   interior values as y_{s+k} = Φ_k y_s + Ψ_k w + φ_k (Φ_{k+1} = −Γ Φ_k …, the linearized transfer of the
   segment, batched over segments), and the segment's last block row becomes y_e − Φ y_s − Ψ w = φ.
   The coarse system on the K + 1 segment ends, the boundary rows and the border row (n(K+1) + n_w
   unknowns) is factorized densely with partial pivoting. L is halved (down to one interval, which
   is the uncondensed mesh system) whenever a segment's transfer grows beyond ``MAX_GROWTH``, so the
   unpivoted recursion inside a segment never amplifies rounding by more than that.

Determinant. Both steps are exact block eliminations. The stage rows and columns pair up (stage row
(j, k, i) with stage column (j, k, i)), so moving them to the front by one permutation of rows and
columns leaves det unchanged and gives det(full) = Π_j det S_j · det(mesh system). In the mesh system
the interior block rows, ordered against the interior mesh values they solve for, form a unit block
lower-triangular block, so det(mesh system) = sign(row permutation) · sign(column permutation) ·
det(coarse). Hence sign det of the full bordered matrix, which the branch-point test reads, is exact.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lu_factor, lu_solve
from scipy.sparse.csgraph import connected_components
from threadpoolctl import threadpool_limits

if TYPE_CHECKING:
    from statics.collocation import Collocation

# Every dense solve here is small (batches of ≤ 52 × 52 blocks, one coarse LU of a few hundred rows):
# BLAS threads gain nothing, and on a loaded machine a threaded OpenBLAS spins (one 150 × 150 LU was
# measured at 0.2 ms single-threaded and 375 ms threaded). Limit it to one thread for the process, as
# dersim.linsolve does for the dynamics.
threadpool_limits(limits=1, user_api="blas")

MAX_GROWTH = 1e4  # largest max|Φ| of a segment's transfer before the segments are halved
SEGMENT = 16      # intervals per segment to start with


def perm_parity(perm: NDArray) -> float:
    """(−1)^(size − number of cycles) of a permutation (each element is labelled with the smallest
    index of its cycle by pointer doubling: ⌈log2 size⌉ vectorized rounds)."""
    perm = np.asarray(perm, dtype=np.int64)
    label = np.arange(perm.size)
    jump = perm.copy()
    reach = 1
    while reach < perm.size:
        label = np.minimum(label, label[jump])
        jump = jump[jump]
        reach *= 2
    cycles = int(np.count_nonzero(label == np.arange(perm.size)))
    return -1.0 if (perm.size - cycles) % 2 else 1.0


class Segments:
    """K segments of at most L intervals covering N intervals (lengths differ by at most one), padded
    to L steps. ``sign`` is sign(row permutation) · sign(column permutation) of the reordering of the
    mesh system (block size n, n_z extra unknowns, n_b border rows) into interior and coarse parts."""

    def __init__(self, N: int, L: int, n: int, n_z: int, n_b: int):
        K = -(-N // L)
        self.K, self.L = K, -(-N // K)
        self.length = np.full(K, N // K)
        self.length[:N % K] += 1
        self.start = np.concatenate([[0], np.cumsum(self.length)[:-1]])
        k = np.arange(self.L)
        self.valid = k[None, :] < self.length[:, None]                           # (K, L) real steps
        self.interval = np.where(self.valid, self.start[:, None] + k[None, :], 0)
        self.interior = (k[None, :] >= 1) & self.valid                           # node s+k interior
        self.nodes = np.concatenate([self.start, [N]])                           # coarse nodes
        self.inner_steps = self.interior[:, 1:].T                                 # (L − 1, K): step k
        self.inner_nodes = self.interval[:, 1:].T[self.inner_steps]              # reaches these nodes
        # rows: interior block rows (row j solves for y_{j+1}), segment-end rows, boundary, border
        last = self.start + self.length - 1
        inner = np.setdiff1d(np.arange(N), last)
        rows = np.concatenate([(np.concatenate([inner, last])[:, None] * n + np.arange(n)).ravel(),
                               N * n + np.arange(n + n_z + n_b)])
        # columns: interior mesh values (y_{j+1} in the order of their rows), coarse nodes, (z, λ)
        cols = np.concatenate([(np.concatenate([inner + 1, self.nodes])[:, None] * n + np.arange(n)).ravel(),
                               (N + 1) * n + np.arange(n_z + n_b)])
        self.sign = perm_parity(rows) * perm_parity(cols)


@lru_cache(maxsize=64)
def segments(N: int, L: int, n: int, n_z: int, n_b: int) -> Segments:
    return Segments(N, L, n, n_z, n_b)


def stage_order(pattern: NDArray) -> list[NDArray]:
    """Groups of components in an order in which every group's derivatives depend only on itself and
    on earlier groups (the strongly connected components of "f_i depends on y_k", topologically
    sorted); consecutive groups without self-dependence and without dependence on each other are merged.
    ``pattern`` (n, n) is True where df_i/dy_k ≠ 0."""
    _, label = connected_components(pattern.astype(np.int8), directed=True, connection="strong")
    comps = [np.flatnonzero(label == c) for c in range(label.max() + 1)]
    needs = [set(label[np.flatnonzero(pattern[c].any(axis=0))]) - {i} for i, c in enumerate(comps)]
    done: list[int] = []
    while len(done) < len(comps):
        done += [i for i in range(len(comps)) if i not in done and needs[i] <= set(done)][:1]
    groups: list[list[int]] = []
    for i in done:
        explicit = not pattern[np.ix_(comps[i], comps[i])].any()
        prev = groups[-1] if groups else None
        if (prev is not None and explicit and not pattern[np.ix_(comps[prev[0]], comps[prev[0]])].any()
                and not any(needs[i] & {q} for q in prev)):
            prev.append(i)
        else:
            groups.append([i])
    return [np.sort(np.concatenate([comps[i] for i in g])) for g in groups]


class StageSolver:
    """S_j = I − h_j (A ⊗ I) blockdiag(J_j1 … J_jm) for all intervals j at once, solved by block forward
    substitution over the component groups of ``stage_order`` (exact for the J given: its zero pattern
    decides the order). Vectors are (N, m, n, W): interval, stage, component, column.

    Every group's own stage block is inverted once, in one batched call, and every right-hand side (the
    factorization's columns, then chord corrections and tangents) is multiplied by the inverses: the
    blocks are well conditioned (condition numbers ≤ 1.5 on the creased states), so this is as accurate
    as a solve with their LU, and one batched call instead of two."""

    def __init__(self, hJ: NDArray, A: NDArray):
        N, m, n, _ = hJ.shape
        self.A = A
        pattern = np.any(hJ != 0.0, axis=(0, 1))
        key = pattern.tobytes()
        if key not in _PLANS:
            _PLANS[key] = _plan(pattern)
        self.plan = []  # (rows of the group, its dependencies, h J_l[I, D] or None, stage block or None,
        #                  its inverse or None)
        for I, D, implicit in _PLANS[key]:
            S = Sinv = None
            if implicit:
                d = hJ[:, :, I][:, :, :, I].transpose(0, 2, 1, 3)           # (N, i, l, i')
                r = d.shape[1]
                S = (A[None, :, None, :, None] * -d[:, None]).reshape(N, m * r, m * r)
                S[:, np.arange(m * r), np.arange(m * r)] += 1.0
                Sinv = np.linalg.inv(S)
            self.plan.append((I, D, hJ[:, :, I][:, :, :, D] if D is not None else None, S, Sinv))

    def solve(self, R: NDArray) -> NDArray:
        """X with S_j X_j = R_j for every interval."""
        N, m, n, W = R.shape
        X = np.empty_like(R)
        for I, D, hJID, S, Sinv in self.plan:
            rhs = R[:, :, I]
            if hJID is not None:  # rhs_I + Σ_l A_kl h J_l[I, D] X_l[D]
                T = hJID @ X[:, :, D]                                        # (N, l, r, W)
                rhs = rhs + (self.A @ T.reshape(N, m, -1)).reshape(T.shape)
            if Sinv is None:
                X[:, :, I] = rhs
            else:
                X[:, :, I] = (Sinv @ rhs.reshape(N, -1, W)).reshape(rhs.shape)
        return X

    def positive(self) -> bool:
        """Whether det S_j > 0 for every block, certified by ‖I − S_j‖∞ < 1: every eigenvalue of S_j then
        lies in the disc |z − 1| < 1, so the real ones are positive and the complex ones come in
        conjugate pairs (one batched sum of |entries| per group instead of the LU of ``slogdet``)."""
        for *_, S, _ in self.plan:
            if S is not None:
                diag = np.diagonal(S, axis1=1, axis2=2)
                rows = np.abs(S).sum(axis=2) - np.abs(diag) + np.abs(1.0 - diag)
                if not np.max(rows) < 1.0:
                    return False
        return True

    def slogdet(self) -> tuple[float, float]:
        sign, log = 1.0, 0.0
        for *_, S, _ in self.plan:
            if S is not None:
                sg, ld = np.linalg.slogdet(S)
                sign *= float(np.prod(sg))
                log += float(np.sum(ld))
        return sign, log


def _index(ix: NDArray) -> slice | NDArray:
    """A slice where the indices are contiguous (views instead of copies), else the index array."""
    return slice(int(ix[0]), int(ix[-1]) + 1) if np.all(np.diff(ix) == 1) else ix


def _plan(pattern: NDArray) -> list[tuple]:
    """(rows, dependency columns or None, whether the group's own block is nonzero) per group."""
    out = []
    for I in stage_order(pattern):
        D = np.setdiff1d(np.flatnonzero(pattern[I].any(axis=0)), I)
        out.append((_index(I), _index(D) if D.size else None, bool(pattern[np.ix_(I, I)].any())))
    return out


_PLANS: dict[bytes, list[tuple]] = {}


class CondensedLU:
    """Factors of the (bordered) collocation Jacobian at (X, p).

    ``border = (g, w, c)`` appends the column g (len col.size), the row w (len col.size) and the corner
    c; ``solve`` then takes and returns vectors of length col.size + 1. ``rhs`` given at construction is
    solved together with the factorization (one batched stage solve for both): its solution is ``x``.
    """

    def __init__(self, col: "Collocation", X: NDArray, p: NDArray,
                 border: tuple[NDArray, NDArray, float] | None = None, rhs: NDArray | None = None):
        n, m, N, nz = col.n, col.m, col.N, col.n_z
        self.col = col
        self.n_b = nb = 0 if border is None else 1
        self.n_w = nw = nz + nb
        mn = m * n
        y, Y, z = col.split(X)
        h = col.mesh.h
        A, b = col.mesh.A, col.mesh.b
        J, Jz = col.problem.rhs_jac(col.s_stage.ravel(), Y.reshape(N * m, n), z, p, col.aux)
        hJ4 = (h[:, None, None] * J.reshape(N, m * n, n)).reshape(N, m, n, n)
        hJ = hJ4.transpose(0, 2, 1, 3)                                   # (N, i, l, i')
        hJz = h[:, None, None, None] * Jz.reshape(N, m, n, nz)
        self.stages = StageSolver(hJ4, A)
        # stage right-hand sides: (1 ⊗ I) for y_j, h (A ⊗ I) Jz for z, −g_s for λ, then r_s
        cols = [np.broadcast_to(np.eye(n), (N, m, n, n)),
                np.einsum("kl,jlis->jkis", A, hJz)]
        if nb:
            g, w, corner = border
            _, gs, gc = self._body(g)
            _, ws, wy = self._body(w)
            cols.append(-gs.reshape(N, m, n, 1))
        if rhs is not None:
            cols.append(self._body(rhs)[1].reshape(N, m, n, 1))
        sol = self.stages.solve(np.concatenate(cols, axis=3)).reshape(N, mn, -1)
        Ty, Tw = sol[..., :n], sol[..., n:n + nw]
        # continuity rows: y_{j+1} − y_j − h Σ_k b_k (J_jk dY_jk + Jz_jk dz) + g_c dλ
        self.C = C = (b[None, None, :, None] * -hJ).reshape(N, n, mn)
        gamma = C @ Ty - np.eye(n)
        F = C @ Tw
        F[..., :nz] -= np.einsum("k,jkis->jis", b, hJz)
        Ba, Bb, Bz = col.problem.bc_jac(y[0], y[-1], z, p)
        Bw = np.zeros((n + nz, nw))
        Bw[:, :nz] = Bz
        omega = np.zeros((N + 1, n))
        omega_w = np.zeros(nw)
        if nb:
            F[..., nz] += gc
            Bw[:, nz] = g[N * col.block:col.size]
            # the border row on the mesh values: w_y + Tyᵀ w_Y per interval, then y_N, z, λ
            self.ws = ws
            omega[:N] = wy + np.einsum("ja,jab->jb", ws, Ty)
            omega[N] = w[N * col.block:N * col.block + n]
            omega_w[:] = np.einsum("ja,jas->s", ws, Tw)
            omega_w[:nz] += w[N * col.block + n:col.size]
            omega_w[nz] += corner
        self.Ty, self.Tw = Ty, Tw
        self._mesh_factor(gamma, F, Ba, Bb, Bw, omega, omega_w)
        self._logdet_S: tuple[float, float] | None = None
        self.x = None if rhs is None else self._finish(rhs, sol[..., -1])

    # ---- the mesh system ------------------------------------------------------------------------
    def _mesh_factor(self, gamma, F, Ba, Bb, Bw, omega, omega_w) -> None:
        n, N, nw = self.col.n, self.col.N, self.n_w
        L = SEGMENT
        while True:
            seg = segments(N, min(L, N), n, self.col.n_z, self.n_b)
            Gp = gamma[seg.interval]
            Gp[~seg.valid] = -np.eye(n)
            Fp = F[seg.interval]
            Fp[~seg.valid] = 0.0
            Wp = np.where(seg.interior[..., None], omega[seg.interval], 0.0)
            K = seg.K
            minusG = np.ascontiguousarray(-Gp.transpose(1, 0, 2, 3))  # (L, K, n, n): step k of every segment
            Phis = np.empty((seg.L, K, n, n))  # the segments' transfers and drives after every step
            Psis = np.empty((seg.L, K, n, nw))
            Phi = np.broadcast_to(np.eye(n), (K, n, n))
            Psi = np.zeros((K, n, nw))
            for k in range(seg.L):
                Phi = Phis[k] = minusG[k] @ Phi
                Psi = Psis[k] = minusG[k] @ Psi - Fp[:, k]
            if np.abs(Phis).max() <= MAX_GROWTH or seg.L == 1:
                break
            L = max(1, seg.L // 2)
        self.seg, self.Fp, self.minusG = seg, Fp, minusG
        self.Wp = np.ascontiguousarray(Wp.transpose(1, 0, 2))            # (L, K, n)
        # the border row on the coarse nodes: ω at the segment starts plus ω at the interior nodes
        # carried back through the transfers from the start
        Wc = omega[seg.start] + np.einsum("kja,kjab->jb", self.Wp[1:], Phis[:-1])
        Ww = np.einsum("kja,kjab->jb", self.Wp[1:], Psis[:-1])
        nbc = Ba.shape[0]
        size = n * (K + 1) + nw
        M = np.zeros((size, size))
        rows = np.arange(K)[:, None] * n + np.arange(n)
        for i in range(K):  # coarse rows: −Φ_i at y_{s_i}, I at y_{s_{i+1}}, −Ψ_i at w
            M[i * n:(i + 1) * n, i * n:(i + 1) * n] = -Phi[i]
            M[i * n:(i + 1) * n, (i + 1) * n:(i + 2) * n] = np.eye(n)
        M[rows.ravel(), n * (K + 1):] = -Psi.reshape(K * n, nw)
        r0 = K * n
        M[r0:r0 + nbc, :n] = Ba
        M[r0:r0 + nbc, K * n:(K + 1) * n] = Bb
        M[r0:r0 + nbc, n * (K + 1):] = Bw
        if self.n_b:
            M[-1, :K * n] = Wc.ravel()
            M[-1, K * n:(K + 1) * n] = omega[N]
            M[-1, n * (K + 1):] = omega_w + Ww.sum(axis=0)
        self.lu = lu_factor(M, check_finite=False)

    def _mesh_solve(self, c: NDArray, cb: NDArray) -> tuple[NDArray, NDArray]:
        """Mesh values (N+1, n) and w from the block-row right-hand sides c (N, n) and the boundary
        (and border) right-hand sides cb."""
        seg, n, N = self.seg, self.col.n, self.col.N
        phi = np.zeros((seg.K, n, 1))
        cb = cb.copy()
        if np.any(c):  # (a tangent's c is zero: its segment ends are zero)
            # (L, K, n, 1)
            cp = np.where(seg.valid[..., None], c[seg.interval], 0.0).transpose(1, 0, 2)[..., None]
            phis = np.empty((seg.L, seg.K, n, 1))  # the recursion's value after every step
            for k in range(seg.L):
                phi = phis[k] = self.minusG[k] @ phi + cp[k]
            if self.n_b:
                cb[-1] -= float(np.einsum("kja,kja->", self.Wp[1:], phis[:-1, ..., 0]))
        else:
            cp = 0.0
        v = lu_solve(self.lu, np.concatenate([phi.ravel(), cb]), check_finite=False)
        yc = v[:n * (seg.K + 1)].reshape(seg.K + 1, n)
        w = v[n * (seg.K + 1):]
        y = np.empty((N + 1, n))
        y[seg.nodes] = yc
        cur = yc[:-1, :, None]
        drive = cp - (self.Fp @ w).transpose(1, 0, 2)[..., None]                    # (L, K, n, 1)
        curs = np.empty((seg.L - 1, seg.K, n, 1))
        for k in range(seg.L - 1):
            cur = curs[k] = self.minusG[k] @ cur + drive[k]
        y[seg.inner_nodes] = curs[seg.inner_steps][..., 0]
        return y, w

    # ---- layout ---------------------------------------------------------------------------------
    def _body(self, v: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """A full-length vector's interval part (N, m+1, n), its stage part (N, mn) and its y_j (or
        continuity-row) part (N, n)."""
        col = self.col
        body = v[:col.N * col.block].reshape(col.N, col.m + 1, col.n)
        return body, body[:, 1:].reshape(col.N, -1), body[:, 0]

    def solve(self, rhs: NDArray) -> NDArray:
        """The solution x of (bordered) J x = rhs."""
        _, rs, _ = self._body(rhs)
        col = self.col
        a = self.stages.solve(rs.reshape(col.N, col.m, col.n, 1)).reshape(col.N, -1) if np.any(rs) else None
        return self._finish(rhs, a)

    def _finish(self, rhs: NDArray, a: NDArray) -> NDArray:
        """Given a_j = S_j⁻¹ r_s (None where r_s = 0), solve the mesh system and recover the stages."""
        col = self.col
        n, N = col.n, col.N
        _, _, rc = self._body(rhs)
        cb = np.array(rhs[N * col.block:], dtype=float)  # boundary rows, then the border row
        if a is None:
            y, w = self._mesh_solve(rc, cb)
            dY = (self.Ty @ y[:N, :, None])[..., 0] + self.Tw @ w
        else:
            if self.n_b:
                cb[-1] -= float(np.einsum("ja,ja->", self.ws, a))
            y, w = self._mesh_solve(rc - (self.C @ a[..., None])[..., 0], cb)
            dY = a + (self.Ty @ y[:N, :, None])[..., 0] + self.Tw @ w
        out = np.empty(col.size + self.n_b)
        body = out[:N * col.block].reshape(N, col.m + 1, n)
        body[:, 0] = y[:N]
        body[:, 1:] = dY.reshape(N, col.m, n)
        out[N * col.block:N * col.block + n] = y[N]
        out[N * col.block + n:] = w
        return out

    # ---- determinant ----------------------------------------------------------------------------
    def slogdet(self) -> tuple[float, float]:
        """(sign, log|det|) of the full (bordered) matrix."""
        if self._logdet_S is None:
            self._logdet_S = self.stages.slogdet()
        s1, l1 = self._logdet_S
        s2, l2 = self._coarse_slogdet()
        return s1 * s2 * self.seg.sign, l1 + l2

    def det_sign(self) -> float:
        """sign det of the full (bordered) matrix, as ``slogdet``'s, without the stage blocks' LU where
        ``StageSolver.positive`` certifies their determinants positive."""
        if self._logdet_S is None and self.stages.positive():
            return self._coarse_slogdet()[0] * self.seg.sign
        return self.slogdet()[0]

    def mesh_logdet(self) -> float:
        """log|det| of the mesh system (the coarse LU's), the part of log|det| that vanishes where the
        matrix becomes singular: the stage blocks stay well conditioned (‖I − S_j‖∞ ≤ 0.38 on the
        creased states) and add an almost constant Σ log det S_j (≈ −0.1 there)."""
        return self._coarse_slogdet()[1]

    def _coarse_slogdet(self) -> tuple[float, float]:
        lu, piv = self.lu
        d = np.diag(lu)
        s2 = float(np.prod(np.sign(d))) * (-1.0 if np.count_nonzero(piv != np.arange(piv.size)) % 2 else 1.0)
        return s2, float(np.sum(np.log(np.abs(d))))
