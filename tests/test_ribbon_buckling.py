"""SI §6's clamped–clamped ribbon with reduced-width creases in the dynamics (library scene
``ribbon_reduced_width``, 202 vertices, δ ramped to 0.06 over 60 time units with damping 1) against the
statics' planar elastica: the buckling load P_b within 1 % for w_c/w = 1, 0.5, 0.1 and the
force–displacement curves within 0.2 % over δ ∈ [0.01, 0.05] (measured: P_b 1e-6, 7e-6, 1.6e-4; curves
4.8e-5, 4.9e-5, 9.2e-4). 4–6 s per case (20–40 s at load 19): w_c/w = 0.1, the hardest, runs by
default, the others under -m slow."""

from __future__ import annotations

import math

import pytest

from studies.ribbon import compare


@pytest.mark.parametrize("wc_ratio", [pytest.param(1.0, marks=pytest.mark.slow),
                                      pytest.param(0.5, marks=pytest.mark.slow), 0.1])
def test_ribbon_buckling_load_matches_the_elastica(wc_ratio: float) -> None:
    run = compare(wc_ratio)
    assert abs(run["fit_bias"]) < 1e-5  # the fit itself, on the statics' own branch
    if wc_ratio == 1.0:
        assert run["P_b_statics"] == pytest.approx(1.0, abs=1e-9)  # 4π² b: Euler's clamped column
    else:
        assert wc_ratio < run["P_b_statics"] < 1.0 - 0.02  # Rayleigh bounds 4π² b (w_c/w, 1)
    assert abs(run["relative_error"]) < 0.01
    assert run["curve_error_max"] < 2e-3
    assert math.isfinite(run["P_b_dynamics"])


@pytest.mark.slow
def test_tanh_law_ribbon_follows_the_elastica() -> None:
    """The tanh law (κ_y = 5, α = 0.05 on κ2) at w_c/w = 0.5: P_b = (1 + α) × the linear one, and the
    softening branch's P(δ) within 0.2 % of the statics' (measured 6.8e-4)."""
    run = compare(0.5, law="tanh")
    assert run["P_b_statics"] == pytest.approx(1.05 * 0.9430508220043708, rel=1e-6)
    assert run["curve_error_max"] < 2e-3
    assert run["P_dynamics"][-1] < run["P_dynamics"][20] < run["P_b_statics"]
