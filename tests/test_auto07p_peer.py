"""AUTO-07p as a peer of the statics (issue 10, item 2; benchmarks/auto07p_peer.py).

The model and the conversions between the two codes' representations need no AUTO and run by default;
the branch itself needs the optional extra `auto` (bifpy, which compiles AUTO-07p with gfortran) and is
slow: it is skipped cleanly where bifpy is not installed.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from statics.cache import static_solution
from statics.scenes import annulus_scene

BENCHMARK = Path(__file__).resolve().parents[1] / "benchmarks" / "auto07p_peer.py"


@pytest.fixture(scope="module")
def peer():
    spec = importlib.util.spec_from_file_location("auto07p_peer_benchmark", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def nc1(tmp_path_factory):
    return static_solution(annulus_scene(1, 0.3, 90.0), "inverted", directory=tmp_path_factory.mktemp("cache"))


def test_auto_model_is_the_closed_rod(peer, nc1):
    """AUTO's right-hand side (tanh-form Δ, arclength as a 14th unknown) is ClosedRod.rhs at dersim's
    collocation points to the tanh difference's rounding (2.2e-9 of max |f| = 5256 at n_c = 1)."""
    rs, X, p = nc1
    assert peer.rhs_difference(peer.AutoRod(rs.rod), rs, X, p) < 1e-8


def test_auto_representation_round_trips_and_meets_the_clamp(peer, nc1):
    """dersim's solution written at AUTO's nodes and read back is the same collocation polynomial, and
    AUTO's boundary conditions (S7 and s(0) = 0) vanish on it."""
    rs, X, p = nc1
    t, U = peer.to_auto(rs.col, X)
    assert t.size == rs.col.N * rs.col.m + 1 and t[0] == 0.0 and t[-1] == 1.0
    mu = float(rs.col.split(X)[2][0])
    assert np.max(np.abs(peer.from_auto(rs.col, t, U, mu) - X)) < 1e-12
    bc = peer.AutoRod.bcnd(U[0], U[-1], [p[0], mu, p[1]])
    assert len(bc) == peer.NBC and np.max(np.abs(bc)) < 1e-9


@pytest.mark.slow
def test_auto07p_and_dersim_find_the_same_fold_on_the_same_mesh(peer, tmp_path):
    """n_c = 2, inverted branch from O_c = 0.3: AUTO-07p (bifpy's native path) started from dersim's state on
    dersim's mesh locates the fold where dersim does, 0.6841643866 (docs/statics.md §5). Measured:
    8×10⁻¹¹ apart, ε 2×10⁻⁹ apart (fort.8 keeps 11 digits); the discretisation error of either is 10⁻⁶
    (mesh doubling, §6), so a different problem, mesh or parameter mapping would show."""
    auto = pytest.importorskip("bifpy.auto")
    rs, X, p = static_solution(annulus_scene(2, 0.3, 90.0), "inverted", directory=tmp_path / "cache")
    a = peer.auto_branch(auto, peer.AutoRod(rs.rod), rs, X, p, "inverted", tmp_path / "auto")
    d = peer.dersim_branch(rs, X, p, "inverted")
    fa = [s for s in a["specials"] if s["kind"] == "fold"]
    fd = [s for s in d["specials"] if s["kind"] == "fold"]
    assert len(fa) == len(fd) == 1
    assert abs(fa[0]["overcurvature"] - fd[0]["overcurvature"]) < 1e-8
    assert abs(fa[0]["energy"] - fd[0]["energy"]) < 1e-7
    assert fa[0]["dersim_residual"] < 1e-6
    assert abs(fd[0]["overcurvature"] - 0.6841643866) < 1e-9
