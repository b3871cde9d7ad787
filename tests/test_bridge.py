"""The dynamics → statics bridge and the shared state vocabulary (issue 9 items 1 and 3).

A static state placed on the discrete rod and relaxed there is a discrete equilibrium; the bridge must
bring it back to the continuum state it came from, with a discrete-to-continuum distance that shrinks
at the discretisation's second order. A state found by dynamics alone must converge too, and both
engines must give every state the same name.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dersim.labels import state_label
from dersim.simulation import Simulation
from scenarios.loader import load_scene
from statics.cache import static_solution
from statics.route import RodStatics
from studies.bridge import BridgeError, continuum_from_discrete, discrete_state


def _discrete(scene, t_end: float | None = None) -> tuple[Simulation, object]:
    sim = Simulation(scene)
    if t_end is not None:
        sim.run()
    d1, d2 = sim.material_frames()
    return sim, discrete_state(sim.model, sim.q, d1, d2, sim.control.kappa20a(sim.t))


@pytest.mark.parametrize("state", ["folded", "inverted"])
def test_round_trip_recovers_the_static_state_at_second_order(state):
    base = load_scene("annulus_1crease_switch", [f'initial.state="{state}"', "output.logs=[]"])
    rs, X_static, _ = static_solution(base, state)
    eps_static = rs.energy(X_static)
    distances, energy_gaps = [], []
    for n in (150, 300):
        scene = load_scene("annulus_1crease_switch", [f'initial.state="{state}"', f"rod.vertices={n}",
                                                       "output.logs=[]"])
        _, st = _discrete(scene)  # the relaxed discrete equilibrium (initial.relax = true)
        res = continuum_from_discrete(rs, st)
        assert res.converged and res.iterations <= 10
        # Newton lands on the continuum state the discrete one was made from (the same equilibrium)
        assert np.max(np.abs(res.X - X_static)) < 1e-7 * np.max(np.abs(X_static))
        assert abs(res.energy_continuum - eps_static) < 1e-9 * eps_static
        distances.append(res.distance_rms)
        energy_gaps.append(abs(res.energy_discrete - eps_static) / eps_static)
    order = math.log2(distances[0] / distances[1])
    assert 1.6 < order < 2.4, (distances, order)  # second-order discretisation of the centreline
    assert energy_gaps[1] < energy_gaps[0] < 1e-2


def test_a_state_found_by_dynamics_is_a_stable_static_state():
    """The three-crease strip at O_c = 3 falls from a perturbed circle into the triply covered loop,
    which no static route reaches; the bridge converges it and the conjugate-point test calls it stable."""
    scene = load_scene("annulus_3crease_loop", ["time.duration=7.5", "output.logs=[]", "rod.vertices=150"])
    sim, st = _discrete(scene, 7.5)
    rs = RodStatics(scene)
    res = continuum_from_discrete(rs, st)
    assert res.converged
    assert res.distance_rms < 5e-3
    assert abs(res.energy_continuum - res.energy_discrete) / res.energy_continuum < 0.1
    info = rs.analyse(rs.continuer("overcurvature", res.p), res.X, res.p[0])
    assert info["stable"] and abs(info["mu"]) < 1e-10
    d1, d2 = sim.material_frames()
    assert state_label(sim.model, sim.q, d1, d2) == rs.label(res.X) == "loop3"


@pytest.mark.parametrize("n_c", [2, 3, pytest.param(4, marks=pytest.mark.slow),
                                 pytest.param(5, marks=pytest.mark.slow), pytest.param(6, marks=pytest.mark.slow)])
def test_both_engines_name_a_dynamic_state_alike(n_c):
    """Every n_c: a perturbed circle at O_c = 0.7 settles; the discrete state and its continuum twin get
    one name (n_c = 1 is the round trip above, both names checked there against the route)."""
    scene = load_scene("annulus_2crease", [f"rest.count={n_c}", f"rod.length={n_c}", "rest.overcurvature=0.7",
                                           'initial.shape="circle"', "initial.perturbation=0.02",
                                           f"rod.vertices={40 * n_c}", "time.duration=12", "time.dt_max=0.05",
                                           "output.logs=[]"])
    sim, st = _discrete(scene, 12.0)
    rs = RodStatics(scene)
    res = continuum_from_discrete(rs, st)
    assert res.converged
    d1, d2 = sim.material_frames()
    assert state_label(sim.model, sim.q, d1, d2) == rs.label(res.X)


def test_route_states_carry_the_vocabulary_names():
    scene = load_scene("annulus_1crease_switch")
    for name in ("folded", "inverted"):
        rs, X, _ = static_solution(scene, name)
        assert rs.label(X) == name
    eps = {}
    for n in ("folded", "inverted"):
        rs, X, _ = static_solution(scene, n)
        eps[n] = rs.energy(X)
    assert eps["folded"] < eps["inverted"]  # the paper's folded state is the lower one


def test_a_settled_four_crease_state_continues_on_its_own_branch():
    """Dynamics → bridge → continuation in O_c: the branch keeps the state's name and ε varies smoothly."""
    scene = load_scene("annulus_2crease", ["rest.count=4", "rod.length=4", "rest.overcurvature=0.7",
                                           'initial.shape="circle"', "initial.perturbation=0.02",
                                           "rod.vertices=160", "time.duration=12", "time.dt_max=0.05",
                                           "output.logs=[]"])
    sim, st = _discrete(scene, 12.0)
    rs = RodStatics(scene)
    res = continuum_from_discrete(rs, st)
    assert res.converged
    name = rs.label(res.X)
    cont = rs.continuer("overcurvature", res.p)
    br = cont.run(cont.start_point(res.X, res.p[0], 1.0), name, "overcurvature", to=res.p[0] + 0.05)
    assert br.stop_reason == "target"
    assert all(rs.label(pt.X) == name for pt in br.points)
    eps = np.array([pt.info["energy"] for pt in br.points])
    lam = np.array([pt.lam for pt in br.points])
    slope = np.diff(eps) / np.diff(lam)
    assert np.all(np.isfinite(slope)) and np.ptp(slope) < 0.5 * np.max(np.abs(slope)) + 1.0


def test_the_bridge_refuses_what_it_cannot_pose():
    scene = load_scene("annulus_1crease_switch", ["output.logs=[]"])
    rs, _, _ = static_solution(scene, "inverted")
    _, st = _discrete(scene)
    with pytest.raises(BridgeError, match="kappa20a"):
        multi = load_scene("annulus_3crease_loop", ["output.logs=[]"])
        _, st3 = _discrete(multi)
        continuum_from_discrete(RodStatics(multi), dataclasses.replace(st3, kappa20a=np.array([0.0, 1.0, 2.0])))
    flipped = dataclasses.replace(st, d1=-st.d1)  # a left-handed frame
    with pytest.raises(BridgeError):
        continuum_from_discrete(rs, flipped)
