"""studies.discrete_symmetry: the cyclic symmetry of a discrete closed rod and the projection that keeps
a symmetric branch symmetric past the branch points where its symmetry breaks."""

from __future__ import annotations

import numpy as np
import pytest

from dersim.model import build_model
from scenarios.loader import load_scene
from studies.discrete_symmetry import mesh_rotations, rigid_fit, state_order, symmetrize


def _random_rotation(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _threefold(n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """A closed curve of n vertices (n a multiple of 3) with a threefold rotation about z, moved rigidly
    to an arbitrary place, and unit directors normal to its edges that share the symmetry."""
    s = np.arange(n) / n * 2.0 * np.pi
    r = 0.15 + 0.04 * np.cos(3.0 * s)
    x = np.stack([r * np.cos(s), r * np.sin(s), 0.03 * np.sin(3.0 * s)], axis=1)
    t = np.roll(x, -1, axis=0) - x
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    d1 = np.cross(t, [0.0, 0.0, 1.0])
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    rot = _random_rotation(rng)
    return x @ rot.T + rng.normal(size=3), d1 @ rot.T


def test_the_mesh_has_the_rotation_only_where_the_vertices_repeat_with_the_creases():
    """The three-crease loop's creases and segments repeat every l/3: relabelling by N/3 maps its mesh
    onto itself at 201 (the library's) and 402 vertices, not at 200; one crease has no rotation."""
    assert mesh_rotations(build_model(load_scene("annulus_3crease_loop", ["rod.vertices=201"]))) == [3]
    assert mesh_rotations(build_model(load_scene("annulus_3crease_loop", ["rod.vertices=402"]))) == [3]
    assert mesh_rotations(build_model(load_scene("annulus_3crease_loop"))) == [3]
    assert mesh_rotations(build_model(load_scene("annulus_3crease_loop", ["rod.vertices=200"]))) == []
    assert mesh_rotations(build_model(load_scene("annulus_1crease_switch", ["rod.vertices=100"]))) == []


def test_rigid_fit_recovers_a_rotation_and_translation():
    rng = np.random.default_rng(3)
    y = rng.normal(size=(40, 3))
    rot, c = _random_rotation(rng), rng.normal(size=3)
    got_rot, got_c = rigid_fit(y @ rot.T + c, y)
    assert np.abs(got_rot - rot).max() < 1e-12 and np.abs(got_c - c).max() < 1e-12


def test_the_projection_keeps_a_symmetric_state_and_removes_what_breaks_the_symmetry():
    """A threefold state is found to have its rotation and is returned unchanged; a perturbation that
    breaks it (random, 10⁻³) is detected, and its projection has the rotation again, lies within the
    perturbation of the state, and projecting twice changes nothing."""
    model = build_model(load_scene("annulus_3crease_loop", ["rod.vertices=201"]))
    rng = np.random.default_rng(5)
    x, d1 = _threefold(201, rng)
    assert state_order(model, x, d1) == 3
    xs, ds = symmetrize(x, d1, 3)
    assert np.abs(xs - x).max() < 1e-13 and np.abs(ds - d1).max() < 1e-13
    xp, dp = x + 1e-3 * rng.normal(size=x.shape), d1 + 1e-3 * rng.normal(size=d1.shape)
    assert state_order(model, xp, dp) == 1
    xq, dq = symmetrize(xp, dp, 3)
    assert state_order(model, xq, dq) == 3
    assert np.abs(xq - x).max() < 5e-3 and np.abs(dq - d1).max() < 5e-3
    xr, dr = symmetrize(xq, dq, 3)
    assert np.abs(xr - xq).max() < 1e-13 and np.abs(dr - dq).max() < 1e-13
    assert symmetrize(xp, dp, 1)[0] == pytest.approx(xp)


def test_projected_newton_finds_the_symmetric_equilibrium_plain_newton_finds():
    """The three-crease strip relaxed from the plain circle at 201 vertices (a threefold, unstable
    equilibrium: λ_min ≈ −22) continued to κ20a = 0.5 in one step, with and without the rotation
    imposed (``DiscreteBranch.order``): both land on the same threefold equilibrium (up to the rigid
    rotation about the first edge, which the projection re-places), at zero gradient. (Where plain
    Newton fails, past the double crossing of leg 1, the slow test below.)"""
    from dersim.simulation import Simulation
    from scenarios.vocabulary import kabsch_distance
    from studies.discrete_continuation import DiscreteBranch

    scene = load_scene("annulus_3crease_loop", ["rod.vertices=201", "initial.perturbation=0.0"])
    sim = Simulation(scene)
    branch = DiscreteBranch(scene, sim.q, sim.system.frames.reference.u.numpy().copy())
    q, u = branch.solve(0.0, branch.q, branch.u)
    assert branch.symmetry_of(q, u) == 3 and branch.lowest_eigenvalue(0.0, q) < -1.0
    plain, _ = branch.solve(0.5, q, u)
    branch.order = 3
    q_sym, u_sym = branch.solve(0.5, q, u)
    assert branch.symmetry_of(q_sym, u_sym) == 3
    positions = branch.model.positions
    assert kabsch_distance(positions(plain), positions(q_sym)) < 1e-8
    assert kabsch_distance(positions(q), positions(q_sym)) > 1e-6  # it moved (by 6.7e-6)
    branch._set(0.5)
    branch.system.reinitialize(q_sym, u_sym)
    gradient, _ = branch._hessian(q_sym)
    assert np.max(np.abs(gradient)) < 1e-6


@pytest.mark.slow
def test_the_symmetric_flower_branch_folds_where_the_symmetric_ramps_leave():
    """Leg 1 of the three-crease loop on the threefold 201-vertex mesh: the flower the check's leg 0
    lands in (a rate-1 deployment to κ20a = −6, held 8, released with the imperfection, settled 10),
    continued discretely in +κ20a with its rotation imposed, crosses λ_min = 0 at the double branch
    point (2.369334, two modes that break the rotation) and goes on, unstable and threefold, to its
    fold at 2.437628 — where the symmetric ramps' delay law extrapolates (κ0 = 2.43732 ± 0.00006, five
    rates, docs/consistency.md). Without the rotation imposed Newton lost the branch 0.18 % past the
    crossing, at 2.3737, and that was reported as its fold. About 3 min."""
    from dersim.simulation import Simulation
    from scenarios.spec import ScheduleSpec
    from studies.consistency import _quiet, imperfect_scene, ramp_scene_of, settle
    from studies.discrete_continuation import DiscreteBranch, locate_discrete_specials

    scene = ramp_scene_of(load_scene("annulus_3crease_loop", ["rod.vertices=201"]))
    start = settle(scene, 10.0)
    deploy = Simulation(_quiet(scene, ScheduleSpec(times=(0.0, 6.0, 14.0), values=(0.0, -6.0, -6.0)), 14.0,
                               own_initial=False))
    deploy.reset_state(start.q.copy(), None, start.system.frames.reference.u.numpy().copy())
    deploy.run()
    flower = settle(imperfect_scene(scene, 1e-3), 10.0,
                    (deploy.q.copy(), deploy.system.frames.reference.u.numpy().copy()), release_from=-6.0)
    branch = DiscreteBranch(scene, flower.q, flower.system.frames.reference.u.numpy())
    crossing, fold = locate_discrete_specials(branch, 0.0, 1.6 * 2.42299)
    assert (crossing.kind, fold.kind) == ("crossing", "fold")
    assert crossing.symmetry_order == fold.symmetry_order == 3
    assert crossing.kappa20a == pytest.approx(2.369334, rel=1e-5)
    assert fold.kappa20a == pytest.approx(2.437628, rel=1e-5)
