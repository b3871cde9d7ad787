"""The compiled block Cholesky (dersim/block_cholesky.py) against dense LAPACK on matrices with a rod's
pattern, its definiteness test, the solver choice from the pattern, and whole trajectories against the
banded LAPACK solver it replaces."""

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from dersim.block_cholesky import BlockCholeskySolver
from dersim.linsolve import BandedSolver, SuperLUSolver, make_solver
from dersim.simulation import Simulation
from step_reference import STEPS, cases


def rod_matrix(n_vertices: int, closed: bool, rng: np.random.Generator, stretch: float = 1.0) -> np.ndarray:
    """A random SPD matrix with a discrete rod's pattern (interleaved x_v, θ_v; the open rod's last
    vertex has no θ): a random rank-3 PSD block on every bend/twist stencil (vertices v − 1, v, v + 1,
    edges v − 1, v), ``stretch`` × a rank-1 block on every edge's two positions, a positive diagonal."""
    n = 4 * n_vertices if closed else 4 * n_vertices - 1
    A = np.zeros((n, n))
    stencils = range(n_vertices) if closed else range(1, n_vertices - 1)
    for s in stencils:
        vs = [(s + k) % n_vertices for k in (-1, 0, 1)]
        dofs = [4 * v + k for v in vs for k in range(3)] + [4 * vs[0] + 3, 4 * vs[1] + 3]
        B = rng.standard_normal((len(dofs), 3))
        A[np.ix_(dofs, dofs)] += B @ B.T
    for e in range(n_vertices if closed else n_vertices - 1):
        dofs = [4 * e + k for k in range(3)] + [4 * ((e + 1) % n_vertices) + k for k in range(3)]
        t = rng.standard_normal(6)
        A[np.ix_(dofs, dofs)] += stretch * np.outer(t, t)
    return A + np.diag(rng.uniform(0.1, 1.0, n))


def csr(A: np.ndarray) -> sp.csr_matrix:
    M = sp.csr_matrix(A)
    M.sort_indices()
    return M


def block_solver(M: sp.csr_matrix, n_vertices: int, closed: bool) -> BlockCholeskySolver:
    solver = BlockCholeskySolver.from_pattern(M.indptr, M.indices, M.shape[0], n_vertices, closed)
    assert solver is not None
    return solver


@pytest.mark.parametrize("closed", [True, False], ids=["closed", "open"])
@pytest.mark.parametrize("n_vertices", [3, 4, 5, 50])
def test_solves_like_dense_lapack(n_vertices: int, closed: bool) -> None:
    rng = np.random.default_rng(n_vertices + 100 * closed)
    A = rod_matrix(n_vertices, closed, rng)
    M = csr(A)
    solver = block_solver(M, n_vertices, closed)
    for _ in range(2):  # the second solve reuses the bound values
        b = rng.standard_normal(A.shape[0])
        x = solver.solve_pd(M.data, b)
        ref = sla.solve(A, b, assume_a="pos")
        assert np.max(np.abs(x - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("closed", [True, False], ids=["closed", "open"])
def test_ill_conditioned_stretch_over_bend(closed: bool) -> None:
    """Stretch 10⁶ × bend, as in a rod with EA/B ≈ 10⁶: the backward error stays at round-off and the
    solution agrees with dense LAPACK's to the conditioning (both are backward stable)."""
    rng = np.random.default_rng(7)
    A = rod_matrix(50, closed, rng, stretch=1e6)
    M = csr(A)
    b = rng.standard_normal(A.shape[0])
    x = block_solver(M, 50, closed).solve_pd(M.data, b)
    ref = sla.solve(A, b, assume_a="pos")
    norm = np.max(np.abs(A).sum(axis=1))
    assert np.max(np.abs(A @ x - b)) <= 1e-14 * norm * np.max(np.abs(x))
    cond = np.linalg.cond(A)
    assert cond > 1e6
    assert np.max(np.abs(x - ref)) <= 10.0 * cond * np.finfo(float).eps * np.max(np.abs(ref))


@pytest.mark.parametrize("closed", [True, False], ids=["closed", "open"])
@pytest.mark.parametrize("where", [0, 25, 48, 49])
def test_indefinite_is_reported_and_solve_falls_back(closed: bool, where: int) -> None:
    """A negative eigenvalue anywhere (the chain's start, middle, the closed rod's border vertices):
    ``solve_pd`` says None, like dpbsv's info ≠ 0; ``solve`` is the fallback's LU solution."""
    rng = np.random.default_rng(where)
    A = rod_matrix(50, closed, rng)
    dof = 4 * where + 1
    A[dof, dof] -= 2.0 * (A[dof, dof] + 10.0)
    assert np.linalg.eigvalsh(A)[0] < 0.0
    M = csr(A)
    solver = make_solver(M.indptr, M.indices, M.shape[0], 50, closed)
    assert isinstance(solver, BlockCholeskySolver)
    b = rng.standard_normal(A.shape[0])
    assert solver.solve_pd(M.data, b) is None
    ref = np.linalg.solve(A, b)
    assert np.max(np.abs(solver.solve(M.data, b) - ref)) <= 1e-10 * np.max(np.abs(ref))
    with pytest.raises(np.linalg.LinAlgError):
        block_solver(M, 50, closed).solve(M.data, b)  # no fallback set
    A[dof, dof] = np.nan
    assert solver.solve_pd(csr(A).data, b) is None


def test_patterns_it_cannot_hold_go_to_the_other_solvers() -> None:
    """An entry coupling vertices 0 and 25 (a self-contact pair's) leaves the block structure; the
    choice is made from the pattern."""
    rng = np.random.default_rng(1)
    A = rod_matrix(50, True, rng)
    A[0, 100] = A[100, 0] = 0.1
    M = csr(A)
    assert BlockCholeskySolver.from_pattern(M.indptr, M.indices, M.shape[0], 50, True) is None
    assert isinstance(make_solver(M.indptr, M.indices, M.shape[0], 50, True), SuperLUSolver)
    A = rod_matrix(50, False, rng)
    A[0, 20] = A[20, 0] = 0.1  # 5 vertices apart: still a narrow band
    M = csr(A)
    assert isinstance(make_solver(M.indptr, M.indices, M.shape[0], 50, False), BandedSolver)
    assert BlockCholeskySolver.from_pattern(M.indptr, M.indices, M.shape[0], 49, False) is None  # DoFs
    assert isinstance(make_solver(M.indptr, M.indices, M.shape[0], 50, False, "banded"), BandedSolver)


def run(scene, settle: float, step: float, kind: str):
    """q after settling and after each of STEPS steps, Newton counts, with the system's solver of kind."""
    sim = Simulation(scene)
    s = sim.system
    s._solver = make_solver(s.indptr, s.indices, s.n_dof, sim.model.n_vertices, sim.model.closed, kind)
    sim.run(until=settle)
    qs, newton = [sim.q.copy()], [sim.stats.newton_iterations]
    for _ in range(STEPS):
        sim.advance(step)
        qs.append(sim.q.copy())
        newton.append(sim.last_newton)
    return np.array(qs), newton, type(s._solver)


@pytest.mark.parametrize("name", ["annulus_euler", "strip_midpoint"])
def test_trajectory_matches_the_banded_solver(name: str) -> None:
    """The creased annulus folding its crease (closed rod) and the clamped strip (open rod, fixed DoFs
    as identity rows, stiffness damping): the same Newton counts and q within 10⁻¹² (relative) of the
    banded LAPACK solver's (6·10⁻¹⁴ and 10⁻¹⁷ observed)."""
    q_band, n_band, kind_band = run(*cases()[name], "banded")
    q_block, n_block, kind_block = run(*cases()[name], "auto")
    assert (kind_band, kind_block) == (BandedSolver, BlockCholeskySolver)
    assert n_block == n_band
    assert np.max(np.abs(q_block - q_band)) <= 1e-12 * np.max(np.abs(q_band))


def test_values_read_in_place_and_converted() -> None:
    """The caller's value array is read where it lies: changing it in place changes the next solve; a
    non-contiguous or non-float64 array is converted for that call only."""
    rng = np.random.default_rng(5)
    A = rod_matrix(10, True, rng)
    M = csr(A)
    solver = block_solver(M, 10, True)
    b = rng.standard_normal(A.shape[0])
    data = M.data.copy()
    x = solver.solve_pd(data, b)
    data *= 2.0
    np.testing.assert_allclose(solver.solve_pd(data, b), 0.5 * x, rtol=1e-12, atol=0.0)
    strided = np.repeat(M.data, 2)[::2]
    np.testing.assert_allclose(solver.solve_pd(strided, b), x, rtol=1e-12, atol=0.0)
    strided[:] *= 4.0
    np.testing.assert_allclose(solver.solve_pd(strided, b), 0.25 * x, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(solver.solve_pd(M.data.astype(np.float32), b), x, rtol=1e-5, atol=0.0)
    with pytest.raises(ValueError, match="CSR values"):
        solver.solve_pd(M.data[:-1].copy(), b)


@pytest.mark.parametrize("closed", [True, False], ids=["closed", "open"])
def test_a_diagonal_is_added_as_the_blocks_are_read(closed: bool) -> None:
    """``solve_pd(data, b, diagonal)`` solves (A + diag(d)) x = b bitwise as the solve of the matrix with
    d added to its stored diagonal does (the same one addition per entry), leaves ``data`` unchanged, and
    a later call without ``diagonal`` solves A itself; a shift that makes A definite is seen as such."""
    rng = np.random.default_rng(11 + closed)
    A = rod_matrix(20, closed, rng)
    M = csr(A)
    n = A.shape[0]
    diagonal_position = np.array([M.indptr[i] + np.searchsorted(M.indices[M.indptr[i]:M.indptr[i + 1]], i)
                                  for i in range(n)])
    d = rng.uniform(1.0, 100.0, n)
    b = rng.standard_normal(n)
    solver = block_solver(M, 20, closed)
    data = M.data.copy()
    x = solver.solve_pd(data, b, d)
    assert np.array_equal(data, M.data)
    shifted = M.data.copy()
    shifted[diagonal_position] += d
    assert np.array_equal(x, block_solver(M, 20, closed).solve_pd(shifted, b))
    ref = sla.solve(A + np.diag(d), b, assume_a="pos")
    assert np.max(np.abs(x - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert np.array_equal(solver.solve_pd(data, b), block_solver(M, 20, closed).solve_pd(M.data, b))
    indefinite = M.data.copy()
    indefinite[diagonal_position[5]] -= 2.0 * (A[5, 5] + 10.0)
    assert solver.solve_pd(indefinite, b) is None
    big = np.zeros(n)
    big[5] = 4.0 * (A[5, 5] + 10.0)
    assert solver.solve_pd(indefinite, b, big) is not None


@pytest.mark.parametrize("kind", ["banded", "superlu"])
def test_the_other_solvers_take_the_diagonal_too(kind: str) -> None:
    """The band and SuperLU solvers add ``diagonal`` themselves (the band in its storage, bitwise as the
    matrix with the diagonal added; SuperLU to its own matrix), leaving ``data`` as it is."""
    rng = np.random.default_rng(3)
    A = rod_matrix(20, True, rng)
    M = csr(A)
    n = A.shape[0]
    d = rng.uniform(1.0, 100.0, n)
    b = rng.standard_normal(n)
    solver = make_solver(M.indptr, M.indices, n, 20, True, kind)
    data = M.data.copy()
    x = solver.solve_pd(data, b, d)
    assert np.array_equal(data, M.data)
    shifted = csr(A + np.diag(d))
    assert np.array_equal(shifted.indices, M.indices)
    reference = solver.solve_pd(shifted.data, b)
    if kind == "banded":
        assert np.array_equal(x, reference)
    else:
        assert np.max(np.abs(x - reference)) <= 1e-12 * np.max(np.abs(reference))


@pytest.mark.parametrize("name, in_place", [("annulus_euler", True), ("annulus_alpha", True),
                                            ("strip_midpoint", False)])
def test_the_stepper_hands_k_and_the_diagonal_to_the_solver_where_it_can(name: str, in_place: bool) -> None:
    """Implicit Euler and generalized-α on the annulus (J = K + diag, no fixed DoFs): every Newton solve
    reads the system's Hessian buffer itself with the diagonal beside it, leaves it as it was, and solves
    (K + diag) x = rhs to round-off where J is positive definite. The clamped strip (midpoint's ½K, fixed DoFs, stiffness damping) builds J in the
    stepper's own buffer and passes no diagonal."""
    scene, settle, _ = cases()[name]
    sim = Simulation(scene)
    system = sim.system
    newton = []
    solve_pd = system.solve_pd

    def recording(data, rhs, diagonal=None):
        before = data.copy()
        x = solve_pd(data, rhs, diagonal)
        if data is system._hess or data is sim.stepper._matrix:  # a Newton solve (not an acceleration's)
            assert np.array_equal(data, before)
            A = sp.csr_matrix((data, system.indices, system.indptr), shape=(system.n_dof,) * 2)
            if diagonal is not None:
                A = A + sp.diags(diagonal)
            if x is not None:
                assert np.max(np.abs(A @ x - rhs)) <= 1e-12 * np.max(abs(A) @ np.abs(x))  # backward stable
            newton.append((data is system._hess, diagonal is not None, x is not None))
        return x

    system.solve_pd = recording
    sim.run(until=settle)
    assert len(newton) >= sim.stats.newton_iterations
    assert {call[:2] for call in newton} == {(in_place, in_place)}
    assert any(call[2] for call in newton)  # (the folding start's indefinite J go on to shifted copies)
