"""The bend effect's stiffness profile and nonlinear moment law (SI §6): the tanh law's energy against
its closed form a l̄ F(κ) on a planar arc, its linear limit, and gradient and Hessian of a rod with
per-stencil stiffnesses and the tanh law against finite differences, through the bend kernel and the
fused stencil kernel; the scene's [bending] table: the per-stencil harmonic mean of B(s), the ribbon's
B against the statics' eq. S12, SI units of κ_y, and one-line errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dersim
from dersim import finite_diff as fd
from dersim.effects import RodArrays
from dersim.effects.base import MomentLaw
from dersim.model import build_model
from dersim.stiffness_profile import cell_stiffness, moment_law, profile
from scenarios import SceneError, load_scene
from scenarios.spec import BendingSpec, StiffnessSegmentSpec
from statics.elastica import Elastica, ElasticaSpec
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

    def gradient_at(x):
        rig.q[:] = x
        return rig.grad()

    J = fd.gradient_jacobian(gradient_at, base)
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


# --- the scene's [bending] table and the per-stencil profile --------------------------------------

OPEN_ROD = {"closed": False, "vertices": 20}


def compliance_reference(spec: BendingSpec, lo: float, hi: float, length: float, closed: bool) -> float:
    """(hi − lo)/∫ ds/B by a fine composite midpoint rule (4·10⁵ points per cell)."""
    s = lo + (hi - lo) * (np.arange(400_000) + 0.5) / 400_000
    return 1.0 / np.mean(1.0 / profile(spec, s, length, closed))


def test_cell_stiffness_is_the_harmonic_mean_of_the_profile() -> None:
    """Cells that straddle a Δ edge (C = 10⁻⁴), lie on a plateau, or hold a table knot; a closed rod's
    cell across s = 0 sees the periodic profile."""
    seg = BendingSpec(base=0.1, segments=(StiffnessSegmentSpec(0.0125, 0.4975, 1e-4),
                                          StiffnessSegmentSpec(0.5075, 0.9925, 1e-4)))
    lo = np.array([0.0025, 0.0100, 0.0120, 0.4950, 0.3])
    hi = lo + np.array([0.005, 0.005, 0.001, 0.003, 0.005])
    got = cell_stiffness(seg, lo, hi, 1.005, False)
    want = [compliance_reference(seg, a, b, 1.005, False) for a, b in zip(lo, hi)]
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert got[0] == pytest.approx(0.1, rel=1e-14) and got[4] == pytest.approx(1.0, rel=1e-14)
    table = BendingSpec(table_s=(0.0, 0.3, 1.0), table_values=(0.5, 0.01, 0.5))
    lo, hi = np.array([-0.05, 0.25, 0.6]), np.array([0.05, 0.35, 0.7])
    got = cell_stiffness(table, lo, hi, 1.0, True)
    want = [compliance_reference(table, a, b, 1.0, True) for a, b in zip(lo, hi)]
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_ribbon_profile_is_the_statics_B_of_eq_S12() -> None:
    """The library ribbon's B(s) is statics.elastica's B(s − h/2) for each w_c/w (the rod starts half
    an edge before the elastica's s = 0; on an edge the shift's rounding, 10⁻¹⁶, is magnified by
    B′ ~ 1/C = 10⁴)."""
    s = np.linspace(0.0, 1.0, 2001)
    for r in (1.0, 0.5, 0.1):
        scene = load_scene("ribbon_reduced_width", (f"bending.base={r}",))
        prob = Elastica(ElasticaSpec(wc_ratio=r))
        B, _ = prob.stiffness(np.array([0.0, 0.0, r]), prob.prepare(s))
        np.testing.assert_allclose(profile(scene.bending, s + 0.0025, scene.rod.length, False), B,
                                   rtol=0, atol=1e-12)


def test_a_scene_without_bending_has_the_section_stiffness_and_the_linear_law() -> None:
    scene = load_scene("clamped_strip_buckling")
    assert scene.bending == BendingSpec() and scene.bending.uniform
    model = build_model(scene)
    assert np.all(model.bend_stiffness == [scene.section.a, scene.section.b])
    assert moment_law(scene.bending) is None
    ribbon = build_model(load_scene("ribbon_reduced_width", ("bending.base=0.1",)))
    b = ribbon.bend_stiffness[:, 1] / ribbon.scene.section.b
    centre = ribbon.s[1:-1] - 0.0025  # stencil vertices in the elastica's s: cells [c ∓ h/2]
    edges = np.array([0.01, 0.495, 0.505, 0.99])
    far = np.min(np.abs(centre[:, None] - edges[None, :]), axis=1) > 0.005
    crease = (centre < 0.01) | ((centre > 0.495) & (centre < 0.505)) | (centre > 0.99)
    np.testing.assert_allclose(b[far & crease], 0.1, rtol=1e-13)
    np.testing.assert_allclose(b[far & ~crease], 1.0, rtol=1e-13)
    near = np.flatnonzero(~far)  # a Δ edge on the cell boundary: half its tanh step inside the cell
    assert near.size == 8
    want = [compliance_reference(ribbon.scene.bending, c + 0.0025 - 0.0025, c + 0.0025 + 0.0025, 1.005,
                                 False) for c in centre[near]]
    np.testing.assert_allclose(b[near], want, rtol=1e-9)
    assert np.allclose(ribbon.bend_stiffness[:, 0] / ribbon.scene.section.a, b)


def test_tanh_law_reaches_the_bend_effect_on_the_named_components() -> None:
    scene = dersim.make_scene(rod=OPEN_ROD, bending={"law": "tanh", "kappa_y": 3.0, "alpha": 0.1,
                                                     "components": ["kappa2"]})
    assert moment_law(scene.bending) == MomentLaw(kappa_y=(0.0, 3.0), alpha=(0.0, 0.1))


def test_si_kappa_y_is_a_curvature() -> None:
    """κ_y (1/m) is multiplied by the length unit; segment ends and C are lengths."""
    si = dersim.make_scene(rod={"closed": False, "vertices": 20, "length": 0.2},
                           section={"youngs_modulus": 2e9, "mass_density": 1000.0, "width": 0.01,
                                    "thickness": 0.0005},
                           bending={"law": "tanh", "kappa_y": 25.0, "base": 0.5,
                                    "segment": [{"begin": 0.05, "end": 0.15, "C": 1e-4}]})
    assert si.bending.kappa_y == pytest.approx(25.0 * 0.2)
    assert (si.bending.segments[0].begin, si.bending.segments[0].C) == pytest.approx((0.25, 5e-4))


@pytest.mark.parametrize("bending, key, fragment", [
    ({"kappa_y": 2.0}, "bending.kappa_y", "is for bending.law = 'tanh'"),
    ({"alpha": 0.1}, "bending.alpha", "is for bending.law = 'tanh'"),
    ({"law": "tanh"}, "bending.kappa_y", "is required with bending.law = 'tanh'"),
    ({"law": "tanh", "kappa_y": 1.0, "components": []}, "bending.components", "at least one"),
    ({"law": "plastic"}, "bending.law", "one of ['linear', 'tanh']"),
    ({"law": "tanh", "kappa_y": -1.0}, "bending.kappa_y", "(0, inf)"),
    ({"base": 0.0}, "bending.base", "(0, 1e+06]"),
    ({"s": [0.0, 1.0]}, "bending.values", "is required with bending.s"),
    ({"s": [0.0, 0.5], "values": [1.0, 1.0]}, "bending.s", "must run from 0 to l = 1"),
    ({"s": [0.0, 0.6, 0.5, 1.0], "values": [1.0, 1.0, 1.0, 1.0]}, "bending.s[2]", "strictly increasing"),
    ({"s": [0.0, 1.0], "values": [1.0]}, "bending.values", "as many entries as bending.s"),
    ({"s": [0.0, 1.0], "values": [1.0, 0.0]}, "bending.values[1]", "(0, 1e+06]"),
    ({"s": [0.0, 1.0], "values": [1.0, 2.0], "base": 0.5}, "bending.base", "is for [[bending.segment]]"),
    ({"segment": [{"begin": 0.1, "end": 0.4}]}, "bending.segment[0].C", "is required"),
    ({"segment": [{"begin": 0.4, "end": 0.1, "C": 0.01}]}, "bending.segment[0].end", "must exceed"),
    ({"segment": [{"begin": 0.5, "end": 1.5, "C": 0.01}]}, "bending.segment[0].end", "at most l"),
    ({"segment": [{"begin": 0.1, "end": 0.4, "C": 0.01}, {"begin": 0.3, "end": 0.6, "C": 0.01}]},
     "bending.segment[1].begin", "plateaus are disjoint"),
    ({"segment": [{"begin": 0.1, "end": 0.4, "C": 0.01}], "s": [0.0, 1.0], "values": [1.0, 1.0]},
     "bending.s", "conflicts with [[bending.segment]]"),
    ({"segment": [{"begin": 0.1, "end": 0.4, "C": 0.01, "width": 2}]}, "bending.segment[0].width",
     "unknown key"),
])
def test_bending_errors_name_key_value_and_allowed(bending: dict, key: str, fragment: str) -> None:
    with pytest.raises(SceneError) as info:
        dersim.make_scene(rod=OPEN_ROD, bending=bending)
    assert info.value.key == key and fragment in str(info.value) and "\n" not in str(info.value)


def test_closed_table_must_be_periodic() -> None:
    with pytest.raises(SceneError, match=r"bending.values = .*B\(l\) = B\(0\)"):
        dersim.make_scene(rod={"closed": True, "vertices": 20},
                          bending={"s": [0.0, 1.0], "values": [1.0, 2.0]})
