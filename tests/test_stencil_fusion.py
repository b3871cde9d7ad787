"""The fused bend + twist + stretch launch (dersim/effects/stencil.py) gives what the three effects'
own kernels give: energies per term, gradient and Hessian, to round-off, on open and closed rods, with
and without the Hessian and with stretch left out; and it is what a full evaluation runs."""

import numpy as np
import pytest

from dersim.effects.stencil import StencilTerms, edge_owners
from test_energies import Rig, random_rig


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("names", [("stretch", "bend", "twist", "gravity"), ("bend", "twist")])
def test_fused_matches_separate_kernels(closed: bool, names: tuple) -> None:
    base = random_rig(closed, seed=3, N=9)
    rig = Rig(base.rod, base.q.copy(), list(names), rest_kappa=base.kappa.numpy())
    fused = [f for f in rig.asm.fused if isinstance(f, StencilTerms)]
    assert len(fused) == 1 and {m.name for m in fused[0].members} == {"bend", "twist"} | (
        {"stretch"} & set(names))
    for hessian in (False, True):
        together = rig.eval(hessian, names)  # all members asked for: one fused launch
        e1, g1, h1 = (together.energy.numpy().copy(), together.grad.numpy().copy(),
                      together.hess.numpy().copy())
        e2, g2, h2 = 0.0, 0.0, 0.0
        for n in names:  # one term at a time: the effects' own kernels
            b = rig.eval(hessian, [n])
            e2, g2, h2 = e2 + b.energy.numpy(), g2 + b.grad.numpy(), h2 + b.hess.numpy()
        scale = 1.0 + np.max(np.abs(h2))
        np.testing.assert_allclose(e1, e2, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(g1, g2, rtol=0.0, atol=1e-13 * (1.0 + np.max(np.abs(g2))))
        np.testing.assert_allclose(h1, h2, rtol=0.0, atol=(1e-13 * scale) if hessian else 0.0)
        assert np.any(h1 != 0.0) == hessian


def test_every_edge_owned_once() -> None:
    for closed in (False, True):
        rig = random_rig(closed, N=7)
        owns = edge_owners(rig.rod.stencil_edges, rig.rod.n_edges)
        counts = np.zeros(rig.rod.n_edges, dtype=int)
        np.add.at(counts, rig.rod.stencil_edges[:, 0], owns[:, 0])
        np.add.at(counts, rig.rod.stencil_edges[:, 1], owns[:, 1])
        np.testing.assert_array_equal(counts, 1)
