"""Dynamics against mechanics: momentum and energy laws, vibration and buckling of strips, settling.

Each test states its resolution; tolerances are the issue's (1 % for frequencies, buckling and energy
drift), not widened to pass.
"""

import math

import numpy as np

from dersim.simulation import Simulation
from scenarios.build import scene_from_dict
from shared_scenes import cantilever


def ring_scene(**tables):
    data = {"rod": {"closed": True, "length": 1.0, "vertices": 40},
            "section": {"a": 2.0, "b": 1.0, "stretch_stiffness": 1.0e3},
            "rest": {"overcurvature": 1.0},
            "initial": {"shape": "circle"},
            "effects": {"enabled": ["stretch", "bend", "twist"]},
            "time": {"duration": 1.0, "dt": 1e-3, "integrator": "implicit_midpoint", "adaptive": False},
            "output": {"logs": []}}
    for k, v in tables.items():
        data[k] = {**data.get(k, {}), **v}
    return scene_from_dict(data, name="test_ring")


def momenta(sim):
    model = sim.model
    x = model.positions(sim.q)
    v = model.positions(sim.v)
    m = model.vertex_mass[:, None]
    linear = (m * v).sum(axis=0)
    angular = (m * np.cross(x, v)).sum(axis=0)
    d1, d2 = sim.material_frames()
    t = np.cross(d1, d2)
    angular = angular + (model.edge_inertia * model.thetas(sim.v))[:, None].T @ t
    return linear, angular.ravel()


def give_ring_velocity(sim, amplitude=0.05, seed=0):
    """A smooth, generic initial velocity: low Fourier modes in all directions plus a spin."""
    rng = np.random.default_rng(seed)
    phase = 2 * np.pi * sim.model.s
    v = np.zeros((sim.model.n_vertices, 3))
    for k in range(0, 4):
        v += np.outer(np.cos(k * phase), rng.normal(size=3)) + np.outer(np.sin(k * phase), rng.normal(size=3))
    sim.model.positions(sim.v)[:] = amplitude * v
    sim.model.thetas(sim.v)[:] = amplitude * rng.normal(size=sim.model.n_edges)


def angular_drift(width, steps=300, h=2e-3):
    sim = Simulation(ring_scene(rest={"overcurvature": 1.5}, section={"width": width}))
    give_ring_velocity(sim)
    p0, l0 = momenta(sim)
    for _ in range(steps):
        sim.advance(h)
    p1, l1 = momenta(sim)
    return np.linalg.norm(p1 - p0) / np.linalg.norm(p0), np.linalg.norm(l1 - l0) / np.linalg.norm(l0)


def test_free_ring_conserves_linear_and_angular_momentum():
    """A free, prestressed ring (O_c = 1.5) with a generic velocity, implicit midpoint, no damping.

    Linear momentum is conserved to round-off. Angular momentum L = Σ m x × v + Σ I θ̇ t is conserved
    up to the cross-section's rotational kinetic energy that DER neglects (½ I θ̇² is not invariant
    under the rotation θ → θ + ω·t), so its drift must vanish like I ∝ width²: it falls by 4 when the
    width halves, and is below 10⁻⁴ of L at width 0.0125.
    """
    drifts = [angular_drift(w) for w in (0.05, 0.025, 0.0125)]
    for linear, _ in drifts:
        assert linear < 1e-10
    angular = np.array([a for _, a in drifts])
    assert np.allclose(angular[:-1] / angular[1:], 4.0, rtol=0.1)
    assert angular[-1] < 1e-4


def test_midpoint_energy_bounded_over_100_periods():
    """Ring at O_c = 1 (stress free), ovalized by a small velocity; slowest in-plane mode n = 2 has
    ω² = (a/R⁴) n²(n²−1)²/(n²+1) for unit mass per length; 40 steps per period, 100 periods."""
    a, radius = 2.0, 1.0 / (2 * np.pi)
    omega = math.sqrt(a / radius ** 4 * 4 * 9 / 5)
    period = 2 * np.pi / omega
    h = period / 40
    sim = Simulation(ring_scene(time={"dt": h}))
    phase = 2 * np.pi * sim.model.s
    x = sim.model.positions(sim.q) - np.array([0.0, radius, 0.0])
    radial = x / np.linalg.norm(x, axis=1, keepdims=True)
    sim.model.positions(sim.v)[:] = 0.02 * np.cos(2 * phase)[:, None] * radial
    sim.model.positions(sim.v)[:, 2] = 0.02 * np.sin(3 * phase)
    e0 = sum(sim.energies()[k] for k in ("stretch", "bend", "twist", "kinetic"))
    worst = 0.0
    for _ in range(100 * 40):
        sim.advance(h)
        if sim.stats.steps % 20 == 0:
            e = sum(sim.energies()[k] for k in ("stretch", "bend", "twist", "kinetic"))
            worst = max(worst, abs(e - e0) / e0)
    assert worst < 0.01




BETA1 = 1.8751040687119611  # first root of cos β cosh β = −1


def cantilever_omega(vertices: int, per_period: int = 100, periods: float = 3.0) -> float:
    """ω₁ of the clamped–free strip (b = 1, length 1) released from the continuum first mode shape with
    a 1e-4 tip deflection in the soft direction z: a least-squares harmonic fit of the tip, mapped
    through the implicit midpoint rule's exact dispersion tan(ω̃h/2) = ωh/2."""
    from scipy.optimize import minimize_scalar

    sim = Simulation(cantilever(vertices, "implicit_midpoint"))
    sigma = (math.cosh(BETA1) + math.cos(BETA1)) / (math.sinh(BETA1) + math.sin(BETA1))
    x = BETA1 * sim.model.s
    q = sim.q.copy()
    sim.model.positions(q)[:, 2] = 1e-4 * (np.cosh(x) - np.cos(x) - sigma * (np.sinh(x) - np.sin(x)))
    sim.reset_state(q)
    h = 2 * math.pi / BETA1 ** 2 / per_period
    tip = []
    for _ in range(int(periods * per_period)):
        sim.advance(h)
        tip.append((sim.t, sim.model.positions(sim.q)[-1, 2]))
    t, z = np.array(tip).T

    def misfit(w):
        basis = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
        return float(np.sum((basis @ np.linalg.lstsq(basis, z, rcond=None)[0] - z) ** 2))

    w0 = BETA1 ** 2
    w = minimize_scalar(misfit, bounds=(0.85 * w0, 1.15 * w0), method="bounded",
                        options={"xatol": 1e-12}).x
    return 2.0 / h * math.tan(0.5 * w * h)


def test_cantilever_first_frequency_converges_to_euler_bernoulli():
    """N = 21, 41, 81: ω₁ converges at first order (the discrete clamp sits half an edge in, and
    ω ∝ L⁻²; fitted order within 0.8–1.3) and the h → 0 limit (Richardson with the h and h² terms
    removed) is the continuum ω₁ = β₁² √b = 3.5160 within 1e-4 (observed 2e-6; the margin covers the
    O(h³) remainder and the fit), while the finest mesh alone is still > 1 % off."""
    a, b, c = (cantilever_omega(n) for n in (21, 41, 81))
    assert 0.8 <= math.log2((a - b) / (b - c)) <= 1.3
    exact = BETA1 ** 2
    assert abs((8 * c - 6 * b + a) / 3 / exact - 1) < 1e-4
    assert abs(c / exact - 1) > 1e-2


STRIP_B, STRIP_KS = 1.0, 1e4  # the clamped strip's soft bending stiffness b and stretch stiffness EA


def clamped_strip(n: int, shortening: dict, **tables):
    """The clamped–clamped straight strip of length 1 (a = 50, b = 1, EA = 10⁴), its end clamp moved
    towards the start by ``shortening`` (a schedule)."""
    data = {"rod": {"closed": False, "length": 1.0, "vertices": n},
            "section": {"a": 50.0, "b": STRIP_B, "stretch_stiffness": STRIP_KS},
            "rest": {"overcurvature": 0.0}, "initial": {"shape": "straight"},
            "effects": {"enabled": ["stretch", "bend", "twist"]},
            "boundary": {"clamp": [{"end": "start"}, {"end": "end", "shortening": shortening}]},
            "time": {"duration": 1.0, "dt": 0.01}, "output": {"logs": []}}
    for key, value in tables.items():
        data[key] = {**data.get(key, {}), **value}
    return scene_from_dict(data, name="test_buckling")


def compressed_straight_strip(n: int, delta: float) -> tuple[float, float]:
    """The straight strip shortened by δ, in its exact equilibrium (the free vertices evenly spaced
    between the clamps' inner vertices: uniform stretch, no bending): (the lowest eigenvalue of the
    free-DoF Hessian, the compressive reaction on the moving clamp)."""
    import scipy.sparse as sp

    sim = Simulation(clamped_strip(n, {"times": [0.0], "values": [delta]}))
    model = sim.model
    q = sim.q.copy()
    q[model.fixed_dofs] = sim.control.fixed_values(0.0)
    x = model.positions(q)
    x[1:n - 1] = x[1] + np.linspace(0.0, 1.0, n - 2)[:, None] * (x[n - 2] - x[1])
    sim.system.set_rest_kappa(sim.control.rest_kappa(0.0))
    ev = sim.system.evaluate(q, True)
    free = np.setdiff1d(np.arange(model.n_dof), model.fixed_dofs)
    assert np.abs(ev.gradient[free]).max() < 1e-8  # an equilibrium
    K = sp.csr_matrix((ev.hessian_data, sim.system.indices, sim.system.indptr),
                      shape=(model.n_dof, model.n_dof)).toarray()[np.ix_(free, free)]
    return float(np.linalg.eigvalsh(K)[0]), float(-(ev.gradient[4 * (n - 1)] + ev.gradient[4 * (n - 2)]))


def discrete_buckling_load(n: int) -> float:
    """The compressive reaction at which the straight strip's Hessian loses positive definiteness."""
    from scipy.optimize import brentq

    guess = 4 * math.pi ** 2 * STRIP_B / STRIP_KS
    delta = brentq(lambda d: compressed_straight_strip(n, d)[0], 0.5 * guess, 1.5 * guess, xtol=1e-15)
    return compressed_straight_strip(n, delta)[1]


def extensible_euler_load() -> float:
    """The continuum clamped–clamped load of the extensible strip (b = 1, EA = 10⁴, L = 1): with the
    curvature measured per reference length, as DER's is, the compressed strip buckles when
    P (1 − P/EA) = 4π² b / L², i.e. P = EA (1 − √(1 − 16π² b/EA)) / 2 = 4π² b (1 + 0.00398)."""
    return 0.5 * STRIP_KS * (1.0 - math.sqrt(1.0 - 16 * math.pi ** 2 * STRIP_B / STRIP_KS))


def test_clamped_buckling_load_converges_to_the_continuum_value():
    """N = 41, 81, 161: the discrete buckling load (the Hessian of the exactly compressed straight strip
    turns indefinite) converges at first order (the discrete clamps hold two vertices, so the free
    length is 1 − O(h); fitted order within 0.9–1.1) and its h → 0 limit (Richardson, h and h² terms
    removed) is the extensible Euler load within 1e-4 (observed 2e-5; the margin covers the O(h³)
    remainder), which differs from the inextensible 4π² b by 0.4 %; the finest mesh alone is still
    > 1 % off."""
    a, b, c = (discrete_buckling_load(n) for n in (41, 81, 161))
    assert 0.9 <= math.log2((a - b) / (b - c)) <= 1.1
    exact = extensible_euler_load()
    assert abs((8 * c - 6 * b + a) / 3 / exact - 1) < 1e-4
    assert abs(c / exact - 1) > 1e-2


def test_clamped_strip_buckles_at_the_discrete_buckling_load():
    """Clamped–clamped strip, N = 61, slowly shortened with damping. The compressive reaction on the
    moving clamp, read from the residual on its DoFs, follows EA δ/(1 − 2h) (the clamps hold vertices
    1 and N − 2, so the stretched length is 1 − 2h) until the strip buckles out of plane, then a nearly
    flat post-buckling line; that line, fitted over 2–4 δ_cr and evaluated at δ_cr, is the dynamic
    buckling load. It equals the static one of the same mesh (the Hessian test above, whose
    convergence to the continuum that test shows) within 1e-3 (observed 4e-4: the ramp's lag and the
    post-buckling line's curvature)."""
    from scenarios.schedule import evaluate

    n = 61
    h_edge = 1.0 / (n - 1)
    static_load = discrete_buckling_load(n)
    delta_cr = static_load * (1.0 - 2 * h_edge) / STRIP_KS
    scene = clamped_strip(n, {"times": [0.0, 40.0], "values": [0.0, 4 * delta_cr]},
                          initial={"perturbation": 1e-5},
                          effects={"enabled": ["stretch", "bend", "twist", "damping"], "damping_mass": 4.0},
                          time={"duration": 40.0, "dt": 0.02, "dt_max": 0.05, "integrator": "implicit_euler"},
                          output={"logs": [], "stride": 5})
    samples = []

    def reaction(s):
        grad = s.system.evaluate(s.q, False).gradient
        shortening = evaluate(s.scene.boundary.clamps[1].shortening, s.t)
        samples.append((shortening, -(grad[4 * (n - 1)] + grad[4 * (n - 2)])))

    sim = Simulation(scene, on_frame=reaction)
    sim.run()
    delta, force = np.array(samples).T
    post = delta >= 2 * delta_cr
    slope, intercept = np.polyfit(delta[post], force[post], 1)
    load = intercept + slope * delta_cr
    assert abs(load / static_load - 1) < 1e-3
    pre = (delta > 0.2 * delta_cr) & (delta < 0.8 * delta_cr)
    assert np.allclose(force[pre], STRIP_KS * delta[pre] / (1.0 - 2 * h_edge), rtol=1e-3)
    assert np.max(np.abs(sim.model.positions(sim.q)[:, 2])) > 0.02  # it did buckle out of plane


def rigid_modes(sim):
    """(n_dof, 6) orthonormal basis of the infinitesimal rigid motions: translations, and rotations
    δx = ω × x with δθ = ω·t (the material frames rotate rigidly)."""
    model = sim.model
    x = model.positions(sim.q)
    d1, d2 = sim.material_frames()
    t = np.cross(d1, d2)
    modes = np.zeros((model.n_dof, 6))
    for k in range(3):
        e = np.eye(3)[k]
        model.positions(modes[:, k])[:] = e
        model.positions(modes[:, 3 + k])[:] = np.cross(e, x)
        model.thetas(modes[:, 3 + k])[:] = t @ e
    q, _ = np.linalg.qr(modes)
    return q


def test_creased_annulus_settles_into_a_stable_state():
    """The library's one-crease annulus (O_c = 0.7, γ = 90°) from a perturbed circle: the crease
    forms violently at the grid scale, then damping brings the rod to rest. It must finish without
    NaN, its kinetic energy must decay to rest, and the final state must be stable: the Hessian,
    rigid modes removed, positive definite."""
    from scenarios.loader import load_scene
    import scipy.sparse as sp

    sim = Simulation(load_scene("annulus_1crease_bistable", ["output.logs=[]"]))
    e_start = sim.energies()["elastic"]
    kinetic = []
    sim.on_frame = lambda s: kinetic.append(s.kinetic_energy())
    sim.run()
    assert np.all(np.isfinite(sim.q))
    assert max(kinetic) > 1e-3
    assert kinetic[-1] < 1e-10 * max(kinetic)
    assert sim.energies()["elastic"] < 0.1 * e_start
    ev = sim.system.evaluate(sim.q, True)
    n = sim.model.n_dof
    K = sp.csr_matrix((ev.hessian_data, sim.system.indices, sim.system.indptr), shape=(n, n)).toarray()
    R = rigid_modes(sim)
    Z = np.linalg.svd(np.eye(n) - R @ R.T)[0][:, : n - 6]
    lowest = np.linalg.eigvalsh(Z.T @ K @ Z)[0]
    assert lowest > 0.0
    assert np.max(np.abs(ev.gradient)) < 1e-6 * np.max(np.abs(np.diag(K)))
