"""A scene's discrete static equilibrium through the simulation that holds it: Newton on ε
(``dersim.equilibrium.newton_on_energy``) from the scene's initial state at its t = 0 rest curvature and
loads, with damping and logs removed and a closed rod's rigid modes pinned (``static_scene``).
Convergence is absolute, in the units ``dersim.equilibrium`` states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dersim.equilibrium import newton_on_energy, static_scene
from dersim.simulation import Simulation
from scenarios.spec import Scene


@dataclass
class Equilibrium:
    """A converged discrete equilibrium: the simulation holding it, ε per term, Newton iterations."""

    sim: Simulation
    energies: dict[str, float]
    newton_iterations: int
    residual: float


def static_equilibrium(scene: Scene, tolerance: float = 1e-10, max_iterations: int = 200,
                       q0: NDArray[np.float64] | None = None) -> Equilibrium:
    """Newton's method on ε from the scene's initial state (or ``q0``) to a discrete equilibrium at
    the scene's rest curvature and loads at t = 0."""
    sim = Simulation(static_scene(scene))
    if q0 is not None:
        sim.reset_state(q0)
    sim.control.drive(sim.system, 0.0)
    result = newton_on_energy(sim.system, sim.model, sim.q, sim.model.fixed_dofs, tolerance,
                              max_iterations)
    sim.system.commit(result.q)
    sim.q, sim.v = result.q, np.zeros_like(result.q)
    energies = sim.energies()
    return Equilibrium(sim=sim, energies=energies, newton_iterations=result.newton_iterations,
                       residual=result.residual)


__all__ = ["Equilibrium", "static_equilibrium"]
