"""Sparse direct solves of the Newton systems, reusing everything the fixed pattern allows.

The Newton matrix of a rod has a fixed sparsity pattern: with the interleaved DoF layout an open rod's
matrix is banded (half-bandwidth 10) and a closed rod's is banded up to its wrap-around corner. The
``BandedSolver`` computes once a symmetric permutation that folds the ring (0, N−1, 1, N−2, …) so that
the corner disappears, the band width of the permuted matrix, and the map from each CSR entry to its slot
in LAPACK's band storage; each solve is then one gather and one banded factorisation (Cholesky when the
matrix is positive definite, LU with partial pivoting otherwise). ``SuperLUSolver`` is the general
fallback (SciPy's SuperLU), used for patterns that are not narrow bands. Where the pattern couples only
vertices at most two apart along the rod (every elastic term), ``make_solver`` picks the compiled block
Cholesky of :mod:`dersim.block_cholesky` instead, with the banded LU behind it for indefinite matrices.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray
from scipy.linalg.lapack import dpbsv as _dpbsv
from threadpoolctl import threadpool_limits

from dersim.block_cholesky import BlockCholeskySolver

# The band solves are far too small to gain from BLAS threads, and on a loaded machine a threaded
# OpenBLAS spins: limit it to one thread for the whole process.
threadpool_limits(limits=1, user_api="blas")


def fold_permutation(n_vertices: int, n_dof: int) -> NDArray[np.int64]:
    """DoF permutation that orders vertices 0, N−1, 1, N−2, … (each vertex's 4 DoFs kept together)."""
    order = []
    lo, hi = 0, n_vertices - 1
    while lo <= hi:
        order.append(lo)
        if hi != lo:
            order.append(hi)
        lo += 1
        hi -= 1
    perm = np.concatenate([np.arange(4 * v, 4 * v + 4) for v in order])
    return perm[perm < n_dof]


class BandedSolver:
    """Banded LAPACK solve for a fixed symmetric CSR pattern under a fixed permutation."""

    def __init__(self, indptr: NDArray[np.int32], indices: NDArray[np.int32], n: int,
                 perm: NDArray[np.int64]) -> None:
        self.n = n
        self.perm = perm
        inverse = np.empty_like(perm)
        inverse[perm] = np.arange(n)
        rows = np.repeat(np.arange(n), np.diff(indptr))
        prow, pcol = inverse[rows], inverse[indices]
        self.bandwidth = int(np.max(np.abs(prow - pcol)))
        k = self.bandwidth
        # The lower triangle's band (ab[i − j, j] = A[i, j]): LAPACK's unblocked band Cholesky then
        # updates with contiguous columns (the upper form's rank-1 updates stride by the band width, about
        # 2× slower at k = 19). Fortran order, as LAPACK reads it (a C-ordered array would be transposed
        # into a temporary on every call), and the scatter sorted by destination so it writes in order.
        lower = prow >= pcol
        flat = (prow - pcol) + (k + 1) * pcol
        order = np.argsort(flat[lower], kind="stable")
        self._lower_src = np.nonzero(lower)[0][order]
        self._lower_dst = flat[lower][order]
        self._full_dst = (k + prow - pcol, pcol)
        self._sym = np.zeros((k + 1, n), order="F")
        self._sym_flat = self._sym.reshape(-1, order="F")  # a view: same memory
        self._gen = np.zeros((2 * k + 1, n))

    def solve_pd(self, data: NDArray[np.float64], rhs: NDArray[np.float64],
                 diagonal: NDArray[np.float64] | None = None) -> NDArray[np.float64] | None:
        """Solve A x = rhs by banded Cholesky, A the CSR values ``data`` plus ``diagonal`` (n,) on the
        diagonal when given (added in the band, ``data`` unchanged); None when A is not positive
        definite."""
        self._sym_flat.fill(0.0)
        self._sym_flat[self._lower_dst] = data[self._lower_src]
        if diagonal is not None:
            self._sym[0] += diagonal[self.perm]  # the band's row 0 is the (permuted) diagonal
        _, x, info = _dpbsv(self._sym, rhs[self.perm], lower=1, overwrite_ab=1, overwrite_b=1)
        if info != 0:
            return None
        out = np.empty_like(x)
        out[self.perm] = x
        return out

    def solve(self, data: NDArray[np.float64], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
        """Solve A x = rhs for the CSR values ``data``: Cholesky, or banded LU when A is indefinite."""
        x = self.solve_pd(data, rhs)
        if x is not None:
            return x
        k = self.bandwidth
        self._gen[self._full_dst] = data
        x = sla.solve_banded((k, k), self._gen, rhs[self.perm], check_finite=False)
        out = np.empty_like(x)
        out[self.perm] = x
        return out


class SuperLUSolver:
    """SciPy's SuperLU on the fixed pattern, for matrices that are not narrow bands."""

    def __init__(self, indptr: NDArray[np.int32], indices: NDArray[np.int32], n: int) -> None:
        self.indptr, self.indices, self.n = indptr, indices, n

    def solve(self, data: NDArray[np.float64], rhs: NDArray[np.float64],
              diagonal: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Solve A x = rhs, A the CSR values ``data`` plus ``diagonal`` on the diagonal when given."""
        A = sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))
        if diagonal is not None:
            A = (A + sp.diags(diagonal)).tocsc()
        return spla.splu(A, permc_spec="MMD_AT_PLUS_A").solve(rhs)

    def solve_pd(self, data: NDArray[np.float64], rhs: NDArray[np.float64],
                 diagonal: NDArray[np.float64] | None = None) -> NDArray[np.float64] | None:
        """SuperLU has no definiteness test: the LU solution, left to the caller's descent check."""
        return self.solve(data, rhs, diagonal)


def make_solver(indptr: NDArray[np.int32], indices: NDArray[np.int32], n: int, n_vertices: int,
                closed: bool, kind: str = "auto") -> BlockCholeskySolver | BandedSolver | SuperLUSolver:
    """The solver for this pattern: ``kind`` "auto" takes the block Cholesky where the pattern has its
    block structure (``BlockCholeskySolver.from_pattern``), else the banded solver when the (folded, for
    closed rods) band is narrow, else SuperLU; "block", "banded", "superlu" ask for one ("block" where
    the pattern allows it, else as "auto").

    ``indptr``/``indices`` describe a structurally symmetric CSR pattern, column indices sorted.
    """
    if kind == "superlu":
        return SuperLUSolver(indptr, indices, n)
    perm = fold_permutation(n_vertices, n) if closed else np.arange(n)
    banded = BandedSolver(indptr, indices, n, perm)
    if kind in ("auto", "block"):
        block = BlockCholeskySolver.from_pattern(indptr, indices, n, n_vertices, closed)
        if block is not None:
            block.fallback = banded
            return block
    if kind == "banded" or banded.bandwidth <= 64:
        return banded
    return SuperLUSolver(indptr, indices, n)
