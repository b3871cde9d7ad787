"""studies.discrete_loss: the observed mesh order and the Richardson extrapolation."""

from __future__ import annotations

import pytest

from studies.discrete_loss import mesh_order


@pytest.mark.parametrize("order", [1.0, 1.5, 2.0])
def test_mesh_order_recovers_a_power_law(order):
    k_inf, c = -2.3185, 0.7
    kappas = [k_inf + c * (3.0 / n) ** order for n in (200, 400, 800)]
    got = mesh_order(kappas)
    assert got["order"] == pytest.approx(order, rel=1e-9)
    assert got["extrapolated"] == pytest.approx(k_inf, rel=1e-9)


def test_mesh_order_refuses_a_non_monotone_sequence():
    assert mesh_order([-2.62, -2.33, -2.45])["order"] is None
