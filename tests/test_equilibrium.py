"""The relaxed static start (``initial.shape = "static"``, ``relax = true``) is a discrete equilibrium.

Forces are in the nondimensional units of the scene (GJ = 1, facet length 1). The scale they are
judged against is absolute and stated: 10⁻⁵, against forces of order 10⁴–10⁵ that the stretch and
bending terms exert at the crease (the unrelaxed statics state, interpolated onto the mesh, is out of
balance by that much; the test measures it as its negative control).
"""

from __future__ import annotations

import numpy as np
import pytest

from dersim.equilibrium import newton_on_energy, rigid_pins
from dersim.simulation import Simulation
from scenarios.loader import load_scene

STATIONARY = 1e-5  # largest |∂ε/∂q_i| of a stationary point, absolute (GJ/l², GJ/l)


def start_gradient(sim: Simulation) -> np.ndarray:
    sim.system.set_rest_kappa(sim.control.rest_kappa(0.0))
    return sim.system.evaluate(sim.q, False).gradient.copy()


@pytest.mark.parametrize("name", ["annulus_1crease_switch", "annulus_1crease_cycle"])
def test_relaxed_static_start_is_stationary(name):
    """The simulation built from the relaxed start sees |∇ε| ≤ 10⁻⁵ on every DoF (a closed rod has no
    prescribed DoFs in the dynamics: at an equilibrium of a free rod the net force and torque vanish
    too), and one more Newton on ε from it moves no vertex by more than 10⁻⁹ l. Negative control: the
    same state without relaxation is out of balance by more than 10³."""
    sim = Simulation(load_scene(name, []))
    assert sim.model.fixed_dofs.size == 0
    gradient = start_gradient(sim)
    assert np.abs(gradient).max() < STATIONARY
    again = newton_on_energy(sim.system, sim.model, sim.q, rigid_pins(sim.model), 1e-10, 50)
    moved = np.abs(sim.model.positions(again.q) - sim.model.positions(sim.q)).max()
    assert moved < 1e-9 * sim.scene.rod.length
    unrelaxed = Simulation(load_scene(name, ["initial.relax=false"]))
    assert np.abs(start_gradient(unrelaxed)).max() > 1e3


def test_relaxed_start_stays_at_rest():
    """Started at the relaxed equilibrium with the actuation held at zero, a damped implicit-Euler run
    of 0.5 time units changes neither ε (to 10⁻⁹ relative) nor any vertex (by 10⁻¹⁰ l) and picks up no
    motion. (A start whose twist angles were read from the wrong frames lost 5×10⁻⁴ of its ε here.)"""
    sim = Simulation(load_scene("annulus_1crease_switch", ["time.duration=0.5",
                                                           "actuation[0].values=[0, 0, 0, 0]"]))
    eps0, x0 = sim.energies()["elastic"], sim.model.positions(sim.q).copy()
    sim.run()
    e = sim.energies()
    assert abs(e["elastic"] / eps0 - 1.0) < 1e-9
    assert np.abs(sim.model.positions(sim.q) - x0).max() < 1e-10 * sim.scene.rod.length
    assert e["kinetic"] < 1e-12 * e["elastic"]
