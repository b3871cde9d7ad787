"""The peer benchmarks' own pieces: the harmonic fit, our side of both problems against the analytic
answers, the fairness rules (the step search, the match under refinement, the interleaved timing), the
dismech-newton import workaround, and the one-crease snap built in PyElastica (skipped where the peers
extra is not installed). No wall times are asserted."""

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
PEERS = BENCHMARKS / "peers.py"
HAVE_PEERS = importlib.util.find_spec("dismech_newton") is not None and importlib.util.find_spec("elastica") is not None


def load_benchmark(name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_benchmark", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def peers():
    return load_benchmark("peers")


@pytest.fixture(scope="module")
def peer_snap():
    return load_benchmark("peer_snap")


class FakeCode:
    """A code whose error on a mesh is spatial[edges] + (h/h0)² time error, diverging above h_max."""

    name = "fake"

    def __init__(self, peers, spatial: dict, time_error: float, h_max: float = math.inf) -> None:
        self.peers, self.spatial, self.time_error, self.h_max = peers, spatial, time_error, h_max
        self.calls = []

    def start_step(self, problem, edges):
        return self.peers.reference(problem, edges)["period"] / self.peers.IMPLICIT_START

    def run(self, problem, edges, h, periods):
        self.calls.append((problem, edges, h))
        period = self.peers.reference(problem, edges)["period"]
        error = self.spatial[edges] + self.time_error * (period / (self.peers.IMPLICIT_START * h)) ** -2
        t = np.linspace(h, periods * period, 200)
        omega = (1.0 + error) * self.peers.ring_reference()["omega"]
        y = np.cos(omega * t) if h <= self.h_max else np.full_like(t, np.nan)
        return t, y, 1.0, periods * period


def test_step_search_doubles_until_the_target_is_missed_then_backs_off(peers):
    """Error 1e-4 (h/h0)²: 1e-4, 4e-4, 1.6e-3, 6.4e-3, 2.6e-2 at 1, 2, 4, 8, 16 h0; for 1 % the last passing
    step is 8 h0 and the back-off at 8√2 h0 (1.28e-2) misses; for 0.3 % it is 4 h0, and 4√2 h0 (3.2e-3)
    misses too."""
    code = FakeCode(peers, {24: 0.0}, 1e-4)
    found = peers.search_steps(code, "ring", 24, [0.01, 0.003], 2.0, lambda *_: None)
    h0 = code.start_step("ring", 24)
    steps = [round(r["dt"] / h0, 6) for r in found["runs"]]
    assert steps[:5] == [1, 2, 4, 8, 16]
    assert round(found["chosen"]["0.01"]["dt"] / h0, 6) == 8
    assert round(found["chosen"]["0.003"]["dt"] / h0, 6) == 4
    assert sorted(steps[5:]) == sorted([round(8 * math.sqrt(2), 6), round(4 * math.sqrt(2), 6)])
    assert all(abs(r["error"] - 1e-4 * (r["dt"] / h0) ** 2) < 1e-6 for r in found["runs"])


def test_a_step_past_stability_counts_as_diverged_and_the_search_stops(peers):
    code = FakeCode(peers, {24: 0.0}, 1e-6, h_max=2.5 * peers.ring_reference()["period"] / peers.IMPLICIT_START)
    found = peers.search_steps(code, "ring", 24, [0.01], 2.0, lambda *_: None)
    assert [r["diverged"] for r in found["runs"]][:3] == [False, False, True]
    assert found["chosen"]["0.01"]["dt"] == pytest.approx(2 * code.start_step("ring", 24))


def test_a_match_must_hold_when_mesh_or_step_is_refined(peers):
    """The ring ladder dersim measured: on 24 edges 12.5 steps a period give 0.96 % (its spatial and
    temporal errors cancel) but 48 edges at 12.5 give 2.0 %, so the 1 % match is (24, 25 per period);
    a mesh that misses the target at its smallest step rules out every coarser mesh."""
    def run(spp, error, diverged=False):
        return {"steps_per_period": spp, "error": error, "diverged": diverged, "edges": 0}

    coarse = {"runs": [run(100, 9.4e-5), run(50, 1.08e-3), run(25, 5.07e-3), run(12.5, 9.63e-3),
                       run(6.25, 1.94e-2), run(35.4, 2.37e-3)], "chosen": {"0.01": {}, "0.003": {}}}
    fine = {"runs": [run(100, 5.0e-4), run(50, 1.49e-3), run(25, 5.4e-3), run(12.5, 2.04e-2),
                     run(35.4, 2.79e-3), run(6.25, math.inf, True)], "chosen": {"0.01": {}, "0.003": {}}}
    one = peers.match_under_refinement([coarse, fine], 0.01)
    assert (one["steps_per_period"], one["finest"], one["finer_errors"]) == (25, False, [5.4e-3])
    assert peers.match_under_refinement([coarse, fine], 0.003)["steps_per_period"] == 35.4
    fine["chosen"]["0.003"] = None
    assert peers.match_under_refinement([coarse, fine], 0.003) is None


def test_timed_runs_interleave_the_codes_and_rotate_the_order(peers):
    codes = {name: FakeCode(peers, {24: 0.0}, 0.0) for name in ("a", "b", "c")}
    payload = {"codes": {name: {"ring": {"matched": {"0.01": {"edges": 24, "dt": 1e-3}}}} for name in codes}}
    order = []
    for name, code in codes.items():
        code.run = (lambda n: lambda *a: (order.append(n), (None, None, 2.0, 4.0))[1])(name)
    peers.time_interleaved(codes, payload, 2.0, 3, lambda *_: None)
    assert order == ["a", "b", "c", "b", "c", "a", "c", "a", "b"]
    assert payload["codes"]["a"]["ring"]["matched"]["0.01"]["wall_per_simulated_s"] == 0.5


def test_the_table_states_each_codes_precision_and_device(peers):
    match = {"edges": 24, "dt": 1e-3, "steps_per_period": 50, "omega_error": 1e-3, "finer_errors": [],
             "finest": False, "wall_per_simulated_s": 2.0}
    payload = {"targets": [0.01], "codes": {name: {p: {"matched": {"0.01": match}} for p in peers.MESHES}
                                             for name in ("dersim", "dismech-newton")}}
    rows = {(r["problem"], r["code"]): r for r in peers.peer_table(payload)}
    assert rows[("ring", "dismech-newton")]["precision"] == "float32"
    assert "CPU" in rows[("ring", "dismech-newton")]["device"] and "GPU" in rows[("ring", "dismech-newton")]["device"]
    assert rows[("ring", "dersim")]["precision"] == "float64" and rows[("ring", "dersim")]["ratio_to_dersim"] == 1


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
        t, y, _, _ = peers.Dersim().run("cantilever", edges, h, 2.0)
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
    t, y, _, _ = peers.Dersim().run("ring", 24, peers.ring_reference()["period"] / 50, 2.0)
    assert peers.accuracy("ring", 24, t, y)["omega_error"] < 3e-3


@pytest.mark.skipif(importlib.util.find_spec("dismech_newton") is None, reason="peers extra not installed")
def test_dismech_imports_through_the_workaround_and_leaves_warp_unpatched(peers):
    import warp as wp

    dm, newton = peers.import_dismech()
    assert hasattr(dm, "DiSMechSolver") and hasattr(newton, "ModelBuilder")
    struct_type = type(wp.struct(type("Probe2", (), {"__annotations__": {"x": wp.float32}})))
    assert "__or__" not in vars(struct_type)


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_PEERS, reason="peers extra not installed")
def test_peers_quick_runs_every_code_and_every_match_holds_under_refinement(tmp_path, monkeypatch):
    module = load_benchmark("peers")
    monkeypatch.setattr(module, "RESULTS", tmp_path)
    payload = module.main(["--quick"])
    assert not payload["unavailable"]
    saved = json.loads((tmp_path / "peers.json").read_text())
    assert (tmp_path / "peers.png").stat().st_size > 0
    for row in saved["table"]:
        assert row["precision"] in ("float32", "float64") and "CPU" in row["device"]
        if row["edges"] is not None:
            assert max([row["omega_error"]] + [e for e in row["finer_errors"] if e is not None]) <= 0.01
            assert row["wall_per_simulated_s"] > 0


def test_snap_onset_is_the_energy_maximum_before_the_kinetic_peak(peer_snap):
    t = np.arange(0.0, 12.0, 0.01)
    kappa = t.copy()
    elastic = 5.0 - (t - 7.123) ** 2 * (1.0 + 0.5 * np.tanh(t - 7.123))  # lopsided, between samples
    kinetic = np.exp(-((t - 7.5) / 0.1) ** 2) + np.where(t > 11.0, 10.0, 0.0)  # the release is not looked at
    found = peer_snap.onset_from_trace(t, kappa, elastic, kinetic)
    assert found["kinetic_peak_t"] == pytest.approx(7.5)
    assert found["onset_kappa20a"] == pytest.approx(7.123, abs=2e-3)


@pytest.mark.skipif(not HAVE_PEERS, reason="peers extra not installed")
def test_the_pyelastica_snap_rod_is_dersims_rod(peer_snap):
    """Built from dersim's static inverted start: PyElastica's rest curvature is dersim's integrated
    turning ψ over the Voronoi length at the matching stencil, and its ε of the same configuration is
    dersim's within 0.2 % (13.153 against 13.169 at 150 vertices: the curvature measures differ at the
    crease, angle against 2 tan(φ/2)); a sign or a one-stencil shift would change ε by tens of units."""
    from dersim.simulation import Simulation

    rod = peer_snap.ElasticaSnap(peer_snap.ElasticaConfig(150, None, 1.0), 1e-6)
    sim = Simulation(peer_snap.scene(["rod.vertices=150"]))
    assert rod.elastic() == pytest.approx(sim.energies()["elastic"], rel=2e-3)
    psi = sim.model.rest.turning(np.zeros(1))
    shift = round(peer_snap.SEAM * 150)
    stencil = (np.arange(150) + 1 + shift) % 150
    assert np.allclose(rod.rod.rest_kappa[:2].T * rod.voronoi[:, None], psi[stencil], rtol=1e-12, atol=1e-15)
    assert rod.kappa20a(5.0) == pytest.approx(5.0) and rod.kappa20a(12.5) == pytest.approx(5.0)
