"""Gauss–Legendre collocation for two-point boundary value problems, with a sparse analytic Jacobian.

A problem y′ = f(s, y, z; p) on [0, l] with extra unknowns z (such as Healey–Mehta's μ) and boundary
conditions g(y(0), y(l), z; p) = 0 (n + n_z equations) is discretized on a mesh 0 = t_0 < … < t_N = l by
collocation at the m Gauss–Legendre points of every interval (the m-stage Gauss Runge–Kutta form, order
2m at the mesh points): with h_j = t_{j+1} − t_j, stage values Y_jk and f_jk = f(t_j + c_k h_j, Y_jk),

    Y_jk − y_j − h_j Σ_l A_kl f_jl = 0,        y_{j+1} − y_j − h_j Σ_k b_k f_jk = 0.

The unknown vector is [y_0, Y_0·, y_1, Y_1·, …, y_N, z]. Newton solves with ``factorize``: the analytic
per-point Jacobians df/dy, df/dz build the stage blocks, which are condensed interval by interval, and
only the Schur complement on the mesh values is factorized (``statics.condensed``). ``jacobian`` assembles
the same matrix uncondensed, as one sparse matrix (the reference the condensed solve is checked against).
Parameter derivatives (one column per continuation parameter) are central differences of the residual;
for the closed rod the residual is linear in its parameters, so they are exact to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from statics.condensed import CondensedLU, perm_parity


def gauss_legendre_tableau(m: int) -> tuple[NDArray, NDArray, NDArray]:
    """Nodes c (m,), weights b (m,) and the collocation matrix A (m, m) of the m-stage Gauss method."""
    x, w = np.polynomial.legendre.leggauss(m)
    c = 0.5 * (x + 1.0)
    b = 0.5 * w
    # A_kl = ∫_0^{c_k} L_l(t) dt with L_l the Lagrange basis on the nodes c.
    A = np.empty((m, m))
    for l in range(m):
        coef = np.poly1d([1.0])
        for j in range(m):
            if j != l:
                coef = coef * np.poly1d([1.0, -c[j]]) / (c[l] - c[j])
        integ = coef.integ()
        A[:, l] = integ(c) - integ(0.0)
    return c, b, A


class BVP(Protocol):
    """What the collocation needs from a problem. Arrays: s (P,), Y (P, n), z (n_z,), p (n_p,)."""

    n: int
    n_z: int
    param_names: tuple[str, ...]

    def prepare(self, s: NDArray) -> object: ...

    def rhs(self, s: NDArray, Y: NDArray, z: NDArray, p: NDArray, aux: object) -> NDArray: ...

    def rhs_jac(self, s: NDArray, Y: NDArray, z: NDArray, p: NDArray, aux: object
                ) -> tuple[NDArray, NDArray]: ...

    def bc(self, ya: NDArray, yb: NDArray, z: NDArray, p: NDArray) -> NDArray: ...

    def bc_jac(self, ya: NDArray, yb: NDArray, z: NDArray, p: NDArray
               ) -> tuple[NDArray, NDArray, NDArray]: ...


@dataclass
class Mesh:
    """Mesh points t (N+1,), collocation degree m, and the derived stage abscissae."""

    t: NDArray
    m: int = 4
    c: NDArray = field(init=False, repr=False)
    b: NDArray = field(init=False, repr=False)
    A: NDArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        if np.any(np.diff(self.t) <= 0):
            raise ValueError("mesh points must increase strictly")
        self.c, self.b, self.A = gauss_legendre_tableau(self.m)

    @property
    def N(self) -> int:
        return self.t.size - 1

    @property
    def h(self) -> NDArray:
        return np.diff(self.t)

    @property
    def stage_s(self) -> NDArray:
        """(N, m) arclength of every collocation point."""
        return self.t[:-1, None] + self.h[:, None] * self.c[None, :]

    def doubled(self) -> "Mesh":
        """Every interval halved."""
        mid = 0.5 * (self.t[:-1] + self.t[1:])
        t = np.empty(2 * self.N + 1)
        t[0::2] = self.t
        t[1::2] = mid
        return Mesh(t, self.m)


def graded_mesh(length: float, features: list[float], h_max: float, h_min: float, ratio: float = 1.15,
                core: float = 0.0, m: int = 4, periodic: bool = True) -> Mesh:
    """A mesh with spacing h_min within ``core`` of each feature, growing by ``ratio`` per interval up
    to h_max; features are crease centres (distance measured around the ring when ``periodic``)."""
    feats = np.asarray(features, dtype=float)

    def spacing(s: float) -> float:
        if feats.size == 0:
            return h_max
        d = np.abs(s - feats)
        if periodic:
            d = np.minimum(d, length - d)
        dist = max(float(d.min()) - core, 0.0)
        # geometric growth: after k intervals the spacing is h_min ratio^k and the distance covered
        # h_min (ratio^k − 1)/(ratio − 1), hence h(dist) = h_min + (ratio − 1) dist.
        return min(h_max, h_min + (ratio - 1.0) * dist)

    pts = [0.0]
    while pts[-1] < length:
        s = pts[-1]
        h = spacing(s)
        h = min(h, spacing(min(s + h, length)))  # do not step over a finer region
        pts.append(s + h)
    t = np.array(pts)
    if t.size > 2 and (t[-1] - length) > 0.5 * (t[-1] - t[-2]):
        t = t[:-1]
    t = t * (length / t[-1])
    return Mesh(t, m)


def dihedral_mesh(length: float, n: int, h_max: float, h_min: float, ratio: float = 1.15, core: float = 0.0,
                  m: int = 4) -> Mesh:
    """A mesh of the ring [0, length] with n creases at (j + ½) length/n that the dihedral group D_n maps
    onto itself: every facet cell [j L, (j + 1) L] (L = length/n, from one facet middle to the next, its
    crease in the middle) is meshed alike and mirror-symmetric about its crease, so the mesh is invariant
    under s → s + L and s → −s (mod length), up to round-off. The crease centres are mesh points; the half
    cell has ``graded_mesh``'s spacing from the crease (h_min within ``core``, growing by ``ratio`` to
    h_max), its last interval shrunk to fit rather than dropped, so no interval is longer than that spacing.
    With Gauss collocation (nodes symmetric in every interval) the discrete problem then has the
    continuum's D_n symmetry exactly, and mode pairs forced by it are degenerate to round-off."""
    if n < 1:
        raise ValueError(f"dihedral_mesh: n = {n}, needs at least one crease")
    cell = length / n
    d = [0.0]  # distance from the crease
    while d[-1] < 0.5 * cell:
        d.append(d[-1] + min(h_max, h_min + (ratio - 1.0) * max(d[-1] - core, 0.0)))
    d = np.array(d) * (0.5 * cell / d[-1])
    d[-1] = 0.5 * cell
    one = np.concatenate([0.5 * cell - d[:0:-1], 0.5 * cell + d[:-1]])  # [0, L) with the crease at L/2
    t = np.concatenate([j * cell + one for j in range(n)] + [np.array([length])])
    return Mesh(t, m)


class Collocation:
    """The discretized problem on one mesh: residual, sparse Jacobian, Newton, and interpolation."""

    def __init__(self, problem: BVP, mesh: Mesh):
        self.problem = problem
        self.mesh = mesh
        n, m, N = problem.n, mesh.m, mesh.N
        self.n, self.m, self.N, self.n_z = n, m, N, problem.n_z
        self.block = (m + 1) * n
        self.size = N * self.block + n + problem.n_z
        self.s_stage = mesh.stage_s
        self.aux = problem.prepare(self.s_stage.ravel())
        self._pattern()

    # ---- layout -------------------------------------------------------------------------------
    def split(self, X: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """y (N+1, n) at mesh points, Y (N, m, n) stage values, z (n_z,)."""
        n, m, N = self.n, self.m, self.N
        body = X[:N * self.block].reshape(N, m + 1, n)
        y = np.empty((N + 1, n))
        y[:N] = body[:, 0]
        y[N] = X[N * self.block:N * self.block + n]
        return y, body[:, 1:], X[N * self.block + n:]

    def join(self, y: NDArray, Y: NDArray, z: NDArray) -> NDArray:
        n, m, N = self.n, self.m, self.N
        body = np.empty((N, m + 1, n))
        body[:, 0] = y[:N]
        body[:, 1:] = Y
        return np.concatenate([body.ravel(), y[N], np.atleast_1d(z)])

    def from_function(self, fun, z: NDArray) -> NDArray:
        """Unknown vector with y = fun(s) (s (P,) → (P, n)) at mesh and stage points."""
        y = fun(self.mesh.t)
        Y = fun(self.s_stage.ravel()).reshape(self.N, self.m, self.n)
        return self.join(y, Y, z)

    def _pattern(self) -> None:
        n, m, N, nz, B = self.n, self.m, self.N, self.n_z, self.block
        j = np.arange(N)
        ii = np.arange(n)
        # stage rows: row(j,k,i) = j B + (k+1)... we order rows like columns: interval j owns rows
        # [j B, (j+1) B): first n rows continuity (y_{j+1} equation), then m n stage rows.
        col_y = lambda jj: jj * B  # start of y_j
        col_Y = lambda jj, k: jj * B + (k + 1) * n
        col_z = N * B + n
        rows, cols = [], []
        # stage equations: d/dY_jl (n×n each, dense over l), d/dy_j (−I), d/dz
        for k in range(m):
            r0 = j[:, None, None] * B + n + k * n + ii[None, :, None]
            for l in range(m):
                c0 = col_Y(j, l)[:, None, None] + ii[None, None, :]
                rows.append(np.broadcast_to(r0, (N, n, n)).ravel())
                cols.append(np.broadcast_to(c0, (N, n, n)).ravel())
            rows.append(np.broadcast_to(r0[:, :, 0], (N, n)).ravel())
            cols.append((col_y(j)[:, None] + ii[None, :]).ravel())
            if nz:
                rows.append(np.broadcast_to(r0, (N, n, nz)).ravel())
                cols.append(np.broadcast_to(col_z + np.arange(nz)[None, None, :], (N, n, nz)).ravel())
        # continuity: rows j B + i; d/dy_{j+1} (+I), d/dy_j (−I), d/dY_jk (dense), d/dz
        rc = j[:, None] * B + ii[None, :]
        rows += [rc.ravel(), rc.ravel()]
        cols += [(col_y(j + 1)[:, None] + ii[None, :]).ravel(), (col_y(j)[:, None] + ii[None, :]).ravel()]
        for k in range(m):
            rows.append(np.broadcast_to(rc[:, :, None], (N, n, n)).ravel())
            cols.append(np.broadcast_to(col_Y(j, k)[:, None, None] + ii[None, None, :], (N, n, n)).ravel())
        if nz:
            rows.append(np.broadcast_to(rc[:, :, None], (N, n, nz)).ravel())
            cols.append(np.broadcast_to(col_z + np.arange(nz)[None, None, :], (N, n, nz)).ravel())
        # boundary rows: last n + nz rows; columns y_0, y_N, z
        nb = n + nz
        rb = N * B + np.arange(nb)
        rows += [np.repeat(rb, n), np.repeat(rb, n)]
        cols += [np.tile(ii, nb), np.tile(N * B + ii, nb)]
        if nz:
            rows.append(np.repeat(rb, nz))
            cols.append(np.tile(col_z + np.arange(nz), nb))
        rows = np.concatenate(rows)
        cols = np.concatenate(cols)
        # the pattern has no duplicates: precompute the COO → CSC permutation once
        order = np.lexsort((rows, cols))
        self._csc_order = order
        self._csc_indices = rows[order].astype(np.int32)
        self._csc_indptr = np.searchsorted(cols[order], np.arange(self.size + 1)).astype(np.int32)

    # ---- residual and Jacobian ----------------------------------------------------------------
    def _f(self, Y: NDArray, z: NDArray, p: NDArray) -> NDArray:
        P = self.N * self.m
        return self.problem.rhs(self.s_stage.ravel(), Y.reshape(P, self.n), z, p, self.aux
                                ).reshape(self.N, self.m, self.n)

    def residual(self, X: NDArray, p: NDArray) -> NDArray:
        y, Y, z = self.split(X)
        h = self.mesh.h
        f = self._f(Y, z, p)
        stage = Y - y[:-1, None, :] - h[:, None, None] * np.einsum("kl,jli->jki", self.mesh.A, f)
        cont = y[1:] - y[:-1] - h[:, None] * np.einsum("k,jki->ji", self.mesh.b, f)
        body = np.concatenate([cont[:, None, :], stage], axis=1).ravel()
        bc = self.problem.bc(y[0], y[-1], z, p)
        return np.concatenate([body, bc])

    def jacobian(self, X: NDArray, p: NDArray) -> sp.csc_matrix:
        n, m, N, nz = self.n, self.m, self.N, self.n_z
        y, Y, z = self.split(X)
        h = self.mesh.h
        P = N * m
        J, Jz = self.problem.rhs_jac(self.s_stage.ravel(), Y.reshape(P, n), z, p, self.aux)
        J = J.reshape(N, m, n, n)
        Jz = Jz.reshape(N, m, n, nz)
        A, b = self.mesh.A, self.mesh.b
        eye = np.eye(n)
        vals = []
        for k in range(m):
            for l in range(m):
                blk = (k == l) * eye[None] - h[:, None, None] * A[k, l] * J[:, l]
                vals.append(blk.ravel())
            vals.append(-np.ones(N * n))
            if nz:
                vals.append((-h[:, None, None] * np.einsum("l,jlis->jis", A[k], Jz)).ravel())
        vals += [np.ones(N * n), -np.ones(N * n)]
        for k in range(m):
            vals.append((-h[:, None, None] * b[k] * J[:, k]).ravel())
        if nz:
            vals.append((-h[:, None, None] * np.einsum("l,jlis->jis", b, Jz)).ravel())
        Ba, Bb, Bz = self.problem.bc_jac(y[0], y[-1], z, p)
        vals += [Ba.ravel(), Bb.ravel()]
        if nz:
            vals.append(Bz.ravel())
        data = np.concatenate(vals)[self._csc_order]
        return sp.csc_matrix((data, self._csc_indices, self._csc_indptr), shape=(self.size, self.size))

    def param_derivative(self, X: NDArray, p: NDArray, k: int, rel: float = 1e-6) -> NDArray:
        """∂G/∂p_k by central differences."""
        dp = rel * max(1.0, abs(p[k]))
        pp, pm = p.copy(), p.copy()
        pp[k] += dp
        pm[k] -= dp
        return (self.residual(X, pp) - self.residual(X, pm)) / (2.0 * dp)

    def factorize(self, X: NDArray, p: NDArray, border: tuple[NDArray, NDArray, float] | None = None,
                  rhs: NDArray | None = None) -> CondensedLU:
        """Factors of the Jacobian at (X, p), bordered by (column, row, corner) if given; ``rhs`` is
        solved with the factorization (``.x``)."""
        return CondensedLU(self, X, p, border, rhs)

    def newton(self, X: NDArray, p: NDArray, tol: float = 1e-10, max_iter: int = 30
               ) -> tuple[NDArray, bool, int]:
        """Newton at fixed parameters; returns (X, converged, iterations)."""
        X = X.copy()
        for it in range(1, max_iter + 1):
            r = self.residual(X, p)
            dX = self.factorize(X, p, rhs=-r).x
            X += dX
            if not np.all(np.isfinite(X)):
                return X, False, it
            if np.max(np.abs(dX)) < tol * (1.0 + np.max(np.abs(X))) and np.max(np.abs(r)) < 1e-6:
                r = self.residual(X, p)
                return X, bool(np.max(np.abs(r)) < 1e-8), it
        return X, False, max_iter

    # ---- evaluation --------------------------------------------------------------------------
    def evaluate(self, X: NDArray, s: NDArray) -> NDArray:
        """The collocation polynomial (degree m through y_j and the m stages) at arclengths s."""
        y, Y, _ = self.split(X)
        s = np.clip(np.asarray(s, dtype=float), self.mesh.t[0], self.mesh.t[-1])
        j = np.clip(np.searchsorted(self.mesh.t, s, side="right") - 1, 0, self.N - 1)
        x = (s - self.mesh.t[j]) / self.mesh.h[j]
        nodes = np.concatenate([[0.0], self.mesh.c])
        vals = np.concatenate([y[:-1, None, :], Y], axis=1)[j]  # (P, m+1, n)
        L = np.ones((s.size, nodes.size))
        for a in range(nodes.size):
            for q in range(nodes.size):
                if q != a:
                    L[:, a] *= (x - nodes[q]) / (nodes[a] - nodes[q])
        return np.einsum("pa,pai->pi", L, vals)

    def quadrature(self, values: NDArray) -> float:
        """∫ g ds for g given at the stage points (N, m) by the Gauss rule of the mesh."""
        return float(np.sum(self.mesh.h[:, None] * self.mesh.b[None, :] * values))

    def stage_values(self, X: NDArray) -> tuple[NDArray, NDArray]:
        """(s (P,), Y (P, n)) at all collocation points."""
        _, Y, _ = self.split(X)
        return self.s_stage.ravel(), Y.reshape(-1, self.n)


def lu_det_sign(lu) -> tuple[float, float]:
    """(sign, log|det|) of a matrix from its SuperLU factors (L unit lower, U upper, permutations)."""
    diag = lu.U.diagonal()
    sign = float(np.prod(np.sign(diag))) * perm_parity(lu.perm_r) * perm_parity(lu.perm_c)
    return sign, float(np.sum(np.log(np.abs(diag))))


def transfer(src: Collocation, X: NDArray, dst: Collocation) -> NDArray:
    """X of ``src`` interpolated (collocation polynomials) onto the mesh of ``dst``."""
    _, _, z = src.split(X)
    return dst.from_function(lambda s: src.evaluate(X, s), z)
