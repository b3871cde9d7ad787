"""studies.discrete_loss: the observed mesh order, the Richardson extrapolation, and the discrete loss of
stability converging to the continuum's."""

from __future__ import annotations

import pytest

from studies.discrete_continuation import mesh_order


@pytest.mark.parametrize("order", [1.0, 1.5, 2.0])
def test_mesh_order_recovers_a_power_law(order):
    k_inf, c = -2.3185, 0.7
    kappas = [k_inf + c * (3.0 / n) ** order for n in (200, 400, 800)]
    got = mesh_order(kappas)
    assert got["order"] == pytest.approx(order, rel=1e-9)
    assert got["extrapolated"] == pytest.approx(k_inf, rel=1e-9)


def test_mesh_order_refuses_a_non_monotone_sequence():
    assert mesh_order([-2.62, -2.33, -2.45])["order"] is None


def test_the_discrete_loss_converges_to_the_continuum_branch_point():
    """The one-crease inverted state under +κ20a: the discrete rod's loss of stability (discrete
    continuation, λ_min of the free-DoF Hessian) approaches the continuum's first loss — the
    symmetry-breaking branch point the statics locate — at least at first order in the mesh size."""
    import math

    from dersim.simulation import Simulation
    from scenarios.loader import load_scene
    from statics.cache import static_solution
    from studies.discrete_continuation import DiscreteBranch, locate_discrete_loss
    import studies.starts  # noqa: F401  (the static start of the discrete runs)

    scene = load_scene("annulus_1crease_switch")
    rs, X, p = static_solution(scene, "inverted")
    cont = rs.continuer("kappa20a", p)
    branch = cont.run(cont.start_point(X, p[2], 1.0), "inverted", "kappa20a", lam_bounds=(p[2], 10.0),
                      stop_after=1)
    (special,) = branch.specials
    assert special.kind == "branch"
    k_c = special.point.lam
    distances = []
    for n in (100, 200):
        scene_n = load_scene("annulus_1crease_switch", [f"rod.vertices={n}"])
        sim = Simulation(scene_n)
        loss = locate_discrete_loss(DiscreteBranch(scene_n, sim.q, sim.system.frames.reference.u.numpy()),
                                    0.0, 10.0, step=0.25)
        assert min(loss.bracket) <= loss.kappa20a <= max(loss.bracket)
        distances.append(abs(loss.kappa20a - k_c))
    assert distances[1] <= 0.5 * distances[0]
    assert distances[1] < 0.01 * math.fabs(k_c)  # a resolved strip: within a percent at 200 vertices


def test_a_sampled_continuum_state_starts_the_discrete_branch_of_the_static_start():
    """The mesh study's start (``sampled_state``: the continuum equilibrium sampled on a discrete mesh and
    relaxed at its κ20a) is the engine's own static start of that state, the discrete continuation's
    Newton keeps it, and its energy is the continuum's to the discretisation error."""
    from dersim.simulation import Simulation
    from scenarios.loader import load_scene
    from scenarios.vocabulary import kabsch_distance
    from statics.cache import static_solution
    from studies.consistency import sampled_state
    from studies.discrete_continuation import DiscreteBranch
    import studies.starts  # noqa: F401  (the static start of the discrete runs)

    scene = load_scene("annulus_1crease_switch", ["rod.vertices=100"])
    rs, X, p = static_solution(scene, "inverted")
    sim = Simulation(scene)
    converged = []
    for q, d1 in (sampled_state(rs, X, scene, 0.0), (sim.q, sim.system.frames.reference.u.numpy())):
        branch = DiscreteBranch(scene, q, d1)
        q_eq, _ = branch.solve(0.0, branch.q, branch.u)
        converged.append((branch.model.positions(q_eq).copy(), branch.energy(0.0, q_eq)))
    (x_a, e_a), (x_b, e_b) = converged
    assert kabsch_distance(x_a, x_b) < 1e-7 * scene.rod.length
    assert e_a == pytest.approx(e_b, rel=1e-9)
    assert e_a == pytest.approx(rs.energy(X, p), rel=0.02)  # 13.175 at 150 vertices against 13.104
