"""What contact adds to the rod system's solve and line search (built only when a scene lists
``contact`` or ``plane``).

The solve: rod–rod pairs couple DoFs far apart along the rod, which the block or banded factorisation of
the fixed pattern cannot hold. While no pair is active the system's solver is used unchanged; with active
pairs the Newton matrix is the fixed-pattern matrix plus the pairs' PSD 12 × 12 blocks, factorised by
SuperLU with a symmetric fill-reducing ordering and diagonal pivots only, so that U's diagonal is the
D of A = L D Lᵀ and positive definiteness is read from its signs (Sylvester's law of inertia), as the
fixed-pattern Cholesky reports it. Prescribed DoFs arrive as identity rows and columns of the fixed-pattern
matrix (``ImplicitStepper._descent_direction``); the pair blocks are left out of those rows and columns,
so they stay eliminated.

The line search: :meth:`ContactCoupling.step_bound` is the smallest CCD bound of the contact effects.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from dersim.errors import InitialStateError


class ContactCoupling:
    """The contact effects among ``effects`` and the solve with their pair Hessians."""

    def __init__(self, effects: list, n_dof: int, indptr: NDArray[np.int32], indices: NDArray[np.int32],
                 diagonal_index: NDArray[np.int64]) -> None:
        self.pair_terms = [e for e in effects if hasattr(e, "pair_hessian")]
        self.bounded = [e for e in effects if hasattr(e, "step_bound")]
        self.n = n_dof
        self.indptr, self.indices, self.diagonal_index = indptr, indices, diagonal_index
        self.sparse_solves = 0

    def check_open(self, evaluate, q: NDArray[np.float64]) -> None:
        """Raise ``InitialStateError`` (a ValueError) when a contact gap is not positive at q
        (``evaluate``: the system's)."""
        evaluate(q, False)
        for e in self.bounded:
            gap = e.min_gap(q)
            if not gap > 0.0:
                raise InitialStateError(f"effects.enabled = {e.name}: the initial state overlaps (smallest gap "
                                 f"{gap:.3g}; capsules of diameter t = {e.params.thickness:g} must not "
                                 "touch, nor the plane)")

    def step_bound(self, q: NDArray[np.float64], dq: NDArray[np.float64]) -> float:
        """The largest fraction ≤ 1 of the step dq from q that no contact effect's CCD forbids."""
        return min([1.0] + [e.step_bound(q, dq) for e in self.bounded])

    def _pairs(self, exact: bool):
        parts = [h for h in (e.pair_hessian(exact) for e in self.pair_terms) if h is not None]
        if not parts:
            return None
        return tuple(np.concatenate(k) for k in zip(*parts))

    def _identity_rows(self, data: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Rows of the fixed-pattern matrix that are eliminated (diagonal 1, nothing else)."""
        diag = data[self.diagonal_index]  # every row holds its diagonal, so no row is empty
        off = np.add.reduceat(np.abs(data), self.indptr[:-1]) - np.abs(diag)
        return (diag == 1.0) & (off == 0.0)

    def solve_pd(self, solver, data: NDArray[np.float64], rhs: NDArray[np.float64],
                 diagonal: NDArray[np.float64] | None = None) -> NDArray[np.float64] | None:
        """Solve (A + Σ pair blocks) x = rhs, A the fixed-pattern matrix ``data`` plus ``diagonal`` on
        its diagonal when given; None when the sum is not positive definite. ``solver``: the system's
        fixed-pattern solver, used when no pair is active.

        The exact pair Hessians are tried first (Newton's quadratic convergence where the whole matrix
        is positive definite, which the barrier's convexity in the gap makes the usual case); where
        their sum is indefinite, the per-pair PSD projection (IPC's), which only adds positive
        semidefinite blocks to A."""
        exact = self._pairs(exact=True)
        if exact is None:
            return solver.solve_pd(data, rhs, diagonal)
        if diagonal is not None:
            data = data.copy()
            data[self.diagonal_index] += diagonal
        fixed = self._identity_rows(data)
        base = sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))
        for rows, cols, vals in (exact, self._pairs(exact=False)):
            keep = ~(fixed[rows] | fixed[cols])
            A = base + sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(self.n, self.n))
            self.sparse_solves += 1
            x = self._factor_solve(A, rhs)
            if x is not None:
                return x
        return None

    @staticmethod
    def _factor_solve(A: sp.csr_matrix, rhs: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """SuperLU with diagonal pivots under a symmetric ordering; None unless positive definite."""
        try:
            lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError:  # exactly singular
            return None
        if not (np.array_equal(lu.perm_r, lu.perm_c) and np.all(lu.U.diagonal() > 0.0)):
            return None  # a row pivot (no inertia to read) or a non-positive pivot
        return lu.solve(rhs)
