"""The Δ toolkit against the paper's closed forms (eq. (1), SI §1 and §5) and independent evaluations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from scenarios.delta import (PROFILE_KINDS, DeltaProfile, LorentzProfile, MixedProfile, Power6Profile,
                          crease_angle_error, delta, delta_antiderivative, delta_cell_integral,
                          make_profile, nominal_fraction, periodic_cell_integral)

mpmath = pytest.importorskip("mpmath")

PAPER_C = 0.002
PAPER_PLATEAU = 2e-4 * PAPER_C
CASES = [(1.0, PAPER_C, PAPER_PLATEAU), (0.3, 1e-4, 0.0), (0.0, 0.05, 0.2), (2.0, 1e-3, 1.0)]
"""(centre, C, plateau): the paper's sharp crease, a spike, a blunt crease, a boxcar."""


def bounds(centre: float, plateau: float) -> tuple[float, float]:
    return centre - 0.5 * plateau, centre + 0.5 * plateau


def quad_delta(s0: float, s1: float, l_b: float, l_e: float, C: float) -> float:
    """∫_{s0}^{s1} Δ by adaptive quadrature, split at the profile's edges."""
    marks = [l_b - k * C for k in (40, 20, 10, 5, 2)] + [l_b, l_e] + [l_e + k * C for k in (2, 5, 10, 20, 40)]
    pts = sorted({s0, s1, *[p for p in marks if s0 < p < s1]})
    return sum(quad(lambda x: float(delta(x, l_b, l_e, C)), a, b, epsabs=1e-15, epsrel=1e-13,
                    limit=200)[0] for a, b in zip(pts, pts[1:]))


def mp_cdf(s: float, l_b: float, l_e: float, C: float) -> "mpmath.mpf":
    """∫_{-∞}^{s} Δ by the paper's closed form (SI eq. (S2)) in 350-digit arithmetic, which survives
    the cancellation of the log-cosh terms far in either tail."""
    with mpmath.workdps(350):
        s, l_b, l_e, C = (mpmath.mpf(x) for x in (s, l_b, l_e, C))
        u_b, u_e = (s - l_b) / C, (s - l_e) / C
        if l_e == l_b:
            return (1 + mpmath.tanh(u_b)) / 2
        w = (l_e - l_b) / C
        return (mpmath.log(mpmath.cosh(u_b)) - mpmath.log(mpmath.cosh(u_e)) + w) / (2 * w)


# --- unit mass -------------------------------------------------------------------------------------

@pytest.mark.parametrize("centre, C, plateau", CASES)
def test_unit_mass(centre: float, C: float, plateau: float) -> None:
    l_b, l_e = bounds(centre, plateau)
    assert float(delta_cell_integral(centre - 1e3, centre + 1e3, l_b, l_e, C)) == pytest.approx(1.0,
                                                                                                 abs=1e-15)
    assert float(delta_cell_integral(-np.inf, np.inf, l_b, l_e, C)) == pytest.approx(1.0, abs=1e-15)
    wide = 0.5 * plateau + 40 * C  # the mass beyond is below e^{-80}
    assert quad_delta(centre - wide, centre + wide, l_b, l_e, C) == pytest.approx(1.0, abs=1e-11)


# --- E_r of SI eq. (S3) ----------------------------------------------------------------------------

def test_crease_angle_error_maximum() -> None:
    assert float(crease_angle_error(2.0, 0.0)) == pytest.approx(1 - math.tanh(2.0), rel=1e-14)
    assert round(float(crease_angle_error(2.0, 0.0)), 3) == 0.036
    assert float(crease_angle_error(4.0, 0.0)) < 6.71e-4
    ratios = np.logspace(-12, 4, 200)
    for beta in (0.5, 2.0, 4.0):
        e = crease_angle_error(beta, ratios)
        assert np.all(e <= 1 - math.tanh(beta) + 1e-16)
        assert np.all(np.diff(e) <= 1e-16), "E_r decreases as the plateau widens"
        assert e[-1] < 1e-3


@pytest.mark.parametrize("beta", [0.5, 2.0, 4.0])
@pytest.mark.parametrize("ratio", [0.0, 1e-9, 2e-4, 0.3, 5.0, 80.0])
def test_crease_angle_error_against_quadrature(beta: float, ratio: float) -> None:
    C, l_b = 0.01, 0.5
    l_e = l_b + ratio * C
    inside = quad_delta(l_b - beta * C, l_e + beta * C, l_b, l_e, C)
    assert float(crease_angle_error(beta, ratio)) == pytest.approx(1 - inside, abs=1e-12)
    exact = float(delta_cell_integral(l_b - beta * C, l_e + beta * C, l_b, l_e, C))
    assert float(crease_angle_error(beta, ratio)) == pytest.approx(1 - exact, abs=5e-15)


def test_crease_angle_error_full_relative_accuracy() -> None:
    """Regression: the log-cosh difference once lost up to 1e-4 of E_r for ratios 1e-8…1e-5."""
    with mpmath.workdps(60):
        for beta in (0.0, 0.5, 2.0, 4.0, 10.0):
            for ratio in [0.0, *np.logspace(-14, 4, 37)]:
                b, r = mpmath.mpf(beta), mpmath.mpf(float(ratio))
                ref = 1 - mpmath.tanh(b) if ratio == 0 else \
                    1 - (mpmath.log(mpmath.cosh(r + b)) - mpmath.log(mpmath.cosh(b))) / r
                assert float(crease_angle_error(beta, ratio)) == pytest.approx(float(ref), rel=4e-15)


# --- limits ----------------------------------------------------------------------------------------

def test_boxcar_limit() -> None:
    l_b, l_e, C = 0.2, 0.7, 1e-5
    inside = np.linspace(l_b + 20 * C, l_e - 20 * C, 101)
    np.testing.assert_allclose(delta(inside, l_b, l_e, C), 1 / (l_e - l_b), rtol=1e-15)
    outside = np.concatenate([np.linspace(0.0, l_b - 20 * C, 50), np.linspace(l_e + 20 * C, 1.0, 50)])
    assert np.all(delta(outside, l_b, l_e, C) < 1e-16)
    assert float(delta(l_b, l_b, l_e, C)) == pytest.approx(0.5 / (l_e - l_b), rel=1e-12)


def test_spike_limit() -> None:
    l, C = 0.4, 3e-3
    s = l + C * np.linspace(-30, 30, 241)
    spike = 1 / (2 * C * np.cosh((s - l) / C) ** 2)
    np.testing.assert_allclose(delta(s, l, l, C), spike, rtol=1e-13)
    np.testing.assert_allclose(delta(s, l - 1e-13, l + 1e-13, C), spike, rtol=1e-9)
    np.testing.assert_allclose(delta_antiderivative(s, l, l, C), 0.5 * (1 + np.tanh((s - l) / C)),
                               rtol=1e-14, atol=1e-16)


def test_symmetric_and_maximal_at_centre() -> None:
    for centre, C, plateau in CASES:
        l_b, l_e = bounds(centre, plateau)
        x = np.linspace(0, 5 * C + plateau, 77)
        np.testing.assert_allclose(delta(centre + x, l_b, l_e, C), delta(centre - x, l_b, l_e, C),
                                   rtol=1e-12)
        assert np.all(delta(centre + x, l_b, l_e, C) <= delta(centre, l_b, l_e, C) * (1 + 1e-15))


@pytest.mark.parametrize("centre, C, plateau", CASES)
def test_density_against_mpmath(centre: float, C: float, plateau: float) -> None:
    """Regression: the density once lost ~1e-11 relative inside a wide plateau (exp of a difference
    of large log-cosh terms)."""
    l_b, l_e = bounds(centre, plateau)
    for u in (-300.0, -40.0, -3.0, -0.1, 0.0, 0.3, 0.5, 0.7, 1.0, 1.2, 5.0, 80.0, 250.0):
        s = l_b + u * (l_e - l_b) if 0.0 <= u <= 1.0 else (l_b + u * C if u < 0 else l_e + (u - 1) * C)
        with mpmath.workdps(40):
            x, a, b, c = (mpmath.mpf(float(v)) for v in (s, l_b, l_e, C))
            ref = 1 / (2 * c * mpmath.cosh((x - a) / c) ** 2) if a == b else \
                mpmath.sinh((b - a) / c) / (2 * (b - a) * mpmath.cosh((x - a) / c) * mpmath.cosh((x - b) / c))
        assert float(delta(s, l_b, l_e, C)) == pytest.approx(float(ref), rel=1e-15 * (2 * abs(u) + 8))


# --- antiderivative far out ------------------------------------------------------------------------

@pytest.mark.parametrize("centre, C, plateau", CASES)
def test_antiderivative_tails_against_mpmath(centre: float, C: float, plateau: float) -> None:
    l_b, l_e = bounds(centre, plateau)
    for u in (-0.5, -2.0, -10.0, -40.0, -100.0, -300.0):
        s_left = l_b + u * C
        ref = mp_cdf(s_left, l_b, l_e, C)
        got = float(delta_antiderivative(s_left, l_b, l_e, C))
        tol = 1e-15 * (4 * abs(u) + 8)  # the rounding of u itself costs ~2|u| ulp
        assert got == pytest.approx(float(ref), rel=tol)
        # the right tail ∫_s^∞, mirrored, by the cell integral (1 − F(s) itself would round to 1)
        s_right = l_e - u * C
        tail = float(delta_cell_integral(s_right, np.inf, l_b, l_e, C))
        assert tail == pytest.approx(float(1 - mp_cdf(s_right, l_b, l_e, C)), rel=tol)


@pytest.mark.parametrize("C, plateau", [(1e-3, 0.4), (PAPER_C, PAPER_PLATEAU), (0.1, 0.1)])
def test_antiderivative_near_the_centre_against_mpmath(C: float, plateau: float) -> None:
    centre = 0.25
    l_b, l_e = bounds(centre, plateau)
    points = np.concatenate([np.linspace(l_b, l_e, 11), np.linspace(l_b - 3 * C, l_e + 3 * C, 23)])
    for s in points:
        assert float(delta_antiderivative(s, l_b, l_e, C)) == pytest.approx(float(mp_cdf(s, l_b, l_e, C)),
                                                                            rel=2e-15)


@pytest.mark.parametrize("centre, C, plateau", CASES)
def test_no_overflow_far_out(centre: float, C: float, plateau: float) -> None:
    l_b, l_e = bounds(centre, plateau)
    u = np.array([-1e6, -1e5, -1e3, -400.0, 400.0, 1e3, 1e5, 1e6])
    s = np.where(u < 0, l_b, l_e) + u * C
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        d = delta(s, l_b, l_e, C)
        F = delta_antiderivative(s, l_b, l_e, C)
        right = delta_cell_integral(s, np.inf, l_b, l_e, C)
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(F)) and np.all(np.isfinite(right))
    assert np.all(d == 0.0) or np.all(d < 1e-300)
    np.testing.assert_array_equal(F[:4], 0.0)  # e^{-800} underflows: exactly 0, not noise
    np.testing.assert_array_equal(F[4:], 1.0)
    np.testing.assert_array_equal(right[4:], 0.0)
    # asymptotics e^{-2|u|}: the left mass at u = -350 is e^{2u}(1 - e^{-2w})/(2w)
    w = plateau / C
    u0 = -350.0
    expect = math.exp(2 * u0) * (1.0 if w == 0 else -math.expm1(-2 * w) / (2 * w))
    assert float(delta_antiderivative(l_b + u0 * C, l_b, l_e, C)) == pytest.approx(expect, rel=1e-12)


# --- additivity ------------------------------------------------------------------------------------

@pytest.mark.parametrize("centre, C, plateau", CASES)
def test_cell_integral_additive_over_random_partitions(centre: float, C: float, plateau: float) -> None:
    l_b, l_e = bounds(centre, plateau)
    rng = np.random.default_rng(7)
    lo, hi = centre - plateau - 30 * C, centre + plateau + 30 * C
    for n in (1, 2, 7, 100, 3000):
        cuts = np.sort(np.concatenate([[lo, hi], rng.uniform(lo, hi, n)]))
        parts = delta_cell_integral(cuts[:-1], cuts[1:], l_b, l_e, C)
        assert np.all(parts >= 0.0)
        assert parts.sum() == pytest.approx(float(delta_cell_integral(lo, hi, l_b, l_e, C)), abs=1e-14)
        assert parts.sum() == pytest.approx(1.0, abs=1e-14)


def test_periodic_cell_integral_sums_to_one_on_a_ring() -> None:
    period = 1.0
    edges = np.linspace(0.0, period, 301)
    for kind in PROFILE_KINDS:
        profile = make_profile(kind, 0.5, PAPER_C, PAPER_PLATEAU)
        total = periodic_cell_integral(profile, edges[:-1], edges[1:], period).sum()
        # δ1, δ3 lose their algebraic tails beyond ±2.5 periods: about C/(5π period)
        assert total == pytest.approx(1.0, abs=1e-14 if kind in ("delta", "delta2") else 1e-3)


# --- δ1, δ2, δ3 of SI §5 ---------------------------------------------------------------------------

@pytest.mark.parametrize("cls", [LorentzProfile, Power6Profile, MixedProfile])
def test_alternative_profiles_have_unit_mass(cls: type) -> None:
    p = cls(1.0, 0.003)
    assert float(p.cell_integral(-np.inf, np.inf)) == pytest.approx(1.0, abs=1e-15)
    pts = [-np.inf, 1.0 - 0.03, 1.0, 1.0 + 0.03, np.inf]
    mass = sum(quad(lambda x: float(p.density(x)), a, b, epsabs=1e-14, epsrel=1e-12, limit=400)[0]
               for a, b in zip(pts, pts[1:]))
    assert mass == pytest.approx(1.0, abs=1e-9)
    rng = np.random.default_rng(3)
    cuts = np.sort(rng.uniform(0.9, 1.1, 500))
    parts = p.cell_integral(cuts[:-1], cuts[1:])
    assert np.all(parts >= 0.0)
    assert parts.sum() == pytest.approx(float(p.cell_integral(cuts[0], cuts[-1])), abs=1e-14)
    a, b = 1.0 + 0.0011, 1.0 + 0.0173
    assert float(p.cell_integral(a, b)) == pytest.approx(quad(lambda x: float(p.density(x)), a, b,
                                                              epsabs=1e-15, epsrel=1e-13)[0], rel=1e-10)


@pytest.mark.parametrize("kind", ["delta1", "delta2", "delta3"])
def test_matched_widths_hold_the_same_fraction(kind: str) -> None:
    half, fraction = nominal_fraction(PAPER_C, PAPER_PLATEAU)
    assert round(fraction, 3) == 0.964
    p = make_profile(kind, 1.0, PAPER_C, PAPER_PLATEAU)
    assert float(p.cell_integral(1 - half, 1 + half)) == pytest.approx(fraction, abs=1e-12)
    # and that width is the only one: 1 % narrower holds more of the crease there, 1 % wider less
    cls = {"delta1": LorentzProfile, "delta2": Power6Profile, "delta3": MixedProfile}[kind]
    narrower, wider = (float(cls(1.0, f * p.C).cell_integral(1 - half, 1 + half)) for f in (0.99, 1.01))
    assert narrower > fraction + 1e-5 and wider < fraction - 1e-5
    # SI §5 as printed: ∫_{0.996}^{1.004} δ_i = 96.4 %, the same as Δ over that interval
    delta_share = float(DeltaProfile(1.0, PAPER_C, PAPER_PLATEAU).cell_integral(0.996, 1.004))
    assert float(p.cell_integral(0.996, 1.004)) == pytest.approx(delta_share, abs=2e-5)
    assert round(float(p.cell_integral(0.996, 1.004)), 3) == 0.964
    assert float(p.density(1.0 + 1e300)) == 0.0 or float(p.density(1.0 + 1e300)) < 1e-290


def test_power6_density_far_left_is_quiet() -> None:
    p = Power6Profile(0.0, 1e-3)
    with np.errstate(over="raise", invalid="raise"):
        assert float(p.density(-1e200)) == 0.0


def test_invalid_profile_parameters() -> None:
    with pytest.raises(ValueError, match="C"):
        delta(0.0, 0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="l_e"):
        delta_cell_integral(0.0, 1.0, 1.0, 0.5, 0.1)
    with pytest.raises(ValueError, match="profile kind"):
        make_profile("gauss", 0.0, 0.1, 0.0)


# --- properties over random (C, plateau, s) --------------------------------------------------------

widths = st.floats(1e-5, 1.0)
plateau_ratios = st.one_of(st.just(0.0), st.floats(1e-9, 1e-3), st.floats(1e-3, 1e3))
offsets = st.floats(-60.0, 60.0)


@settings(max_examples=150, deadline=None)
@given(C=widths, ratio=plateau_ratios, u=offsets)
def test_property_density_and_cdf(C: float, ratio: float, u: float) -> None:
    centre = 0.7
    l_b, l_e = bounds(centre, ratio * C)
    s = centre + u * (C + 0.5 * ratio * C)
    d = float(delta(s, l_b, l_e, C))
    assert math.isfinite(d) and d >= 0.0
    assert d <= float(delta(centre, l_b, l_e, C)) * (1 + 1e-14)
    F = float(delta_antiderivative(s, l_b, l_e, C))
    mirror = float(delta_antiderivative(l_b + l_e - s, l_b, l_e, C))
    assert 0.0 <= F <= 1.0
    assert F + mirror == pytest.approx(1.0, abs=1e-13)
    assert F == pytest.approx(float(mp_cdf(s, l_b, l_e, C)), rel=1e-11, abs=1e-300)


@settings(max_examples=100, deadline=None)
@given(C=widths, ratio=plateau_ratios, u0=offsets, du=st.floats(0.0, 40.0))
def test_property_cell_integral(C: float, ratio: float, u0: float, du: float) -> None:
    centre = -0.2
    l_b, l_e = bounds(centre, ratio * C)
    scale = C + 0.5 * ratio * C
    s0, s1 = centre + u0 * scale, centre + (u0 + du) * scale
    cell = float(delta_cell_integral(s0, s1, l_b, l_e, C))
    assert 0.0 <= cell <= 1.0 + 1e-15
    F0, F1 = (float(delta_antiderivative(x, l_b, l_e, C)) for x in (s0, s1))
    assert cell == pytest.approx(F1 - F0, abs=2e-15)
    assert cell == pytest.approx(quad_delta(s0, s1, l_b, l_e, C), rel=1e-8, abs=1e-13)
    mid = 0.5 * (s0 + s1)
    split = float(delta_cell_integral(s0, mid, l_b, l_e, C) + delta_cell_integral(mid, s1, l_b, l_e, C))
    assert split == pytest.approx(cell, rel=1e-13, abs=1e-15)
