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
