"""Generalized-α against mechanics: order of accuracy, energy behaviour, the stiff snap, event location.

Orders are fitted (least-squares slope of log error against log h) over a ladder of steps in the
asymptotic range, with implicit Euler as the negative control (order ≈ 1 where it is first order).
References are exact solutions of the linearised semi-discrete system (a single eigenmode of K v = ω² M v
at the straight cantilever), not runs of the code under test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
from scipy.optimize import brentq

from scipy.optimize import minimize_scalar

from dersim.convergence import extrapolate, observed_order
from dersim.dense import HermiteStep
from dersim.integrator import AlphaParameters
from dersim.simulation import Simulation
from scenarios.build import scene_from_dict
from shared_scenes import cantilever
from scenarios.errors import SceneError

SCHEMES = ("implicit_euler", "implicit_midpoint", "generalized_alpha")


def with_time(scene, **time):
    return dataclasses.replace(scene, time=dataclasses.replace(scene.time, **time))


def fitted_order(h, err) -> float:
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


# -- parameters ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8, 1.0])
def test_spectral_radius_at_infinity_is_rho_inf(rho):
    """The amplification matrix of the undamped oscillator has spectral radius ρ∞ as h·ω → ∞ and 1
    (no dissipation) as h·ω → 0 (Chung & Hulbert 1993)."""
    p = AlphaParameters.from_rho(rho)
    am, af, g, b = p.alpha_m, p.alpha_f, p.gamma, p.beta
    for omega_h, expected in ((1e8, rho), (1e-2, 1.0)):
        # (q, h v, h² a) of a + ω² q = 0 with the spring force interpolated between the step's ends
        w2 = omega_h ** 2
        lhs = np.array([[1.0, 0.0, -b], [0.0, 1.0, -g], [w2 * (1 - af), 0.0, 1 - am]])
        rhs = np.array([[1.0, 1.0, 0.5 - b], [0.0, 1.0, 1 - g], [-w2 * af, 0.0, -am]])
        amp = np.linalg.solve(lhs, rhs)
        assert max(abs(np.linalg.eigvals(amp))) == pytest.approx(expected, abs=1e-3)


def test_rho_inf_out_of_range_is_a_one_line_error():
    with pytest.raises(SceneError) as info:
        scene_from_dict({"time": {"integrator": "generalized_alpha", "rho_inf": 1.5}}, name="bad")
    message = str(info.value)
    assert "time.rho_inf" in message and "1.5" in message and "[0, 1]" in message
    assert "\n" not in message


# -- cantilever: a single eigenmode, exact solution --------------------------------------------------------



def first_mode(sim: Simulation) -> tuple[float, np.ndarray]:
    """ω₁ and the first eigenvector (n_dof,; zero on the clamp) of the straight cantilever."""
    sim.system.set_rest_kappa(sim.control.rest_kappa(0.0))
    ev = sim.system.evaluate(sim.q, True)
    n = sim.model.n_dof
    K = sp.csr_matrix((ev.hessian_data.copy(), sim.system.indices, sim.system.indptr), shape=(n, n)).toarray()
    free = np.setdiff1d(np.arange(n), sim.model.fixed_dofs)
    w2, vec = scipy.linalg.eigh(K[np.ix_(free, free)], np.diag(sim.model.mass_diagonal[free]))
    mode = np.zeros(n)
    mode[free] = vec[:, 0]
    return math.sqrt(w2[0]), mode


def cantilever_errors(scheme: str, steps_per_period: int) -> tuple[float, float]:
    """(relative frequency error, largest tip error / amplitude) over one period of the first mode."""
    sim = Simulation(with_time(cantilever(), integrator=scheme, rho_inf=0.8))
    omega, mode = first_mode(sim)
    tip_dof = 4 * (sim.model.n_vertices - 1) + 2
    amplitude = 1e-4
    q0 = sim.q.copy()
    sim.reset_state(q0 + amplitude / mode[tip_dof] * mode)
    period = 2 * math.pi / omega
    h = period / steps_per_period
    worst, crossings = 0.0, []
    for _ in range(steps_per_period):
        sim.advance(h)
        z = sim.q[tip_dof] - q0[tip_dof]
        worst = max(worst, abs(z - amplitude * math.cos(omega * sim.t)) / amplitude)
        step = sim.steps[-1]
        def tip(t):
            return step.q(t)[tip_dof] - q0[tip_dof]
        if tip(step.t0) * tip(step.t1) < 0:
            crossings.append(brentq(tip, step.t0, step.t1, xtol=1e-14))
    assert len(crossings) == 2
    measured = math.pi / (crossings[1] - crossings[0])
    return abs(measured / omega - 1), worst


def test_cantilever_orders():
    """Frequency and trajectory errors of the first mode over one period at 80, 160, 320 steps per
    period: order 2 for generalized-α (ρ∞ = 0.8) and midpoint. Implicit Euler is the negative control:
    its trajectory error (amplitude decay) is first order. (Its frequency error is second order too,
    arg 1/(1 − iωh) = atan(ωh), so the frequency alone cannot tell the schemes apart.)"""
    ladder = np.array([80, 160, 320])
    h = 1.0 / ladder
    orders = {}
    for scheme in SCHEMES:
        errs = np.array([cantilever_errors(scheme, n) for n in ladder])
        orders[scheme] = (fitted_order(h, errs[:, 0]), fitted_order(h, errs[:, 1]))
    for scheme in ("implicit_midpoint", "generalized_alpha"):
        freq, traj = orders[scheme]
        assert 1.8 < freq < 2.3, (scheme, orders)
        assert 1.8 < traj < 2.3, (scheme, orders)
    assert 0.7 < orders["implicit_euler"][1] < 1.2, orders


def kinetic_peak(scheme: str, steps_per_period: int, cubic: bool = False) -> tuple[float, float, float]:
    """The first kinetic-energy maximum of the cantilever's first mode (amplitude 10⁻⁶: linear),
    located between steps on the simulation's dense output (``cubic``: on the cubic of q and v
    alone, the interpolant without accelerations), against the mode's exact maximum at t = T/4,
    K = ½ ω² qᵀMq: (time error / T, relative height error, h / T)."""
    sim = Simulation(with_time(cantilever(21), integrator=scheme, rho_inf=0.8))
    omega, mode = first_mode(sim)
    shape = 1e-6 / np.abs(mode).max() * mode
    sim.reset_state(sim.q + shape)
    mass = sim.model.mass_diagonal
    period = 2 * math.pi / omega
    h = period / steps_per_period
    best = (-1.0, 0.0)
    while sim.t < 0.4 * period:
        sim.advance(h)
        step = sim.steps[-1]
        if cubic:
            step = HermiteStep(step.t0, step.h, step.q0, step.v0, step.q1, step.v1)
        if step.t1 < 0.1 * period:
            continue

        def kinetic(t: float, step: HermiteStep = step) -> float:
            v = step.v(t)
            return 0.5 * float(v @ (mass * v))

        found = minimize_scalar(lambda t: -kinetic(t), bounds=(step.t0, step.t1), method="bounded",
                                options={"xatol": 1e-12 * period})
        best = max([best] + [(kinetic(t), t) for t in (step.t0, float(found.x), step.t1)])
    exact = 0.5 * omega ** 2 * float(shape @ (mass * shape))
    return (best[1] - 0.25 * period) / period, best[0] / exact - 1.0, h / period


def test_the_kinetic_peak_is_located_at_the_integrators_order():
    """The dense output locates a kinetic-energy maximum between steps at the integrator's order:
    its time and height at 42, 84, 168 steps per period converge at order 2 under generalized-α
    (ρ∞ = 0.8; observed 2.0 and 2.1) and order 1 under implicit Euler (0.9), the time at order 2
    under midpoint (2.0; its height, the conserved energy's, is exact to 10⁻⁸ from 84 on). The cubic of
    q and v alone cannot: its dv/dt is O(h) off with these schemes' data, so the maximum of K stays
    on a step node — at 42 steps per period, where T/4 lies mid-step, half a step (0.012 T) from the
    true peak, against 6.7×10⁻⁴ T from the dense output (generalized-α)."""
    ladder = np.array([42, 84, 168])
    for scheme, low, high, columns in (("generalized_alpha", 1.8, 2.3, (0, 1)),
                                       ("implicit_midpoint", 1.8, 2.3, (0,)),
                                       ("implicit_euler", 0.7, 1.2, (0, 1))):
        errs = np.array([kinetic_peak(scheme, n) for n in ladder])
        for column in columns:
            order = fitted_order(1.0 / ladder, np.abs(errs[:, column]))
            assert low < order < high, (scheme, column, errs, order)
    for scheme in ("generalized_alpha", "implicit_midpoint"):
        dense_t, _, h = kinetic_peak(scheme, 42)
        cubic_t, _, _ = kinetic_peak(scheme, 42, cubic=True)
        assert abs(dense_t) < 0.06 * h and abs(abs(cubic_t) - 0.5 * h) < 0.01 * h, (scheme, dense_t, cubic_t)


# -- free ring: energy -------------------------------------------------------------------------------

def ring(scheme: str, rho: float, h: float):
    """Stress-free ring (O_c = 1) ovalised by a small velocity in its slowest in-plane mode n = 2,
    ω² = (a/R⁴) n²(n²−1)²/(n²+1) for unit mass per length, plus an out-of-plane n = 3 component."""
    scene = scene_from_dict({
        "rod": {"closed": True, "length": 1.0, "vertices": 40},
        "section": {"a": 2.0, "b": 1.0, "stretch_stiffness": 1.0e3},
        "rest": {"overcurvature": 1.0}, "initial": {"shape": "circle"},
        "effects": {"enabled": ["stretch", "bend", "twist"]},
        "time": {"duration": 1.0, "dt": h, "integrator": scheme, "rho_inf": rho, "adaptive": False},
        "output": {"logs": []}}, name="test_ring")
    sim = Simulation(scene)
    radius = 1.0 / (2 * np.pi)
    phase = 2 * np.pi * sim.model.s
    x = sim.model.positions(sim.q) - np.array([0.0, radius, 0.0])
    radial = x / np.linalg.norm(x, axis=1, keepdims=True)
    v = np.zeros_like(sim.q)
    sim.model.positions(v)[:] = 0.02 * np.cos(2 * phase)[:, None] * radial
    sim.model.positions(v)[:, 2] = 0.02 * np.sin(3 * phase)
    sim.reset_state(sim.q, v)
    return sim


RING_PERIOD = 2 * np.pi / math.sqrt(2.0 * (2 * np.pi) ** 4 * 4 * 9 / 5)


def energy(sim: Simulation) -> float:
    e = sim.energies()
    return sum(e[k] for k in ("stretch", "bend", "twist", "kinetic"))


def ring_energy_errors(scheme: str, rho: float, steps_per_period: int, periods: float) -> np.ndarray:
    """|H(t) − H(0)|/H(0) at every step."""
    h = RING_PERIOD / steps_per_period
    sim = ring(scheme, rho, h)
    e0 = energy(sim)
    out = []
    for _ in range(int(round(periods * steps_per_period))):
        sim.advance(h)
        out.append(abs(energy(sim) - e0) / e0)
    return np.array(out)


def test_free_ring_energy_orders():
    """Largest energy error over one period at 100, 200, 400 steps per period: at least second order
    for generalized-α (ρ∞ = 0.8: its dissipation of the resolved modes vanishes at least as fast) and
    midpoint; implicit Euler, whose numerical damping removes energy ∝ ω²h per unit time, is first order."""
    ladder = np.array([100, 200, 400])
    h = 1.0 / ladder
    orders = {}
    for scheme in SCHEMES:
        orders[scheme] = fitted_order(h, [ring_energy_errors(scheme, 0.8, n, 1.0).max() for n in ladder])
    assert orders["implicit_midpoint"] > 1.8, orders
    assert orders["generalized_alpha"] > 1.8, orders
    assert 0.7 < orders["implicit_euler"] < 1.2, orders


def test_rho_one_conserves_the_ring_energy_like_midpoint():
    """ρ∞ = 1 is non-dissipative: over 20 periods at 40 steps per period its energy error stays bounded
    like the midpoint rule's (no secular loss: the last period's mean error is no larger than the
    first period's by more than the oscillation itself), below 1 %, while ρ∞ = 0.5 at the same step
    loses energy steadily."""
    n, periods = 40, 20
    alpha = ring_energy_errors("generalized_alpha", 1.0, n, periods)
    mid = ring_energy_errors("implicit_midpoint", 1.0, n, periods)
    damped = ring_energy_errors("generalized_alpha", 0.5, n, periods)
    for err in (alpha, mid):
        assert err.max() < 1e-2
        assert err[-n:].mean() < err[:n].mean() + err[:n].max()
    assert alpha.max() < 3.0 * mid.max() + 1e-4
    assert damped[-n:].mean() > 3.0 * alpha[-n:].mean()


# -- the stiff snap (EA/GJ = 10⁶) ----------------------------------------------------------------------

def switch_scene(h: float, adaptive: bool = False):
    from scenarios.loader import load_scene

    return load_scene("annulus_1crease_switch", ['time.integrator="generalized_alpha"', f"time.dt={h}",
                                                 f"time.adaptive={'true' if adaptive else 'false'}"])


@pytest.mark.slow
def test_one_crease_switch_settles_in_the_statics_folded_state():
    """The library's one-crease switch (EA/GJ = 10⁶, 150 vertices) under generalized-α: κ20a up to 10
    snaps the inverted state, κ20a back to 0 leaves the folded one, whose shape and ε are the continuum
    statics' folded state up to the mesh's discretisation error (docs/accuracy.md: at N = 160 uniform
    the ε error is 0.27 % and the shape error 2.8×10⁻⁴ l)."""
    from scenarios.vocabulary import kabsch_distance
    from statics.cache import equilibrium_state, state_summary

    scene = switch_scene(0.01, adaptive=True)
    sim = Simulation(scene)
    sim.run()
    assert sim.t == pytest.approx(scene.time.duration)
    e = sim.energies()
    assert e["kinetic"] < 1e-6 * e["elastic"]
    _, x_static, _, _ = equilibrium_state(scene, "folded", s=sim.model.s)
    shape = kabsch_distance(x_static, sim.model.positions(sim.q)) / scene.rod.length
    eps_static = state_summary(scene, "folded")["energy"]
    assert shape < 1e-3
    assert abs(e["elastic"] / eps_static - 1) < 1e-2


def test_richardson_on_a_known_expansion():
    """Q(h) = 1 + 3h² − 5h³: the observed order from h, h/2, h/4 is 2 to O(h), and the order-2
    extrapolation from (h, h/2) removes the h² term (its error is 5h³/6 < h³)."""
    def q(h):
        return 1.0 + 3.0 * h * h - 5.0 * h ** 3
    for h in (0.1, 0.01):
        assert observed_order(q(h), q(h / 2), q(h / 4)) == pytest.approx(2.0, abs=3 * h)
        assert abs(extrapolate(q(h), q(h / 2), 2.0) - 1.0) < h ** 3
    with pytest.raises(ValueError):
        extrapolate(1.0, 1.0, 0.0)


@pytest.mark.slow
def test_onset_converges_at_second_order_in_h():
    """The snap onset (elastic-energy maximum before the kinetic peak) of the ramped one-crease switch
    at fixed steps h = 0.01, 0.005, 0.0025 converges at the scheme's order (observed 1.5 < p < 2.5),
    and the order-2 Richardson onsets from (h, h/2) and from (h/2, h/4) agree to 10⁻⁴ in κ20a.

    The raw onsets at h and h/4 differ by 2.2×10⁻³: the delay itself depends on h. The symmetric
    inverted state passes the branch point (κ20a ≈ 7.01) and the fold and leaves along a mode that grows
    exponentially; the trajectories at h and h/2 agree in ε to 10⁻¹⁰ at κ20a = 7.00 and their
    difference grows with that mode (3.8×10⁻⁸ at 7.06, 2.7×10⁻⁶ at 7.08), so the O(h²) error of
    the growth is what moves the departure. The dense-output location (to 10⁻⁷ of a step on an
    interpolant that keeps the scheme's order) is not the limit; benchmarks/pareto.py runs the same
    ladder (onsets 7.095494, 7.097182, 7.097645: p = 1.86, Richardson onsets 5.5×10⁻⁵ apart)."""
    from dersim.ramps import run_ramp

    ladder = (0.01, 0.005, 0.0025)
    onsets = [run_ramp(switch_scene(h), 0.5, 8.8, 3.0).onset_kappa20a for h in ladder]
    assert None not in onsets
    order = observed_order(*onsets)
    assert 1.5 < order < 2.5, (onsets, order)
    coarse, fine = extrapolate(onsets[0], onsets[1], 2.0), extrapolate(onsets[1], onsets[2], 2.0)
    assert abs(coarse - fine) < 1e-4, (onsets, coarse, fine)
