"""The condensed solve of the bordered collocation Jacobian (statics/condensed.py) against SuperLU on the
assembled sparse matrix: the solution with the factorization, later single-column solves (stage-block
inverses, segment recursion), sign and log|det|, and the det sign without the stage blocks' LU."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from statics.collocation import Collocation, graded_mesh, lu_det_sign
from statics.rod import ClosedRod
from statics.scenes import annulus_scene


@pytest.fixture(scope="module")
def bordered():
    scene = annulus_scene(2, 0.9, 120.0, actuation=((0.2, 0.4),), kappa20a=3.0)
    rod = ClosedRod(scene)
    col = Collocation(rod, graded_mesh(2.0, [0.5, 1.5], 0.1, 0.002, core=0.004, m=3))
    p = rod.scene_params()
    rng = np.random.default_rng(7)
    X = col.from_function(lambda s: rod.circle(s, p), np.array([0.01])) + 0.02 * rng.standard_normal(col.size)
    g = col.param_derivative(X, p, 0)
    w = rng.standard_normal(col.size)
    corner = 0.3
    full = sp.bmat([[col.jacobian(X, p), sp.csc_matrix(g[:, None])],
                    [sp.csr_matrix(w[None, :]), sp.csr_matrix([[corner]])]], format="csc")
    return col, X, p, (g, w, corner), full, rng


def test_condensed_solves_match_superlu(bordered):
    col, X, p, border, full, rng = bordered
    ref = splu(full)
    rhs = rng.standard_normal(col.size + 1)
    lu = col.factorize(X, p, border=border, rhs=rhs)
    scale = np.max(np.abs(ref.solve(rhs)))
    assert np.max(np.abs(lu.x - ref.solve(rhs))) < 1e-11 * scale
    for _ in range(3):  # the solves after the factorization take the single-column path
        b = rng.standard_normal(col.size + 1)
        x = ref.solve(b)
        assert np.max(np.abs(lu.solve(b) - x)) < 1e-11 * np.max(np.abs(x))
    e = np.zeros(col.size + 1)
    e[-1] = 1.0  # the tangent's right-hand side: no stage part
    assert np.max(np.abs(lu.solve(e) - ref.solve(e))) < 1e-11 * np.max(np.abs(ref.solve(e)))


def test_condensed_determinant_matches_superlu(bordered):
    col, X, p, border, full, _ = bordered
    sign, log = col.factorize(X, p, border=border).slogdet()
    ref_sign, ref_log = lu_det_sign(splu(full))
    assert sign == ref_sign
    assert log == pytest.approx(ref_log, rel=1e-10, abs=1e-8)
    unb_sign, unb_log = col.factorize(X, p).slogdet()
    ref_sign, ref_log = lu_det_sign(splu(col.jacobian(X, p)))
    assert unb_sign == ref_sign and unb_log == pytest.approx(ref_log, rel=1e-10, abs=1e-8)


def test_det_sign_certifies_the_stage_blocks_or_falls_back_to_their_lu(bordered, monkeypatch):
    """``det_sign`` skips the stage blocks' LU only where ‖I − S_j‖∞ < 1 certifies det S_j > 0; it is
    the full matrix's sign on either path, and the certificate refuses blocks far from the identity."""
    from statics.condensed import StageSolver

    col, X, p, border, full, rng = bordered
    ref_sign = lu_det_sign(splu(full))[0]
    lu = col.factorize(X, p, border=border)
    assert lu.det_sign() == ref_sign
    assert lu.stages.slogdet()[0] == 1.0  # positive, though not certified: ‖I − S_j‖∞ reaches 5 here
    for certified in (True, False):  # the coarse LU's sign alone, and times the stage blocks' LU's
        monkeypatch.setattr(lu.stages, "positive", lambda c=certified: c)
        lu._logdet_S = None
        assert lu.det_sign() == ref_sign
    for scale, certified in ((1e-3, True), (1.0, False)):
        stages = StageSolver(scale * rng.standard_normal((5, col.m, 4, 4)), col.mesh.A)
        assert stages.positive() == certified
        if certified:
            assert stages.slogdet()[0] == 1.0
