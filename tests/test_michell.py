"""Twist on closed rods and Michell's instability of the twisted ring.

A naturally straight, isotropic rod (bending stiffness a = b, twist stiffness c = GJ = 1) closed into a
ring of length l with n turns of twist (``initial.twist_turns = n``) is an equilibrium for every a; the
planar ring is stable exactly when n < √3·a/c (Michell 1889–90), i.e. for a > a_c = n c/√3. The
threshold is found from the discrete Hessian by bisection in a, and the dynamics are run on each side.
"""

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import brentq

from dersim.initial import build_initial_state
from dersim.model import build_model
from dersim.simulation import Simulation
from dersim.system import RodSystem
from scenarios.build import scene_from_dict
from scenarios.errors import SceneError


def twisted_ring(a: float, turns: int, vertices: int, stretch: float = 1.0e6, **tables):
    data = {"rod": {"closed": True, "length": 1.0, "vertices": vertices},
            "section": {"a": a, "b": a, "stretch_stiffness": stretch},
            "rest": {"overcurvature": 0.0}, "initial": {"twist_turns": turns},
            "output": {"logs": []}}
    for k, v in tables.items():
        data[k] = {**data.get(k, {}), **v}
    return scene_from_dict(data, name="twisted_ring")


# --- twist_turns -----------------------------------------------------------------------------------

@pytest.mark.parametrize("turns", [1, 2, -3])
def test_twist_turns_reach_the_seam(turns: int) -> None:
    """n turns give every stencil, the seam included, the reference twist 2πn/N, and the twist energy
    ½ c (2πn)²/l of uniform twist (79 for two turns on l = 1, where a θ ramp put 7817 in the seam)."""
    n_v = 80
    sim = Simulation(twisted_ring(1.0, turns, n_v))
    m = sim.system.frames.geometry.ref_twist.numpy()
    np.testing.assert_allclose(m, 2.0 * math.pi * turns / n_v, rtol=1e-12)
    assert sim.energies()["twist"] == pytest.approx(0.5 * (2.0 * math.pi * turns) ** 2, rel=1e-12)


def test_twist_turns_survive_a_reset() -> None:
    sim = Simulation(twisted_ring(1.0, 2, 60))
    before = sim.energies()["twist"]
    sim.reset_state(sim.q)
    assert sim.energies()["twist"] == pytest.approx(before, rel=1e-12)


@pytest.mark.parametrize("closed, key, value, fragment", [
    (True, "twist", 1.0, "whole number of turns"),
    (False, "twist_turns", 1, "open rod"),
    (True, "twist_turns", 1.5, "integer"),
])
def test_twist_keys_fit_the_topology(closed: bool, key: str, value, fragment: str) -> None:
    with pytest.raises(SceneError, match=fragment) as err:
        scene_from_dict({"rod": {"closed": closed}, "initial": {key: value}})
    assert err.value.key == f"initial.{key}" and "\n" not in str(err.value)


# --- Michell: the discrete Hessian -----------------------------------------------------------------

def ring_hessian_lowest(a: float, turns: int, vertices: int) -> float:
    """Lowest eigenvalue of the discrete Hessian of the twisted ring at its equilibrium radius, on the
    complement of its seven zero modes (three translations, three rotations δx = ω × x, δθ_j = ω·t_j,
    and the uniform turn of the material frame δθ = 1 that a = b adds). The equilibrium is the circle
    scaled so that the radial force vanishes (the stretch balancing the hoop force of bending)."""
    scene = twisted_ring(a, turns, vertices)
    model = build_model(scene)
    init = build_initial_state(model, scene)
    system = RodSystem(model, init.q, init.d1)
    pos = model.positions

    def scaled(rho: float) -> np.ndarray:
        q = init.q.copy()
        pos(q)[:] *= rho
        system.reinitialize(q, init.d1)
        return q

    def radial_force(rho: float) -> float:
        g = system.evaluate(scaled(rho), False).gradient
        return float(pos(g).ravel() @ pos(init.q).ravel())

    q = scaled(brentq(radial_force, 0.99, 1.01, xtol=1e-15))
    ev = system.evaluate(q, True)
    n = model.n_dof
    hess = sp.csr_matrix((ev.hessian_data.copy(), system.indices, system.indptr), shape=(n, n)).toarray()
    x = pos(q)
    t = np.roll(x, -1, axis=0) - x
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    modes = []
    for k in range(3):
        shift, turn = np.zeros(n), np.zeros(n)
        pos(shift)[:, k] = 1.0
        axis = np.eye(3)[k]
        pos(turn)[:] = np.cross(axis, x)
        model.thetas(turn)[:] = t @ axis
        modes += [shift, turn]
    spin = np.zeros(n)
    model.thetas(spin)[:] = 1.0
    modes = np.array(modes + [spin]).T
    scale = np.abs(hess).max()
    assert np.abs(hess @ modes).max() < 1e-10 * scale * np.abs(modes).max()
    basis = np.linalg.qr(modes, mode="complete")[0][:, modes.shape[1]:]
    return float(np.linalg.eigvalsh(basis.T @ hess @ basis)[0])


@pytest.mark.parametrize("turns", [1, 2])
def test_michell_threshold_from_the_hessian(turns: int) -> None:
    """Bisection in a on the sign of the lowest eigenvalue: stable (positive) above a_c = n/√3, unstable
    below; the discrete threshold at N = 200 is within 0.1 % of Michell's."""
    exact = turns / math.sqrt(3.0)
    lo, hi = 0.8 * exact, 1.25 * exact
    assert ring_hessian_lowest(lo, turns, 200) < 0.0 < ring_hessian_lowest(hi, turns, 200)
    while hi - lo > 1e-6 * exact:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ring_hessian_lowest(mid, turns, 200) < 0.0 else (lo, mid)
    assert abs(0.5 * (lo + hi) / exact - 1.0) < 1e-3


# --- Michell: the dynamics -------------------------------------------------------------------------

def nonplanarity(sim: Simulation) -> float:
    """RMS distance of the vertices from their best-fit plane (length)."""
    x = sim.model.positions(sim.q)
    x = x - x.mean(axis=0)
    return float(np.linalg.svd(x, compute_uv=False)[-1] / math.sqrt(len(x)))


@pytest.mark.parametrize("ratio, unstable", [(0.9, True), (1.1, False)])
def test_michell_dynamics_on_each_side(ratio: float, unstable: bool) -> None:
    """One turn, a = ratio·a_c, started from the planar ring with a 10⁻⁴ out-of-plane bump (modes 2 and
    3) and no damping: below the threshold the bump grows a hundredfold within t = 1; above it, it
    stays at its initial size."""
    a_c = 1.0 / math.sqrt(3.0)
    scene = twisted_ring(ratio * a_c, 1, 50, stretch=1.0e4,
                         time={"duration": 1.0, "dt": 1e-3, "dt_max": 5e-3, "error_tolerance": 1e-4,
                               "integrator": "implicit_midpoint"},
                         output={"stride": 5})
    history: list[float] = []
    sim = Simulation(scene, on_frame=lambda s: history.append(nonplanarity(s)))
    q = sim.q.copy()
    phase = 2.0 * math.pi * sim.model.s
    sim.model.positions(q)[:, 2] += 1e-4 * (np.cos(2 * phase) + np.sin(3 * phase))
    sim.reset_state(q)
    start = nonplanarity(sim)
    sim.run()
    if unstable:
        assert max(history) > 100.0 * start
    else:
        assert max(history) < 1.5 * start
