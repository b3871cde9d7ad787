"""The bend effect's stiffness profile and nonlinear moment law (SI §6): the tanh law's energy against
its closed form a l̄ F(κ) on a planar arc, its linear limit, and gradient and Hessian of a rod with
per-stencil stiffnesses and the tanh law against finite differences, through the bend kernel and the
fused stencil kernel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dersim import finite_diff as fd
from dersim.effects import RodArrays
from dersim.effects.bend import MomentLaw
from test_energies import Rig, positions_to_q, random_rig

LAW = MomentLaw(kappa_y=(0.8, 0.6), alpha=(0.05, 0.2))


def law_rig(closed: bool, law: MomentLaw | None, names: list[str], seed: int = 1) -> Rig:
    """random_rig's bent, twisted rod with stiffnesses varying along it and the moment law ``law``."""
    base = random_rig(closed, seed=seed)
    rod = base.rod
    profile = 0.3 + np.linspace(0.0, 1.0, rod.n_stencils) ** 2
    rod = RodArrays(**{**rod.__dict__, "bend_stiffness": rod.bend_stiffness * profile[:, None],
                       "bend_law": law})
    return Rig(rod, base.q.copy(), names, rest_kappa=base.kappa.numpy())


@pytest.mark.parametrize("closed", [False, True], ids=["open", "closed"])
@pytest.mark.parametrize("names", [["bend"], ["stretch", "bend", "twist"]], ids=["bend", "fused"])
def test_tanh_law_and_profile_derivatives_fd(closed: bool, names: list[str]) -> None:
    rig = law_rig(closed, LAW, names)
    r = fd.check_gradient(lambda q: rig.energy(), lambda q: rig.grad(), rig.q, n_dirs=3)
    assert r.best < 1e-7
    r = fd.check_hessian(lambda q: rig.grad(), lambda q: rig.hess(), rig.q, n_dirs=3)
    assert r.best < 1e-7
    fd.check_second_variation(lambda q: rig.energy(), lambda q: rig.hess(), rig.q, n_dirs=2)


def test_tanh_law_every_hessian_entry_fd() -> None:
    """Entry by entry, the bend kernel alone with the tanh law on both components."""
    rig = law_rig(False, LAW, ["bend"], seed=4)
    H = rig.hess()
    base = rig.q.copy()
    J = np.zeros_like(H)
    h = 1e-5
    for i in range(len(base)):
        rig.q[:] = base
        rig.q[i] += h
        gp = rig.grad()
        rig.q[i] -= 2 * h
        J[:, i] = (gp - rig.grad()) / (2 * h)
    rig.q[:] = base
    assert np.abs(J - H).max() < 1e-6 * np.abs(H).max()


def test_law_is_the_kernels_in_the_fused_launch() -> None:
    """The fused kernel applies the same law as the bend effect's own kernel (sum of the separate
    kernels' results to round-off)."""
    rig = law_rig(True, LAW, ["stretch", "bend", "twist"])
    together = rig.hess()
    alone = sum(rig.hess([n]) for n in ("stretch", "bend", "twist"))
    assert np.abs(together - alone).max() < 1e-12 * np.abs(alone).max()
    assert rig.energy(["bend"]) != law_rig(True, None, ["bend"]).energy()


def arc_rig(n: int, turning: float, law: MomentLaw | None, a: float = 2.0, b: float = 0.7) -> Rig:
    """A planar polygon arc in the x–y plane with d1 = z: every stencil turns by ``turning`` about
    d1 (κ1 = 2 tan(turning/2), κ2 = 0), edges of length 0.1."""
    h = 0.1
    rod = RodArrays.build(n, False, rest_length=h, bend_stiffness=(a, b))
    rod = RodArrays(**{**rod.__dict__, "bend_law": law})
    ang = turning * np.arange(n - 1)
    x = np.zeros((n, 3))
    x[1:, 0] = np.cumsum(h * np.cos(ang))
    x[1:, 1] = np.cumsum(h * np.sin(ang))
    d1 = np.tile([0.0, 0.0, 1.0], (n - 1, 1))
    return Rig(rod, positions_to_q(rod, x, np.zeros(n - 1)), ["bend"], d1=d1)


@pytest.mark.parametrize("turning", [0.01, 0.2, 0.9])
def test_tanh_energy_is_a_lbar_F_of_the_pointwise_curvature(turning: float) -> None:
    """On the arc, each stencil's energy is a l̄ F(κ) with κ = κ1/l̄, F = κ_y² log cosh(κ/κ_y) + ½ α κ²,
    for κ below, at and well above κ_y (κ = 0.1, 2, 9.5 with κ_y = 2); the component without the law
    (κ2, zero here) adds nothing."""
    law = MomentLaw(kappa_y=(2.0, 0.0), alpha=(0.05, 0.0))
    rig = arc_rig(7, turning, law)
    kappa = 2.0 * math.tan(0.5 * turning) / 0.1
    F = 2.0 ** 2 * math.log(math.cosh(kappa / 2.0)) + 0.5 * 0.05 * kappa ** 2
    assert rig.energy() == pytest.approx(5 * 2.0 * 0.1 * F, rel=1e-13)
    linear = arc_rig(7, turning, None).energy()
    assert linear == pytest.approx(5 * 0.5 * 2.0 * 0.1 * kappa ** 2, rel=1e-13)


def test_tanh_law_far_below_yield_is_linear_with_one_plus_alpha() -> None:
    law = MomentLaw(kappa_y=(1e4, 1e4), alpha=(0.25, 0.25))
    rig, lin = law_rig(False, law, ["bend"]), law_rig(False, None, ["bend"])
    assert rig.energy() == pytest.approx(1.25 * lin.energy(), rel=1e-7)
    np.testing.assert_allclose(rig.grad(), 1.25 * lin.grad(), rtol=0, atol=1e-7 * np.abs(lin.grad()).max())
