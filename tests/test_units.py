"""Scenes in SI (scenarios.physical): the SI scene is its nondimensional twin, results come back in SI,
and an SI cantilever sags as Euler–Bernoulli says."""

import math

import numpy as np
import pytest

import dersim
from scenarios.errors import SceneError
from scenarios.physical import units_factor
from scenarios.schema import SCHEDULE, TABLES

# a polymer strip, 200 mm × 10 mm × 0.5 mm
E, G, RHO, L, W, T = 2.0e9, 0.75e9, 1200.0, 0.2, 0.01, 5e-4
LAMBDA = 0.3228


def si_strip(**extra):
    tables = {
        "rod": {"closed": False, "length": L, "vertices": 31},
        "section": {"youngs_modulus": E, "shear_modulus": G, "mass_density": RHO, "width": W,
                    "thickness": T},
        "effects": {"enabled": ["stretch", "bend", "twist", "gravity", "damping"], "damping_mass": 5.0},
        "boundary": {"clamp": [{"end": "start"},
                               {"end": "end", "shortening": {"times": [0.0, 0.05], "values": [0.0, -1e-5]},
                                "rotation": {"times": [0.0, 0.05], "values": [0.0, 0.3]}}]},
        "initial": {"perturbation": 1e-4, "seed": 3},
        "time": {"duration": 0.05, "dt": 1e-4, "adaptive": False, "integrator": "implicit_euler"},
        "output": {"logs": []}}
    for k, v in extra.items():
        tables[k] = {**tables[k], **v}
    return dersim.make_scene(**tables)


def nondimensional_twin():
    """The same strip written in the nondimensional units by hand: ℓ = L, GJ = λ G W T³, ρA = ρ W T,
    T₀ = ℓ² √(ρA/GJ)."""
    nu = E / (2 * G) - 1
    gj, rho_a = LAMBDA * G * W * T ** 3, RHO * W * T
    t0 = L ** 2 * math.sqrt(rho_a / gj)
    scene = dersim.make_scene(
        rod={"closed": False, "length": 1.0, "vertices": 31},
        section={"width": W / L, "width_to_thickness": W / T, "poisson": nu,
                 "stretch_stiffness": E * W * T / gj * L ** 2},
        effects={"enabled": ["stretch", "bend", "twist", "gravity", "damping"],
                 "damping_mass": 5.0 * t0, "gravity": [0.0, 0.0, -9.81 * t0 ** 2 / L]},
        boundary={"clamp": [{"end": "start"},
                            {"end": "end", "shortening": {"times": [0.0, 0.05 / t0],
                                                          "values": [0.0, -1e-5 / L]},
                             "rotation": {"times": [0.0, 0.05 / t0], "values": [0.0, 0.3]}}]},
        initial={"perturbation": 1e-4 / L, "seed": 3},
        time={"duration": 0.05 / t0, "dt": 1e-4 / t0, "adaptive": False, "integrator": "implicit_euler"},
        output={"logs": []})
    return scene, t0, gj / L


def leaves(x, key=""):
    if isinstance(x, dict):
        return [kv for k, v in x.items() for kv in leaves(v, f"{key}.{k}")]
    if isinstance(x, (list, tuple)):
        return [kv for i, v in enumerate(x) for kv in leaves(v, f"{key}[{i}]")]
    return [(key, x)]


def test_an_si_scene_is_its_nondimensional_twin() -> None:
    """Same scene numbers to round-off, and the runs agree to round-off once scaled: positions in
    metres = ℓ × the twin's, times in seconds = T × the twin's, energies in joules = GJ/ℓ × the twin's.
    Fixed steps: an adaptive run's accept/reject decisions are thresholds, so a round-off difference
    can change its step sequence, and two such runs then differ by their integration error."""
    import dataclasses

    si = si_strip()
    twin, t0, energy = nondimensional_twin()
    assert (si.units.system, twin.units.system) == ("SI", "nondimensional")
    assert si.units.length == L and si.units.time == pytest.approx(t0, rel=1e-15)
    a = dict(leaves(dataclasses.asdict(dataclasses.replace(si, units=twin.units, name=twin.name))))
    b = dict(leaves(dataclasses.asdict(twin)))
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(b[k], (int, float)) and not isinstance(b[k], bool):
            assert a[k] == pytest.approx(b[k], rel=1e-13, abs=1e-300), k
        else:  # names, choices, flags, absent values: equal (pytest ≥ 9.2's approx takes numbers only)
            assert a[k] == b[k], k
    run_si, run_twin = dersim.Simulation(si), dersim.Simulation(twin)
    for when in (0.02, 0.05):
        s, n = run_si.advance_to(when), run_twin.advance_to(when / t0)
        assert s.t == when
        np.testing.assert_allclose(s.positions, n.positions * L, rtol=0, atol=1e-13 * L)
        np.testing.assert_allclose(s.velocities, n.velocities * L / t0, rtol=0,
                                   atol=1e-9 * np.abs(s.velocities).max())
        np.testing.assert_allclose(s.d1, n.d1, atol=1e-10)
        e_si, e_twin = run_si.energies(), run_twin.energies()
        for k in e_si:
            assert e_si[k] == pytest.approx(e_twin[k] * energy, rel=1e-8, abs=1e-12 * energy), k
    assert np.abs(s.positions[:, 2]).max() > 1e-4  # the clamp rotation and gravity moved it


def test_si_cantilever_sags_as_euler_bernoulli() -> None:
    """A steel rod, radius 1 mm, 0.3 m long, clamped at one end under standard gravity and damped to
    rest: tip deflection ρA g L⁴/(8EI) (in metres), L = 0.3 m − h/2 the free length past the clamped
    first edge."""
    e, rho, r, length, n = 200e9, 7850.0, 1e-3, 0.3, 41
    sim = dersim.Simulation(dersim.make_scene(
        rod={"closed": False, "length": length, "vertices": n},
        section={"shape": "circle", "radius": r, "youngs_modulus": e, "poisson": 0.3,
                 "mass_density": rho},
        effects={"enabled": ["stretch", "bend", "twist", "gravity", "damping"], "damping_mass": 200.0},
        boundary={"clamp": [{"end": "start"}]},
        time={"duration": 0.6, "dt": 1e-3, "integrator": "implicit_euler"},
        output={"logs": []}))
    state = sim.advance_to(0.6)
    ei, rho_a = e * math.pi * r ** 4 / 4, rho * math.pi * r ** 2
    free = length - 0.5 * length / (n - 1)
    expected = rho_a * 9.81 * free ** 4 / (8 * ei)
    assert -state.positions[-1, 2] == pytest.approx(expected, rel=2e-3)
    assert state.positions[-1, 0] == pytest.approx(length, rel=1e-4)
    omega_1 = 1.8751 ** 2 * math.sqrt(ei / rho_a) / free ** 2
    assert abs(state.velocities).max() / omega_1 < 1e-4 * expected  # at rest: what still moves is tiny


def test_every_dimension_in_the_schema_converts() -> None:
    from scenarios.units import UnitsSpec

    units = UnitsSpec(system="SI", length=2.0, time=3.0, mass=5.0)
    si_only = ("youngs_modulus", "shear_modulus", "mass_density")
    for table, keys in {**TABLES, "schedule": SCHEDULE}.items():
        for name, key in keys.items():
            if name not in si_only and key.units != "units of the driven quantity":
                assert units_factor(key.units, units) > 0.0, f"{table}.{name}"


@pytest.mark.parametrize("section, key, fragment", [
    ({"youngs_modulus": 1e9, "width": 0.01, "thickness": 1e-3}, "section.mass_density", "is required"),
    ({"youngs_modulus": 1e9, "mass_density": 1e3, "width": 0.01, "thickness": 1e-3, "a": 2.0},
     "section.a", "is nondimensional"),
    ({"youngs_modulus": 1e9, "mass_density": 1e3, "width": 0.01, "thickness": 1e-3, "poisson": 0.3,
      "shear_modulus": 4e8}, "section.shear_modulus", "conflicts with section.poisson"),
    ({"youngs_modulus": 1e9, "mass_density": 1e3, "width": 0.01, "thickness": 1e-3,
      "shear_modulus": 2e8}, "section.shear_modulus", "(-1, 0.5]"),
    ({"youngs_modulus": 1e9, "mass_density": 1e3}, "section.width", "is required in an SI section"),
    ({"youngs_modulus": -1.0}, "section.youngs_modulus", "(0, inf)"),
    ({"mass_density": 1e3}, "section.mass_density", "only in an SI section"),
])
def test_si_section_errors(section: dict, key: str, fragment: str) -> None:
    with pytest.raises(SceneError) as err:
        dersim.make_scene(rod={"closed": False, "length": 0.1}, section=section)
    assert err.value.key == key and fragment in str(err.value) and "\n" not in str(err.value)


def test_si_errors_give_the_value_in_si() -> None:
    with pytest.raises(SceneError) as err:
        si_strip(time={"dt": 0.1})
    assert err.value.key == "time.dt" and err.value.value == pytest.approx(0.1, rel=1e-12)
    assert "nondimensional units: length 0.2 m" in str(err.value)
    with pytest.raises(SceneError, match="rod.length"):
        dersim.make_scene(rod={"closed": False}, section={"youngs_modulus": 1e9, "mass_density": 1e3,
                                                           "width": 0.01, "thickness": 1e-3})
