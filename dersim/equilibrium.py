"""Discrete static equilibria: the dynamic residual without inertia.

An implicit-Euler step of length h minimises Φ(z) = (1/2h²)|z − q̂|²_M + E(z); as h → ∞ the inertial
term vanishes and the step is Newton's method on the elastic energy itself, with the same line search
and Levenberg–Marquardt shifts (STYLE item 6: statics and dynamics share one residual). A closed rod's
six rigid modes are pinned (``boundary.pin_rigid_modes``) so the Newton matrix is not singular; an open
rod keeps its clamps.

Convergence is absolute: the largest |∂ε/∂q_i| over the free DoFs falls below ``tolerance`` in the
nondimensional force units (GJ = 1, facet length 1: GJ/l² on positions, GJ/l on twist angles), or to
its floating-point floor (``NewtonOptions``). It is not relative to the start's forces: a statics
state interpolated onto the mesh starts with forces ~10⁴–10⁵ at a crease (stretch and bending out of
balance at EA/GJ = 10⁶), and a relative tolerance left residual forces of that order's fraction.

A whole scene brought to its equilibrium through a ``Simulation`` is ``dersim.equilibrium_run``'s: this
module sits below the simulation (the initial state's relaxation, ``relax_state``, is used by it).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from dersim.integrator import ImplicitStepper, NewtonOptions
from dersim.model import Model, rigid_pin_dofs
from dersim.system import RodSystem
from scenarios.schedule import evaluate
from scenarios.spec import Scene

STATIC_STEP = 1.0e8
"""The step length whose inertial term (∝ 1/h² = 10⁻¹⁶) is negligible next to any stiffness."""


def static_scene(scene: Scene) -> Scene:
    """The scene without damping and logs, with a closed rod's rigid modes pinned."""
    effects = tuple(e for e in scene.effects.enabled if e != "damping")
    boundary = scene.boundary
    if scene.rod.closed:
        boundary = dataclasses.replace(boundary, pin_rigid_modes=True)
    return dataclasses.replace(scene, boundary=boundary,
                               effects=dataclasses.replace(scene.effects, enabled=effects),
                               output=dataclasses.replace(scene.output, logs=()))


def rigid_pins(model: Model) -> NDArray[np.int64]:
    """A closed rod's six rigid-mode pins; an open rod's clamps."""
    if not model.closed:
        return model.fixed_dofs
    return np.array(rigid_pin_dofs(), dtype=np.int64)


def newton_on_energy(system, model: Model, q: NDArray[np.float64], fixed: NDArray[np.int64],
                     tolerance: float, max_iterations: int):
    """One inertia-free implicit step from q with the ``fixed`` DoFs held: Newton on ε until
    max|∇ε| on the free DoFs ≤ ``tolerance`` (absolute, module docstring) or its round-off floor."""
    stepper = ImplicitStepper(system=system, mass=model.mass_diagonal, fixed=fixed,
                              scheme="implicit_euler",
                              options=NewtonOptions(tolerance=tolerance, max_iterations=max_iterations,
                                                    force_scale=1.0))
    return stepper.step(q, np.zeros_like(q), STATIC_STEP, q[fixed])


def relax_state(model: Model, q: NDArray[np.float64], d1: NDArray[np.float64],
                tolerance: float = 1e-10, max_iterations: int = 200
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The discrete equilibrium nearest q (Newton on ε at the rest curvature of t = 0, twist angles in
    q measured from the director field d1 (E, 3)), as (q, d1): the relaxed positions with θ = 0 and
    the relaxed material directors d1.

    The directors are returned because the equilibrium's twist angles are measured from frames
    transported along Newton's path, which a fresh system built from the original d1 (projected onto
    the new tangents) does not reproduce: it would read a different material frame and start far from
    equilibrium (forces ~6×10³ at the crease of ``annulus_1crease_switch``)."""
    system = RodSystem(model, q, d1)
    kappa20a = np.array([evaluate(seg.kappa20a, 0.0) for seg in model.scene.actuation])
    system.set_rest_kappa(model.rest.discrete(kappa20a))
    relaxed = newton_on_energy(system, model, q, rigid_pins(model), tolerance, max_iterations).q
    material_d1, _ = system.material_frames(relaxed)
    relaxed = relaxed.copy()
    model.thetas(relaxed)[:] = 0.0
    return relaxed, material_d1
