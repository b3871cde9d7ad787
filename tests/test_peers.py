"""The peer benchmark's own pieces: the harmonic fit, our side of both problems against the analytic
answers, and the dismech-newton import workaround (skipped where the peers extra is not installed).
No wall times are asserted."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

PEERS = Path(__file__).resolve().parents[1] / "benchmarks" / "peers.py"


@pytest.fixture(scope="module")
def peers():
    spec = importlib.util.spec_from_file_location("peers_benchmark", PEERS)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_harmonic_fit_recovers_frequency_and_mean(peers):
    t = np.linspace(0.0, 4.0, 400)
    y = 0.3 + 0.01 * np.cos(2.1 * t + 0.4) + 1e-4 * np.sin(17.0 * t)
    omega, mean = peers.fit_harmonic(t, y, 2.0)
    assert omega == pytest.approx(2.1, rel=1e-4)
    assert mean == pytest.approx(0.3, rel=1e-3)


def test_ring_mode_velocity_is_the_inextensible_n2_mode(peers):
    phi = np.linspace(0.0, 2 * math.pi, 64, endpoint=False)
    x = peers.RADIUS * np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)])
    v = peers.ring_mode_velocity(x)
    tangent = np.column_stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)])
    # inextensible: d(v·t)/dφ + v·r̂ = 0, i.e. v_φ' + v_r = 0 with v_φ = −(A/2) sin 2φ, v_r = A cos 2φ
    v_phi = np.sum(v * tangent, axis=1)
    v_r = np.sum(v * x, axis=1) / peers.RADIUS
    dv_phi = np.gradient(v_phi, phi, edge_order=2)
    assert np.max(np.abs(dv_phi[2:-2] + v_r[2:-2])) < 1e-2 * peers.AMPLITUDE
    assert abs(peers.ring_mode_amplitude(x + 0.1 * v)) == pytest.approx(0.1 * peers.AMPLITUDE, rel=1e-2)


def test_dersim_cantilever_converges_to_euler_bernoulli(peers):
    """10, 20, 40 edges, 50 implicit-midpoint steps per period, no span convention: ω₁ and the mean sag
    converge at first order (the discrete clamp sits half an edge in: ω ∝ L⁻², sag ∝ L⁴; fitted order
    within 0.8–1.3), and their h → 0 limit (Richardson with the h and h² terms removed) is the
    continuum ω₁ = β₁²√(EI/μ), β₁ = 1.8751041, and sag μgL⁴/(8EI) (L = 1) within 1e-3 (observed
    1.4e-4 and 3e-5; the margin covers the O(h³) remainder and the finite amplitude).  ω is measured
    through the midpoint rule's exact dispersion, tan(ω̃h/2) = ωh/2."""
    omega_c = 1.8751040687 ** 2 * math.sqrt(peers.EI / peers.MU)
    sag_c = peers.MU * peers.GRAVITY / (8.0 * peers.EI)
    omegas, sags = [], []
    for edges in (10, 20, 40):
        guess = peers.cantilever_reference(edges)
        h = guess["period"] / 50
        t, y, _, _ = peers.Dersim().run("cantilever", edges, 50, 2.0)
        measured, mean = peers.fit_harmonic(t, y, guess["omega"])
        assert t[-1] * measured / (2 * math.pi) > 1.99  # the fit saw the two periods run
        omegas.append(2.0 / h * math.tan(0.5 * measured * h))
        sags.append(mean)
    for values, exact in ((omegas, omega_c), (sags, sag_c)):
        a, b, c = values
        assert 0.8 <= math.log2((a - b) / (b - c)) <= 1.3
        limit = (8 * c - 6 * b + a) / 3
        assert abs(limit / exact - 1) < 1e-3
        assert abs(c / exact - 1) > 1e-2  # the finest mesh alone is still 2–5 % off: the limit is needed


def test_dersim_ring_meets_the_in_plane_mode(peers):
    """24 vertices, 50 steps per period: ω₂ of the free ring within 0.3 %."""
    t, y, _, _ = peers.Dersim().run("ring", 24, 50, 2.0)
    assert peers.accuracy("ring", 24, t, y)["omega_error"] < 3e-3


@pytest.mark.skipif(importlib.util.find_spec("dismech_newton") is None, reason="peers extra not installed")
def test_dismech_imports_through_the_workaround_and_leaves_warp_unpatched(peers):
    import warp as wp

    dm, newton = peers.import_dismech()
    assert hasattr(dm, "DiSMechSolver") and hasattr(newton, "ModelBuilder")
    struct_type = type(wp.struct(type("Probe2", (), {"__annotations__": {"x": wp.float32}})))
    assert "__or__" not in vars(struct_type)
