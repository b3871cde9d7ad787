"""summary.json of an SI scene: its times and energies also in seconds and joules (the ``si`` block)."""

import json
import math

import pytest

import dersim
from dersim.run import run_scene

E, RHO, R, LENGTH, N = 200e9, 7850.0, 1e-3, 0.3, 41  # a steel rod, radius 1 mm, 0.3 m (docs/api.md)


def cantilever(**section):
    return dersim.make_scene(
        rod={"closed": False, "length": LENGTH, "vertices": N},
        section=section,
        effects={"enabled": ["stretch", "bend", "twist", "gravity", "damping"], "damping_mass": 200.0},
        boundary={"clamp": [{"end": "start"}]},
        time={"duration": 0.6, "dt": 1e-3, "integrator": "implicit_euler"},
        output={"logs": []})


def test_an_si_cantilever_reports_its_sagged_energies_in_joules(tmp_path):
    """A clamped steel rod damped to rest under gravity (0.6 s given in seconds): the summary's
    ``si`` block has t_final = 0.6 s and the Euler-Bernoulli energies of the sagged beam in joules,
    with q = ρAg the weight per length and L the free length past the clamped edge: the bending
    energy q²L⁵/(40EI) and the gravity energy −q²L⁵/(20EI) (−2× the bending energy at equilibrium),
    to 2e-3 (observed 5.7e-4 at 41 vertices). The top-level numbers stay nondimensional."""
    summary = run_scene(cantilever(shape="circle", radius=R, youngs_modulus=E, poisson=0.3,
                                   mass_density=RHO), tmp_path, progress=False)
    si = json.loads((tmp_path / "summary.json").read_text())["si"]
    assert summary["status"] == "completed" and si == summary["si"]
    free = LENGTH - 0.5 * LENGTH / (N - 1)
    q, ei = RHO * math.pi * R ** 2 * 9.81, E * math.pi * R ** 4 / 4
    bending = q ** 2 * free ** 5 / (40 * ei)
    assert si["t_final"] == pytest.approx(0.6, rel=1e-12)
    assert si["final_energy_terms"]["bend"] == pytest.approx(bending, rel=2e-3)
    assert si["final_elastic_energy"] == pytest.approx(bending, rel=2e-3)
    assert si["final_energy_terms"]["gravity"] == pytest.approx(-2 * bending, rel=2e-3)
    assert si["final_kinetic_energy"] < 1e-6 * bending and si["event_times"] == []
    factors = si["factors"]
    assert factors["length"] == LENGTH and factors["velocity"] == pytest.approx(LENGTH / factors["time"])
    assert summary["t_final"] == pytest.approx(0.6 / factors["time"], rel=1e-12)
    assert summary["final_elastic_energy"] == pytest.approx(bending / factors["energy"], rel=2e-3)


def test_a_nondimensional_scene_has_no_si_values(tmp_path):
    summary = run_scene(cantilever(a=1.0, b=1.0), tmp_path, progress=False)
    assert summary["status"] == "completed" and summary["si"] is None


def test_an_si_run_shows_its_progress_in_seconds(tmp_path, capsys):
    """The progress lines of an SI run (stderr not a terminal: a line per tenth) count simulated
    seconds up to the 0.6 s duration (nondimensionally 14.8 T), with the step size in seconds."""
    run_scene(cantilever(shape="circle", radius=R, youngs_modulus=E, poisson=0.3, mass_density=RHO),
              tmp_path, progress=True)
    lines = [line for line in capsys.readouterr().err.splitlines() if "%" in line]
    assert lines and "100%  0.6/0.6 s" in lines[-1], lines
    dt = float(lines[-1].split(" dt ")[1].split()[0].rstrip(","))
    assert 0.0 < dt <= 0.6
