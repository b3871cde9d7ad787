"""Dynamics as the third judge of stability: the discrete equilibrium (``studies.discrete_stability``),
perturbed along one of its softest Hessian modes, integrated by the engine with mass-proportional
damping. From an unstable state the deviation grows by orders of magnitude along the unstable mode
(it leaves); from a stable one it stays of the order of the perturbation (it stays). No linearization
enters: the engine integrates the full nonlinear rod from the perturbed state.

"Stays" is not "decays": on the stable n_c = 1 inverted state (O_c = 0.78, 400 vertices) the
deviation after a 10⁻⁴ push along the softest mode is still 0.6–0.8 of it after 10 time units even at
α = 5, while the kinetic energy is ~10⁻⁷ (a slow creep along a nearly neutral direction), so the
verdict only asks whether the state is left.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from dersim.simulation import Simulation
from scenarios.spec import EffectsSpec, OutputSpec, TimeSpec
from studies.discrete_stability import DiscreteStability, discrete_scene


@dataclass
class DynamicVerdict:
    """Largest vertex deviation from the equilibrium (in facet lengths) at the sample times (the run
    stops at the first sample past ``grow`` times the initial deviation), the initial deviation, and
    the verdict: "leaves" (the deviation exceeded ``grow`` times the initial one) or "stays"."""

    times: NDArray
    deviation: NDArray
    initial: float
    verdict: str

    @property
    def growth(self) -> float:
        """Largest deviation over the run relative to the initial one."""
        return float(np.max(self.deviation) / self.initial)


def dynamic_verdict(rs, p: NDArray, eq: DiscreteStability, vertices: int | None = None, mode: int = 0,
                    amplitude: float = 1e-4, duration: float = 5.0, damping: float = 1.0,
                    samples: int = 20, grow: float = 10.0) -> DynamicVerdict:
    """Run the rod of ``rs.scene`` at parameters p from the converged discrete equilibrium ``eq`` (of
    the same ``vertices``) displaced by ``amplitude`` (facet lengths, largest vertex move) along its
    Hessian mode ``mode`` (0: the lowest), at rest, with mass-proportional damping ``damping``
    (1/time), for ``duration`` (nondimensional time)."""
    if not eq.converged or eq.modes is None or eq.d1 is None:
        raise ValueError("dynamic_verdict: the discrete equilibrium did not converge")
    base = discrete_scene(rs.scene, p, vertices)
    scene = replace(base, effects=EffectsSpec(enabled=("stretch", "bend", "twist", "damping"),
                                              damping_mass=damping),
                    time=replace(TimeSpec(), duration=duration, dt=1e-3),
                    output=replace(OutputSpec(), logs=()))
    sim = Simulation(scene)
    phi = eq.modes[:, mode]
    pos = sim.model.positions
    scale = float(np.max(np.linalg.norm(pos(phi.copy()), axis=1)))
    q0 = eq.q.copy()
    sim.model.thetas(q0)[:] = 0.0  # θ measured from the equilibrium's material directors
    x_eq = pos(q0).copy()
    sim.reset_state(q0 + (amplitude / scale) * phi, d1=eq.d1)
    initial = float(np.max(np.linalg.norm(pos(sim.q) - x_eq, axis=1)))
    times, dev = [], []
    for k in range(1, samples + 1):
        sim.run(until=duration * k / samples)
        times.append(sim.t)
        dev.append(float(np.max(np.linalg.norm(pos(sim.q) - x_eq, axis=1))))
        if dev[-1] > grow * initial:
            break  # it has left: the snap that follows is not needed for the verdict
    dev = np.array(dev)
    return DynamicVerdict(np.array(times), dev, initial, "leaves" if dev.max() > grow * initial else "stays")
