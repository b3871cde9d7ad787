"""The damped, inertial fold normal form of ``studies.delay_normal_form`` against its closed-form limits."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from studies.delay_normal_form import (AIRY_ESCAPE, INERTIAL_EXPONENT, OVERDAMPED_EXPONENT, escape_time,
                                       fold_coefficient, inertia_parameter, local_exponent, predicted_lag)


def test_overdamped_escape_is_the_first_airy_zero():
    # X' = −T − X² is the Riccati form of Ai'' = s Ai (X = −Ai'(s)/Ai(s), s = −T): it escapes at Ai's first zero
    assert escape_time(0.0) == pytest.approx(AIRY_ESCAPE, rel=1e-8)


def _undamped_escape() -> float:
    """S* of Y'' = −S − Y² from its slow manifold: the ε → ∞ limit T*/ε^{2/5} (X = ε^{1/5} Y, T = ε^{2/5} S),
    integrated on its own here, without the damping term."""
    s0 = -40.0
    hit = lambda s, y: y[0] + 1e10  # noqa: E731
    hit.terminal = True
    sol = solve_ivp(lambda s, y: [y[1], -s - y[0] ** 2], (s0, 100.0), [math.sqrt(-s0), -0.5 / math.sqrt(-s0)],
                    events=hit, method="DOP853", rtol=1e-12, atol=1e-12)
    return float(sol.t_events[0][0])


def test_inertial_escape_scales_as_epsilon_two_fifths():
    limit = _undamped_escape()
    ratios = [escape_time(e) / e ** 0.4 for e in (1e2, 1e3, 1e4)]
    assert ratios[0] > ratios[1] > ratios[2] > limit  # damping delays the escape less and less
    assert ratios[2] == pytest.approx(limit, rel=2e-2)


def test_the_local_exponent_runs_from_two_thirds_to_four_fifths():
    small, large = local_exponent(1e-4), local_exponent(1e4)
    assert small == pytest.approx(OVERDAMPED_EXPONENT, abs=2e-3)
    assert large == pytest.approx(INERTIAL_EXPONENT, abs=1e-2)
    exponents = [local_exponent(e) for e in (1e-2, 1e-1, 1.0, 10.0, 100.0)]
    assert all(a < b for a, b in zip(exponents, exponents[1:]))


def test_predicted_lag_is_the_overdamped_law_when_damping_dominates():
    ab, alpha, r = 10.0, 200.0, 0.01  # ε = (0.1)^{1/3} / 200^{5/3} ≈ 7e-5
    assert inertia_parameter(ab, alpha, r) < 1e-4
    overdamped = (alpha ** 2 / ab) ** (1 / 3) * r ** (2 / 3) * AIRY_ESCAPE
    assert predicted_lag(ab, alpha, r) == pytest.approx(overdamped, rel=1e-3)


def test_fold_coefficient_recovers_ab_from_a_square_root_branch():
    kf, ab = 7.0, 3.5e4
    kappa = kf - np.array([1e-4, 2e-4, 4e-4, 8e-4])
    fit = fold_coefficient(kappa, 2.0 * np.sqrt(ab * (kf - kappa)), kf)
    assert fit["ab"] == pytest.approx(ab, rel=1e-12) and fit["spread"] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError):
        fold_coefficient(np.array([kf]), np.array([1.0]), kf)
