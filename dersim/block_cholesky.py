"""Block Cholesky of a rod's Newton matrix in one compiled Warp kernel.

With the interleaved DoF layout (x_v, θ_v) per vertex v (4 DoFs; an open rod's last vertex has no θ),
every elastic stencil couples vertices at most two apart along the rod (bend and twist: v − 1, v, v + 1),
so in 4 × 4 vertex blocks the Newton matrix of an open rod is block pentadiagonal, and a closed rod's is
block pentadiagonal up to the wrap-around, which couples vertices N − 2, N − 1 with 0, 1. The closed
rod is factorised as a chain (vertices 0 … N − 3) bordered by those two vertices (an arrow matrix:
the border rows of L fill in along the whole chain, 2 × 4 rows of length 4(N − 2)):

    L_ii = chol(A_ii − L_{i,i−1} L_{i,i−1}ᵀ − L_{i,i−2} L_{i,i−2}ᵀ),
    L_{i+1,i} = (A_{i+1,i} − L_{i+1,i−1} L_{i,i−1}ᵀ) L_ii⁻ᵀ,    L_{i+2,i} = A_{i+2,i} L_ii⁻ᵀ,
    L_{b,i} = (A_{b,i} − L_{b,i−1} L_{i,i−1}ᵀ − L_{b,i−2} L_{i,i−2}ᵀ) L_ii⁻ᵀ   (b a border vertex),

then the border's 8 × 8 Schur complement. That is 5 (open) or 14 (closed) 4 × 4 products per vertex,
≈ 320 or ≈ 900 multiply-adds, against ≈ 4 · 19²/2 ≈ 720 per vertex of rank-1 updates through
per-column BLAS calls for LAPACK's band Cholesky on the folded ring (half-bandwidth 19). One kernel
launch (one thread: the recursion is sequential) factorises and does both triangular sweeps, reading
each block straight from the CSR values (a block row's entries are consecutive there; ``_row``). The
diagonal blocks are stored as the inverses of their Cholesky factors, so that every L_ii⁻ᵀ above is a
product. The chain is factorised first and the border rows after it, in a second loop over the stored
chain factors: the same operations in the same order, but two short loop bodies instead of one long
one, which the compiler keeps in registers and vectorizes (1.6× faster at N = 1000 with
:mod:`dersim.kernel_options`, bitwise the same factor). A diagonal ``shift`` is added to the diagonal
blocks as they are read, so that a caller's K + diag(d) needs no copy of K.

Positive definiteness is read from the pivots as LAPACK's ``dpotf2`` does: a pivot that is not > 0
(or NaN) anywhere stops the factorisation and the solve reports "not positive definite".
"""

from __future__ import annotations

import numpy as np
import warp as wp
from numpy.typing import NDArray

from dersim.kernel_options import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

#: Blocks stored per chain vertex: D (diagonal, then L_ii⁻¹), E = (i+1, i), F = (i+2, i), then one per
#: border vertex (b, i).
_CHAIN_SLOTS = 3


@wp.func
def _block(data: wp.array(dtype=wp.float64), rows: wp.vec4i) -> wp.mat44d:
    """The 4 × 4 block whose rows ``rows`` locate in the CSR values (see ``_row``)."""
    return wp.matrix_from_rows(_row(data, rows[0]), _row(data, rows[1]), _row(data, rows[2]),
                               _row(data, rows[3]))


@wp.func
def _row(data: wp.array(dtype=wp.float64), code: int) -> wp.vec4d:
    """One block row from ``code`` = 16 · (data position of its first entry) + (mask of the columns
    present, bit c for column c): the entries present are consecutive in the CSR values."""
    mask = code & 15
    j = code >> 4
    if mask == 15:
        return wp.vec4d(data[j], data[j + 1], data[j + 2], data[j + 3])
    out = wp.vec4d()
    for c in range(4):
        if (mask >> c) & 1 != 0:
            out[c] = data[j]
            j += 1
    return out


@wp.func
def _cholesky_inverse(a: wp.mat44d) -> wp.mat44d:
    """L⁻¹ for the lower Cholesky factor L of the symmetric 4 × 4 ``a`` (its lower triangle read);
    the zero matrix when a pivot is not > 0 (or NaN), i.e. ``a`` is not positive definite."""
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    d0 = a[0, 0]
    l00 = wp.sqrt(d0)
    l10 = a[1, 0] / l00
    l20 = a[2, 0] / l00
    l30 = a[3, 0] / l00
    d1 = a[1, 1] - l10 * l10
    l11 = wp.sqrt(d1)
    l21 = (a[2, 1] - l20 * l10) / l11
    l31 = (a[3, 1] - l30 * l10) / l11
    d2 = a[2, 2] - l20 * l20 - l21 * l21
    l22 = wp.sqrt(d2)
    l32 = (a[3, 2] - l30 * l20 - l31 * l21) / l22
    d3 = a[3, 3] - l30 * l30 - l31 * l31 - l32 * l32
    l33 = wp.sqrt(d3)
    if not (d0 > zero and d1 > zero and d2 > zero and d3 > zero):
        return wp.mat44d()
    m00 = one / l00
    m11 = one / l11
    m22 = one / l22
    m33 = one / l33
    m10 = -m11 * l10 * m00
    m21 = -m22 * l21 * m11
    m20 = -m22 * (l20 * m00 + l21 * m10)
    m32 = -m33 * l32 * m22
    m31 = -m33 * (l31 * m11 + l32 * m21)
    m30 = -m33 * (l30 * m00 + l31 * m10 + l32 * m20)
    return wp.mat44d(m00, zero, zero, zero,
                     m10, m11, zero, zero,
                     m20, m21, m22, zero,
                     m30, m31, m32, m33)


@wp.func
def _plus_diagonal(d: wp.mat44d, v: wp.vec4d) -> wp.mat44d:
    """d + diag(v)."""
    out = d
    for k in range(4):
        out[k, k] = d[k, k] + v[k]
    return out


@wp.func
def _padded(d: wp.mat44d) -> wp.mat44d:
    """The last vertex block of an open rod, whose θ does not exist: a 1 on the diagonal for it."""
    out = d
    out[3, 3] = wp.float64(1.0)
    return out


@wp.kernel(enable_backward=False)
def _factor_solve(data: wp.array(dtype=wp.float64), rows: wp.array(dtype=wp.vec4i), m: int, border: int,
                  pad: int, shift: wp.array(dtype=wp.vec4d), rhs: wp.array(dtype=wp.vec4d),
                  factor: wp.array(dtype=wp.mat44d), x: wp.array(dtype=wp.vec4d), info: wp.array(dtype=wp.int32)):
    """Factorise and solve (launch dim 1). ``m`` chain vertices, then ``border`` (0 or 2) border
    vertices; ``rows`` locates each block row in the CSR values (:meth:`BlockCholeskySolver.from_pattern`);
    ``pad`` (open rods): the last vertex has no θ, an identity entry stands in for it. ``shift``: added
    to the matrix's diagonal, per vertex block. ``info``: 0, or the 1-based vertex block whose pivot was
    not positive."""
    w = _CHAIN_SLOTS + border
    zero = wp.mat44d()
    e_prev = zero  # L_{i,i−1}
    f_prev = zero  # L_{i+1,i−1}
    f_prev2 = zero  # L_{i,i−2}
    y_prev = wp.vec4d()
    y_prev2 = wp.vec4d()
    info[0] = 0
    for i in range(m):  # the chain
        d = _plus_diagonal(_block(data, rows[w * i]), shift[i])
        if pad != 0 and i == m - 1:
            d = _padded(d)
        inv = _cholesky_inverse(d - e_prev @ wp.transpose(e_prev) - f_prev2 @ wp.transpose(f_prev2))
        if inv[0, 0] == wp.float64(0.0):
            info[0] = i + 1
            return
        inv_t = wp.transpose(inv)
        yi = inv @ (rhs[i] - e_prev @ y_prev - f_prev2 @ y_prev2)
        e = (_block(data, rows[w * i + 1]) - f_prev @ wp.transpose(e_prev)) @ inv_t
        f = _block(data, rows[w * i + 2]) @ inv_t
        factor[w * i] = inv
        factor[w * i + 1] = e
        factor[w * i + 2] = f
        x[i] = yi
        f_prev2 = f_prev
        f_prev = f
        e_prev = e
        y_prev2 = y_prev
        y_prev = yi
    if border == 2:  # the border rows along the chain, then the border's Schur complement
        c00 = _plus_diagonal(_block(data, rows[w * m]), shift[m])
        c10 = _block(data, rows[w * m + 1])
        c11 = _plus_diagonal(_block(data, rows[w * m + 2]), shift[m + 1])
        t0 = rhs[m]
        t1 = rhs[m + 1]
        g0_prev = zero  # L_{b,i−1}, L_{b,i−2} for the border vertices b = 0, 1
        g1_prev = zero
        g0_prev2 = zero
        g1_prev2 = zero
        e_prev = zero
        f_prev2 = zero
        for i in range(m):
            inv = factor[w * i]  # L_ii⁻¹; e_prev, f_prev2 as in the chain
            inv_t = wp.transpose(inv)
            g0 = (_block(data, rows[w * i + 3]) - g0_prev @ wp.transpose(e_prev)
                  - g0_prev2 @ wp.transpose(f_prev2)) @ inv_t
            g1 = (_block(data, rows[w * i + 4]) - g1_prev @ wp.transpose(e_prev)
                  - g1_prev2 @ wp.transpose(f_prev2)) @ inv_t
            factor[w * i + 3] = g0
            factor[w * i + 4] = g1
            c00 = c00 - g0 @ wp.transpose(g0)
            c10 = c10 - g1 @ wp.transpose(g0)
            c11 = c11 - g1 @ wp.transpose(g1)
            yi = x[i]
            t0 = t0 - g0 @ yi
            t1 = t1 - g1 @ yi
            g0_prev2 = g0_prev
            g1_prev2 = g1_prev
            g0_prev = g0
            g1_prev = g1
            if i >= 1:
                f_prev2 = factor[w * (i - 1) + 2]
            e_prev = factor[w * i + 1]
    x0 = wp.vec4d()
    x1 = wp.vec4d()
    if border == 2:
        inv0 = _cholesky_inverse(c00)
        if inv0[0, 0] == wp.float64(0.0):
            info[0] = m + 1
            return
        g10 = c10 @ wp.transpose(inv0)
        inv1 = _cholesky_inverse(c11 - g10 @ wp.transpose(g10))
        if inv1[0, 0] == wp.float64(0.0):
            info[0] = m + 2
            return
        y0 = inv0 @ t0
        y1 = inv1 @ (t1 - g10 @ y0)
        x1 = wp.transpose(inv1) @ y1
        x0 = wp.transpose(inv0) @ (y0 - wp.transpose(g10) @ x1)
        x[m] = x0
        x[m + 1] = x1
    x_next = wp.vec4d()
    x_next2 = wp.vec4d()
    for j in range(m):
        i = m - 1 - j
        r = x[i] - wp.transpose(factor[w * i + 1]) @ x_next - wp.transpose(factor[w * i + 2]) @ x_next2
        if border == 2:
            r = r - wp.transpose(factor[w * i + 3]) @ x0 - wp.transpose(factor[w * i + 4]) @ x1
        xi = wp.transpose(factor[w * i]) @ r
        x[i] = xi
        x_next2 = x_next
        x_next = xi


class BlockCholeskySolver:
    """Positive-definite solves on a rod's fixed CSR pattern by the block Cholesky of this module.

    Build with :meth:`from_pattern`, which returns None when the pattern does not have the block
    structure (see there). ``fallback``, when set, solves the indefinite systems of :meth:`solve`.
    """

    def __init__(self, rows: NDArray[np.int32], nnz: int, n: int, n_vertices: int, closed: bool) -> None:
        self.n = n
        self.n_vertices = n_vertices
        self.closed = closed
        self.fallback = None
        border = 2 if closed else 0
        m = n_vertices - border
        device = wp.get_device("cpu")
        self._data = wp.zeros(nnz, dtype=wp.float64, device=device)
        self._rhs = wp.zeros(n_vertices, dtype=wp.vec4d, device=device)
        self._shift = wp.zeros(n_vertices, dtype=wp.vec4d, device=device)
        self._x = wp.zeros(n_vertices, dtype=wp.vec4d, device=device)
        self._info = wp.zeros(1, dtype=wp.int32, device=device)
        args = [self._data, wp.array(rows.reshape(-1, 4), dtype=wp.vec4i, device=device), m, border,
                int(n < 4 * n_vertices), self._shift, self._rhs,
                wp.zeros(rows.shape[0] // 4, dtype=wp.mat44d, device=device), self._x, self._info]
        self._cmd = wp.launch(_factor_solve, dim=1, inputs=args, device=device, record_cmd=True)
        self._args = args  # the recorded launch holds the arrays' addresses
        self._bound = None  # the caller's array the launch reads, when it was bound (``_bind``)
        self._bound_values = None
        self._rhs_host = self._rhs.numpy().reshape(-1)[:n]
        self._shift_host = self._shift.numpy().reshape(-1)[:n]
        self._shifted = False
        self._x_host = self._x.numpy().reshape(-1)[:n]
        self._info_host = self._info.numpy()

    @classmethod
    def from_pattern(cls, indptr: NDArray[np.int32], indices: NDArray[np.int32], n: int, n_vertices: int,
                     closed: bool) -> "BlockCholeskySolver | None":
        """The solver for this structurally symmetric CSR pattern (column indices sorted within each
        row), or None where the block structure cannot hold it: the DoF count is not the interleaved
        layout's (4 per vertex, the open rod's last vertex 3), an entry couples vertices more than two
        apart along the chain (a self-contact pair, say), or the column indices are not sorted."""
        if n != (4 * n_vertices if closed else 4 * n_vertices - 1) or n_vertices < (3 if closed else 1):
            return None
        indptr = np.asarray(indptr, dtype=np.int64)
        rows = np.repeat(np.arange(n), np.diff(indptr))
        cols = np.asarray(indices, dtype=np.int64)
        vr, vc = rows // 4, cols // 4
        border = 2 if closed else 0
        m = n_vertices - border
        w = _CHAIN_SLOTS + border
        # block slots of the lower blocks, vertices ordered chain 0 … m − 1 then border (= their index)
        lower = vr >= vc
        gap = vr - vc
        slot = np.full(rows.size, -1, dtype=np.int64)
        chain = lower & (vr < m)
        if np.any(chain & (gap > 2)):
            return None
        slot[chain] = w * vc[chain] + gap[chain]
        to_chain = lower & (vr >= m) & (vc < m)
        slot[to_chain] = w * vc[to_chain] + _CHAIN_SLOTS + (vr[to_chain] - m)
        in_border = lower & (vc >= m)
        slot[in_border] = w * m + (vr[in_border] - m) + (vc[in_border] - m)  # (0,0) → 0, (1,0) → 1, (1,1) → 2
        n_slots = w * m + (3 if closed else 0)
        # each block row: the data position of its first entry and the mask of its columns present,
        # which are consecutive in the CSR values when the column indices are sorted within each row
        keep = slot >= 0
        key = 4 * slot[keep] + rows[keep] % 4
        pos = np.nonzero(keep)[0]
        start = np.full(4 * n_slots, np.iinfo(np.int64).max)
        np.minimum.at(start, key, pos)
        mask = np.zeros(4 * n_slots, dtype=np.int64)
        np.bitwise_or.at(mask, key, 1 << (cols[keep] % 4))
        rank = np.array([bin(k & ((1 << c) - 1)).count("1") for k in range(16) for c in range(4)])
        if not np.array_equal(pos, start[key] + rank[4 * mask[key] + cols[keep] % 4]):
            return None  # unsorted column indices
        code = np.where(mask == 0, 0, 16 * np.where(mask == 0, 0, start) + mask)
        if code.max(initial=0) > np.iinfo(np.int32).max:
            return None
        return cls(code.astype(np.int32), rows.size, n, n_vertices, closed)

    def solve_pd(self, data: NDArray[np.float64], rhs: NDArray[np.float64],
                 diagonal: NDArray[np.float64] | None = None) -> NDArray[np.float64] | None:
        """Solve A x = rhs for the CSR values ``data``, plus ``diagonal`` (n,) on the diagonal when given
        (added as the blocks are read: ``data`` is left as it is, and no copy of it is made); None when
        A is not positive definite."""
        if data is not self._bound:
            self._bind(data)
        if diagonal is not None:
            np.copyto(self._shift_host, diagonal)
            self._shifted = True
        elif self._shifted:
            self._shift_host.fill(0.0)
            self._shifted = False
        np.copyto(self._rhs_host, rhs)
        self._cmd.launch()
        if self._info_host[0] != 0:
            return None
        return self._x_host.copy()

    def _bind(self, data: NDArray[np.float64]) -> None:
        """Point the recorded launch at ``data``'s memory (kept alive here), so that the stepper's one
        reused Newton-matrix buffer is read in place (a copy costs ≈ 0.3 ns a value, 20–50 µs at
        N = 1000); a new array each call (a shifted matrix) pays the wrap instead, about the same. Values
        that are not a contiguous float64 array are converted, and that copy is bound for this call
        only."""
        values = np.ascontiguousarray(data, dtype=np.float64)
        nnz = self._args[0].shape[0]
        if values.shape != (nnz,):
            raise ValueError(f"CSR values: expected {nnz} of them, got an array of shape {np.shape(data)}")
        self._cmd.set_param_at_index(0, wp.array(values, dtype=wp.float64, copy=False, device="cpu"))
        self._bound = data if values is data else None
        self._bound_values = values

    def solve(self, data: NDArray[np.float64], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
        """Solve A x = rhs: the block Cholesky, or ``fallback`` (an LU) when A is indefinite."""
        x = self.solve_pd(data, rhs)
        if x is None:
            if self.fallback is None:
                raise np.linalg.LinAlgError("the matrix is not positive definite and no fallback is set")
            return self.fallback.solve(data, rhs)
        return x
