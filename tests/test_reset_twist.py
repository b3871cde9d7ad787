"""A state handed on as (q, d1) keeps its twist (issue 9: the three-crease loop's ramps that failed in
their first steps).

A run continues each stencil's reference twist in time, so after strong twisting motion it lies past
±π at some stencils, compensated there by the twist angles θ (θ_f − θ_e ≈ −2π, the stencil's twist
m_ref + θ_f − θ_e small). The state a study hands on — the positions and θ's in q and the reference
directors d1 — must rebuild that twist. Rebuilt with each reference twist wrapped to (−π, π] instead,
such a stencil gained 2π of twist (an energy (2π)² GJ / Δs out of nothing): the settled three-crease
flower came back with twist energy 1.3×10³ instead of 0.07, and Newton stalled in the first steps of
every ramp started from it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dersim.simulation import Simulation
from scenarios.loader import load_scene

TWO_PI = 2.0 * math.pi


def _twists(sim: Simulation) -> np.ndarray:
    """Every stencil's twist m_ref + θ_f − θ_e at the step start (radians)."""
    theta = sim.model.thetas(sim.q)
    e, f = sim.model.stencil_edges[:, 0], sim.model.stencil_edges[:, 1]
    return sim.system.frames.reference.twist.numpy() + theta[f] - theta[e]


def _continued(sim: Simulation, k: int) -> None:
    """The same physical state with the reference twist continued past π at stencil k and at the seam,
    as a long run leaves it: θ += 2π on edges f_k … E − 1 (the material frames do not change), the
    reference twists of stencil k and of the closing stencil take up the difference."""
    model = sim.model
    f = model.stencil_edges[:, 1]
    q = sim.q.copy()
    model.thetas(q)[f[k]:] += TWO_PI
    ref = sim.system.frames.reference.twist.numpy().copy()
    ref[k] -= TWO_PI
    ref[np.nonzero(f == 0)[0][0]] += TWO_PI
    sim.q = q
    sim.system.frames.reference.twist.assign(ref)


@pytest.fixture(scope="module")
def twisted() -> Simulation:
    """The three-crease loop at 60 vertices, 0.3 time units into relaxing its perturbed circle (twisted,
    moving), then given continued reference twists (``_continued``) at two stencils."""
    scene = load_scene("annulus_3crease_loop", ["rod.vertices=60", "time.duration=0.3", "output.logs=[]"])
    sim = Simulation(scene)
    sim.run()
    before = sim.energies()
    _continued(sim, 17)
    assert sim.energies()["twist"] == pytest.approx(before["twist"], rel=1e-12)  # the same physical state
    assert np.max(np.abs(sim.system.frames.reference.twist.numpy())) > math.pi
    return sim


def test_a_reset_from_q_and_d1_keeps_every_stencils_twist(twisted: Simulation) -> None:
    fresh = Simulation(twisted.scene)
    fresh.reset_state(twisted.q, None, twisted.system.frames.reference.u.numpy())
    np.testing.assert_allclose(_twists(fresh), _twists(twisted), atol=1e-12)
    assert fresh.energies()["twist"] == pytest.approx(twisted.energies()["twist"], rel=1e-12)


def test_a_reset_state_steps_as_the_run_it_came_from(twisted: Simulation) -> None:
    """One step of 10⁻³ from the rebuilt state lands where the same step from the original does (both
    at rest: reset_state sets v = 0)."""
    q0, u0 = twisted.q.copy(), twisted.system.frames.reference.u.numpy().copy()
    ref0 = twisted.system.frames.reference.twist.numpy().copy()
    steps = []
    for rebuild in (False, True):
        sim = Simulation(twisted.scene)
        sim.reset_state(q0, None, u0)
        if not rebuild:  # the original frames, continued twists and all
            sim.system.frames.reference.twist.assign(ref0)
            sim.energy_start = sim.mechanical_energy()
        sim.t = twisted.t
        sim.advance(1e-3)
        steps.append(sim.q.copy())
    np.testing.assert_allclose(steps[1], steps[0], atol=1e-10)


@pytest.mark.slow
def test_the_deployed_three_crease_loop_hands_on_its_state():
    """The path that failed (about 20 s): the settled loop3 state ramped at rate 1 to κ20a = −6 (the
    check's first leg; the detector's released label is itself a run from the handed-on state, which
    stalled at t ≈ 0.005), and its final state re-posed in a fresh simulation with the same twist."""
    import dataclasses

    from dersim.ramps import Approach, run_ramp
    from studies.consistency import settle

    scene = load_scene("annulus_3crease_loop", ["rod.vertices=200"])  # the mesh the ramp failed on
    scene = dataclasses.replace(scene, time=dataclasses.replace(scene.time, dt_max=scene.time.dt))
    loop3 = settle(scene, 10.0)
    k_loss = -2.31845  # the static loss of stability the check's first leg ramps past
    ramp = run_ramp(scene, 1.0, 1.25 * k_loss, 8.0, settle=1.0, approach=Approach(0.9 * k_loss, finish=-6.0),
                    start=(loop3.q, loop3.system.frames.reference.u.numpy()))
    assert ramp.onset_kappa20a is not None and ramp.to_label == "flower"
    held = Simulation(dataclasses.replace(scene, initial=dataclasses.replace(scene.initial, perturbation=0.0)))
    held.reset_state(ramp.q, None, ramp.d1)
    theta = held.model.thetas(ramp.q)
    e, f = held.model.stencil_edges[:, 0], held.model.stencil_edges[:, 1]
    assert np.max(np.abs(_twists(held))) < 0.1  # a resolved rod: every stencil twists far less than π
    assert np.max(np.abs(theta[f] - theta[e])) > math.pi  # and the run did continue θ past π
