"""Supports (clamp, pin, slider) and point loads against beam theory: a tip-loaded cantilever, a
simply supported beam whose slider end draws in by the arc-length it gives up, and the pinned–pinned
Euler load from the Hessian of the compressed straight rod; point moments (a cantilever rolled into a
circular arc, a twisted rod), their exact derivatives, and a ramped load's quasi-static response."""

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import brentq

from dersim import finite_diff as fd
from dersim.equilibrium import newton_on_energy, static_scene
from dersim.equilibrium_run import static_equilibrium
from dersim.simulation import Simulation
from scenarios.build import scene_from_dict
from scenarios.errors import SceneError

B, EA = 1.0, 1e4  # soft bending stiffness and stretch stiffness of the strips (a = 50)


def strip(n: int, clamps: list, loads: list = (), stretch: float = 1e6, a: float = 50.0, **tables):
    return scene_from_dict({"rod": {"closed": False, "length": 1.0, "vertices": n},
                            "section": {"a": a, "b": B, "stretch_stiffness": stretch},
                            "boundary": {"clamp": clamps}, "load": list(loads),
                            "output": {"logs": []}, **tables})


def test_tip_loaded_cantilever() -> None:
    """δ = P L³/(3b) with L = 1 − h/2, the free length past the clamped first edge (N = 41)."""
    n, p = 41, 1e-3
    eq = static_equilibrium(strip(n, [{"end": "start"}], [{"vertex": -1, "force": [0.0, 0.0, -p]}]))
    tip = eq.sim.model.positions(eq.sim.q)[-1]
    free = 1.0 - 0.5 / (n - 1)
    assert -tip[2] == pytest.approx(p * free ** 3 / (3 * B), rel=5e-4)
    assert eq.energies["load"] == pytest.approx(p * tip[2], rel=1e-12)


def test_simply_supported_beam_on_a_pin_and_a_slider() -> None:
    """A midspan load P on a beam pinned at the start and on a slider (x free) at the end: midspan
    deflection P L³/(48b), and the slider draws in by ½∫w′² = P² L⁵/(960 b²) (N = 81)."""
    n, p = 81, 1e-2
    eq = static_equilibrium(strip(n, [{"end": "start", "kind": "pin"},
                                      {"end": "end", "kind": "slider", "free": ["x"]}],
                                  [{"vertex": (n - 1) // 2, "force": [0.0, 0.0, -p]}]))
    x = eq.sim.model.positions(eq.sim.q)
    assert -x[(n - 1) // 2, 2] == pytest.approx(p / (48 * B), rel=1e-3)
    assert 1.0 - x[-1, 0] == pytest.approx(p ** 2 / (960 * B ** 2), rel=1e-3)
    np.testing.assert_array_equal(x[0], [0.0, 0.0, 0.0])
    assert x[-1, 1] == x[-1, 2] == 0.0


def compressed_straight_rod(n: int, delta: float) -> tuple[float, float]:
    """The pinned–pinned straight rod shortened by δ in its exact equilibrium (vertices evenly spaced
    between the pins): (the lowest eigenvalue of the Hessian on the free DoFs, with θ_0 held against
    the twist's zero mode, and the compressive reaction on the moving pin)."""
    sim = Simulation(strip(n, [{"end": "start", "kind": "pin"},
                               {"end": "end", "kind": "pin",
                                "shortening": {"times": [0.0], "values": [delta]}}],
                           stretch=EA))
    model = sim.model
    q = sim.q.copy()
    q[model.fixed_dofs] = sim.control.fixed_values(0.0)
    x = model.positions(q)
    x[:] = x[0] + np.linspace(0.0, 1.0, n)[:, None] * (x[-1] - x[0])
    sim.system.set_rest_kappa(sim.control.rest_kappa(0.0))
    ev = sim.system.evaluate(q, True)
    free = np.setdiff1d(np.arange(model.n_dof), np.concatenate([model.fixed_dofs, [3]]))
    assert np.abs(ev.gradient[free]).max() < 1e-8
    hess = sp.csr_matrix((ev.hessian_data, sim.system.indices, sim.system.indptr),
                         shape=(model.n_dof, model.n_dof)).toarray()[np.ix_(free, free)]
    return float(np.linalg.eigvalsh(hess)[0]), float(-ev.gradient[4 * (n - 1)])


def pinned_buckling_load(n: int) -> float:
    guess = math.pi ** 2 * B / EA
    delta = brentq(lambda d: compressed_straight_rod(n, d)[0], 0.5 * guess, 1.5 * guess, xtol=1e-15)
    return compressed_straight_rod(n, delta)[1]


def test_pinned_pinned_euler_load() -> None:
    """N = 41, 81: the pins hold the end vertices only, so the free length is exactly 1 and the load
    converges at second order (fitted order 1.9–2.1) to the extensible Euler load P(1 − P/EA) = π² b,
    the Richardson limit within 1e-5 (it differs from the inextensible π² b by 0.1 %)."""
    a, b = pinned_buckling_load(41), pinned_buckling_load(81)
    exact = 0.5 * EA * (1.0 - math.sqrt(1.0 - 4 * math.pi ** 2 * B / EA))
    assert 1.9 <= math.log2(abs(a / exact - 1) / abs(b / exact - 1)) <= 2.1
    assert abs((4 * b - a) / 3 / exact - 1) < 1e-5
    assert abs(exact / (math.pi ** 2 * B) - 1) > 9e-4


@pytest.mark.parametrize("clamp, key, fragment", [
    ({"end": "end", "kind": "slider"}, "boundary.clamp[1].free", "one or two of x, y, z"),
    ({"end": "end", "kind": "slider", "free": ["x", "y", "z"]}, "boundary.clamp[1].free", "at least one"),
    ({"end": "end", "kind": "pin", "free": ["x"]}, "boundary.clamp[1].free", "is for kind = 'slider'"),
    ({"end": "end", "kind": "pin", "rotation": {"times": [0.0, 1.0], "values": [0.0, 1.0]}},
     "boundary.clamp[1].rotation", "is for kind = 'clamp'"),
    ({"end": "end", "kind": "hinge"}, "boundary.clamp[1].kind", "one of ['clamp', 'pin', 'slider']"),
])
def test_support_keys_are_checked(clamp: dict, key: str, fragment: str) -> None:
    with pytest.raises(SceneError) as err:
        strip(11, [{"end": "start"}, clamp])
    assert err.value.key == key and fragment in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("load, key, fragment", [
    ({"vertex": 11, "force": [1.0, 0.0, 0.0]}, "load[0].vertex", "[-11, 10]"),
    ({"force": [1.0, 0.0, 0.0]}, "load[0].vertex", "is required"),
    ({"vertex": 0, "force": [1.0, 0.0]}, "load[0].force", "a list of 3 finite numbers"),
    ({"vertex": 0, "torque": [1.0, 0.0]}, "load[0].torque", "a list of 3 finite numbers"),
    ({"vertex": 0, "force": [1.0, 0.0, 0.0], "times": [0.0, 1.0], "values": [1.0]}, "load[0].values",
     "as many entries as load[0].times"),
    ({"vertex": 0, "force": [1.0, 0.0, 0.0], "times": [1.0, 0.5], "values": [0.0, 1.0]}, "load[0].times[1]",
     "strictly increasing"),
])
def test_load_keys_are_checked(load: dict, key: str, fragment: str) -> None:
    with pytest.raises(SceneError) as err:
        strip(11, [{"end": "start"}], [load])
    assert err.value.key == key and fragment in str(err.value)


def test_a_scene_without_loads_has_no_load_effect() -> None:
    assert "load" not in Simulation(strip(11, [{"end": "start"}])).model.effects
    assert "load" in Simulation(strip(11, [{"end": "start"}], [{"vertex": -1}])).model.effects


def test_a_cantilever_turned_about_an_oblique_axis_turns_rigidly() -> None:
    """The clamp of a free cantilever turned by 1 rad about (1, 1, 1)/√3, slowly and damped: the rod
    follows as a rigid body, positions R·x₀ and directors R·d1₀, with no elastic energy left — which
    needs the clamped edge's twist to grow by (axis·t₀)·angle = angle/√3."""
    axis = np.ones(3) / math.sqrt(3.0)
    sim = Simulation(scene_from_dict({
        "rod": {"closed": False, "length": 1.0, "vertices": 21},
        "section": {"a": 20.0, "b": 1.0, "stretch_stiffness": 1e4},
        "effects": {"enabled": ["stretch", "bend", "twist", "damping"], "damping_mass": 2.0},
        "boundary": {"clamp": [{"end": "start", "rotation_axis": list(axis),
                                "rotation": {"times": [0.0, 4.0], "values": [0.0, 1.0], "smooth": True}}]},
        "time": {"duration": 12.0, "dt": 0.01, "integrator": "implicit_euler"},
        "output": {"logs": []}}))
    x0 = sim.model.positions(sim.q).copy()
    d1_0, _ = sim.material_frames()
    sim.run()
    c, s = math.cos(1.0), math.sin(1.0)
    rot = np.array([c * e + s * np.cross(axis, e) + (1 - c) * axis.dot(e) * axis for e in np.eye(3)]).T
    np.testing.assert_allclose(sim.model.positions(sim.q), x0 @ rot.T, atol=1e-4)
    d1, _ = sim.material_frames()
    np.testing.assert_allclose(d1, d1_0 @ rot.T, atol=1e-4)
    assert sim.energies()["elastic"] < 1e-7


def test_a_clamp_turned_about_the_soft_axis_bends_the_strip() -> None:
    """Clamped–clamped strip, the end clamp turned by φ = 10⁻⁴ about y through the end vertex (bending
    towards d1, stiffness b; small enough that the membrane strain is negligible). Each clamp holds an
    edge, so the beam runs between the edges' midpoints, L = 1 − h, and the turned one's midpoint also
    rises by hφ/2: with the beam element's end stiffness, ε = (bφ²/L³)(2L² + 3Lh + 3h²/2), which tends
    to 2bφ² as h → 0 (N = 81, 161)."""
    phi = 1e-4
    for n in (81, 161):
        scene = strip(n, [{"end": "start"}, {"end": "end", "rotation_axis": [0.0, 1.0, 0.0],
                                             "rotation": {"times": [0.0], "values": [phi]}}])
        sim = Simulation(scene)
        q = sim.q.copy()
        q[sim.model.fixed_dofs] = sim.control.fixed_values(0.0)
        eq = static_equilibrium(scene, q0=q)
        h = 1.0 / (n - 1)
        span = 1.0 - h
        expected = B * phi ** 2 / span ** 3 * (2 * span ** 2 + 3 * span * h + 1.5 * h ** 2)
        assert eq.energies["bend"] == pytest.approx(expected, rel=5e-4)
        assert eq.energies["twist"] < 1e-9 * eq.energies["bend"]


def test_a_pin_on_an_interior_vertex_carries_five_eighths_of_a_two_span_beam() -> None:
    """A strip on pins at both ends and at its middle vertex under its own weight q (two equal spans L):
    the middle support carries 10/8·qL = 0.625 q of the total load q, each end 3/16 q (N = 81)."""
    n, g = 81, 1e-3
    scene = scene_from_dict({"rod": {"closed": False, "length": 1.0, "vertices": n},
                             "section": {"a": 50.0, "b": B, "stretch_stiffness": 1e6},
                             "effects": {"enabled": ["stretch", "bend", "twist", "gravity"],
                                         "gravity": [0.0, 0.0, -g]},
                             "boundary": {"clamp": [{"end": "start", "kind": "pin"},
                                                    {"vertex": (n - 1) // 2, "kind": "pin"},
                                                    {"end": "end", "kind": "pin"}]},
                             "output": {"logs": []}})
    eq = static_equilibrium(scene)
    grad = eq.sim.system.evaluate(eq.sim.q, False).gradient
    reaction = [grad[4 * v + 2] for v in (0, (n - 1) // 2, n - 1)]
    np.testing.assert_allclose(reaction, [3 / 16 * g, 10 / 16 * g, 3 / 16 * g], rtol=2e-3)
    assert eq.sim.model.positions(eq.sim.q)[(n - 1) // 2, 2] == 0.0


@pytest.mark.parametrize("support, key, fragment", [
    ({"vertex": 5}, "boundary.clamp[1].vertex", "set kind = 'pin' or 'slider'"),
    ({"vertex": 5, "kind": "pin", "end": "end"}, "boundary.clamp[1].end", "is not used with vertex"),
    ({"vertex": 11, "kind": "pin"}, "boundary.clamp[1].vertex", "[-11, 10]"),
    ({"kind": "pin"}, "boundary.clamp[1].end", "is required"),
    ({"vertex": 0, "kind": "pin"}, "boundary.clamp[1].vertex", "each vertex may be held once"),
])
def test_vertex_supports_are_checked(support: dict, key: str, fragment: str) -> None:
    with pytest.raises(SceneError) as err:
        strip(11, [{"vertex": 0, "kind": "pin"}, support])
    assert err.value.key == key and fragment in str(err.value)


# -- point moments ----------------------------------------------------------------------------------

def test_moment_derivatives_match_finite_differences() -> None:
    """The load effect alone (moments on an end edge, an interior vertex's two edges and the other end,
    a force) at a configuration away from the initial one and from the step start (swing, twist and
    the frames' holonomy all non-zero): gradient and Hessian against central differences, Hessian
    symmetric (the moment is conservative)."""
    sim = Simulation(strip(6, [], [{"vertex": 0, "torque": [0.3, -0.2, 0.5]},
                                   {"vertex": 2, "torque": [0.1, 0.7, -0.4], "force": [0.1, 0.2, 0.3]},
                                   {"vertex": -1, "torque": [-0.6, 0.2, 0.9]}],
                           stretch=1e2, a=2.0, effects={"enabled": []}))
    assert sim.model.effects == ("load",)
    system, n = sim.system, sim.model.n_dof
    rng = np.random.default_rng(3)
    system.commit(sim.q + 0.3 * rng.standard_normal(n))
    q = sim.system.frames.geometry.q.numpy().copy() + 0.05 * rng.standard_normal(n)

    def hessian(x):
        ev = system.evaluate(x, True)
        return sp.csr_matrix((ev.hessian_data.copy(), system.indices, system.indptr), shape=(n, n))

    fd.check_gradient(lambda x: system.evaluate(x, False).energy,
                      lambda x: system.evaluate(x, False).gradient.copy(), q, n_dirs=4)
    fd.check_hessian(lambda x: system.evaluate(x, False).gradient.copy(), hessian, q, n_dirs=4)
    dense = hessian(q).toarray()
    assert np.abs(dense - dense.T).max() < 1e-12 * np.abs(dense).max()


def polygon_radius(moment: float, n: int) -> tuple[float, float]:
    """The discrete cantilever under an end moment M about its soft axis: every free vertex turns by
    the same φ, b·2 tan(φ/2)/cos²(φ/2) = M h (∂/∂φ of ½ b (2 tan(φ/2))²/h), so the vertices lie on a
    circle of radius h/(2 sin(φ/2)); (that radius, φ)."""
    h = 1.0 / (n - 1)
    phi = brentq(lambda p: 2 * B * math.tan(p / 2) / math.cos(p / 2) ** 2 - moment * h, 0.0, 3.0)
    return h / (2 * math.sin(phi / 2)), phi


@pytest.mark.parametrize("tip", [1.5, 3.0])
def test_an_end_moment_rolls_a_cantilever_into_a_circle(tip: float) -> None:
    """A moment M about the width axis at the tip of a cantilever (N = 41) bends it into an arc of
    radius b/M (constant curvature M/b), to any tip angle below π: here 1.5 and 3.0 rad. The
    discrete equilibrium is the regular polygon of ``polygon_radius`` to the solver's tolerance, and
    its radius is b/M to O(h²): r M/b = cos⁻³(φ/2) (1 + 5.5×10⁻⁴ at tip angle 1.5, 1 + 2.2×10⁻³
    at 3). Found by continuation in the load's schedule (four equal increments of the factor, static
    solves at t = ¼, ½, ¾, 1): the schedule's factor reaches the effect through the Control.
    EA = 10⁴: a pure moment stretches nothing."""
    n = 41
    moment = tip * B * (n - 1) / (n - 2)
    scene = strip(n, [{"end": "start"}], [{"vertex": -1, "torque": [0.0, moment, 0.0],
                                            "times": [0.0, 1.0], "values": [0.0, 1.0]}], stretch=1e4)
    sim = Simulation(static_scene(scene))
    q = sim.q
    for t in (0.25, 0.5, 0.75, 1.0):
        sim.control.drive(sim.system, t)
        q = newton_on_energy(sim.system, sim.model, q, sim.model.fixed_dofs, 1e-10, 200).q
        sim.system.commit(q)
    x = sim.model.positions(q)
    assert np.abs(x[:, 1]).max() == 0.0
    xz = x[1:, [0, 2]]  # the free vertices (vertex 0 and 1 are clamped; 1 starts the arc)
    design = np.c_[2 * xz, np.ones(len(xz))]
    cx, cz, c = np.linalg.lstsq(design, (xz ** 2).sum(axis=1), rcond=None)[0]
    radius = math.sqrt(c + cx * cx + cz * cz)
    assert np.abs(np.hypot(xz[:, 0] - cx, xz[:, 1] - cz) - radius).max() < 1e-9 * radius
    discrete, phi = polygon_radius(moment, n)
    assert radius == pytest.approx(discrete, rel=1e-8)
    end = x[-1] - x[-2]
    assert math.atan2(-end[2], end[0]) == pytest.approx((n - 2) * phi, rel=1e-8)
    # r M/b = cos⁻³(φ/2) = 1 + 3φ²/8 + …: the arc of radius b/M as h → 0 (φ = Mh/b + O(h³))
    assert radius * moment / B == pytest.approx(math.cos(phi / 2) ** -3, rel=1e-8)
    assert 0.37 * phi ** 2 < radius * moment / B - 1 < 0.38 * phi ** 2


def test_a_twisting_moment_turns_the_end_by_tl_over_gj() -> None:
    """A moment T along the axis of a straight cantilever (a = b, N = 21): the end's material frame
    turns by θ = T L/GJ, L = 1 − h the distance from the clamped edge to the loaded one (GJ = 1), the
    rod stays straight, ε_twist = ½ T θ and the moment's potential is −T θ; up to 2.4 rad."""
    n = 21
    for torque in (0.5, 2.5):
        eq = static_equilibrium(strip(n, [{"end": "start"}], [{"vertex": -1, "torque": [torque, 0.0, 0.0]}],
                                      stretch=1e4, a=B))
        model, q = eq.sim.model, eq.sim.q
        theta = q[4 * np.arange(model.n_edges) + 3]
        turn = torque * (1.0 - 1.0 / (n - 1))
        assert theta[-1] - theta[0] == pytest.approx(turn, rel=1e-12)
        d1, _ = eq.sim.material_frames()
        assert math.atan2(np.cross(d1[0], d1[-1])[0], d1[0] @ d1[-1]) == pytest.approx(turn, rel=1e-12)
        assert np.abs(model.positions(q)[:, 1:]).max() < 1e-12
        assert eq.energies["twist"] == pytest.approx(0.5 * torque * turn, rel=1e-12)
        assert eq.energies["load"] == pytest.approx(-torque * turn, rel=1e-12)


def test_a_ramped_load_tracks_the_static_response() -> None:
    """A tip force ramped 0 → P over T = 8, then held, on a mass-damped cantilever (α = 2, N = 21,
    generalized-α, h = 0.02; linear regime, δ/L = 3×10⁻⁴). The quasi-static response of
    M ẍ + αM ẋ + K x = F t/T is x = K⁻¹F t/T − α K⁻¹ M K⁻¹ F/T (exact for the linear ramp): the run
    follows it to 3×10⁻³ of the static deflection once the start's transient has decayed (t ≥ 4; the
    lag itself is 3.6 % of it at t = 4), and after the hold sits at the static deflection to 10⁻³."""
    n, p, ramp, alpha = 21, 1e-3, 8.0, 2.0
    load = {"vertex": -1, "force": [0.0, 0.0, -p]}
    dynamics = {"effects": {"enabled": ["stretch", "bend", "twist", "damping"], "damping_mass": alpha},
                "time": {"duration": 12.0, "dt": 0.02, "integrator": "generalized_alpha", "adaptive": False}}
    scene = strip(n, [{"end": "start"}], [{**load, "times": [0.0, ramp], "values": [0.0, 1.0]}],
                  stretch=1e4, **dynamics)
    sim = Simulation(scene)
    model, tip = sim.model, 4 * (n - 1) + 2
    ev = sim.system.evaluate(sim.q, True)
    free = np.setdiff1d(np.arange(model.n_dof), model.fixed_dofs)
    K = sp.csr_matrix((ev.hessian_data.copy(), sim.system.indices, sim.system.indptr),
                      shape=(model.n_dof, model.n_dof)).toarray()[np.ix_(free, free)]
    force = np.zeros(model.n_dof)
    force[tip] = -p
    static = np.linalg.solve(K, force[free])
    lag = alpha * np.linalg.solve(K, model.mass_diagonal[free] * static)
    at = list(free).index(tip)
    static_tip = static_equilibrium(strip(n, [{"end": "start"}], [load], stretch=1e4)).sim.q[tip]
    assert static_tip == pytest.approx(static[at], rel=1e-6)
    frames = []
    sim.on_frame = lambda s: frames.append((s.t, s.q[tip]))
    sim.run()
    for t, z in frames:
        if 4.0 <= t <= ramp:
            assert abs(z - (static[at] * t - lag[at]) / ramp) < 3e-3 * abs(static[at]), (t, z)
    assert abs(lag[at]) / (4.0 * abs(static[at])) > 0.03  # the lag matters at the 3×10⁻³ checked
    assert frames[-1][0] == pytest.approx(12.0) and abs(frames[-1][1] / static[at] - 1) < 1e-3


def test_an_si_twisting_moment_turns_the_end_by_tl_over_gj() -> None:
    """A steel rod (radius 1 mm, 0.3 m, G = 80 GPa) twisted by 0.05 N·m at its tip: the moment is given
    in N·m (units force·length) and the end turns by T L/(G J), J = π r⁴/2, L = 0.3 m − h."""
    import dersim

    shear, r, length, n, torque = 80e9, 1e-3, 0.3, 21, 0.05
    scene = dersim.make_scene(rod={"closed": False, "length": length, "vertices": n},
                              section={"shape": "circle", "radius": r, "youngs_modulus": 200e9,
                                       "shear_modulus": shear, "mass_density": 7850.0},
                              boundary={"clamp": [{"end": "start"}]},
                              load=[{"vertex": -1, "torque": [torque, 0.0, 0.0]}], output={"logs": []})
    q = static_equilibrium(scene).sim.q
    turn = q[4 * (n - 2) + 3] - q[3]
    assert turn == pytest.approx(torque * (length - length / (n - 1)) / (shear * math.pi * r ** 4 / 2),
                                 rel=1e-9)
