"""The Δ toolkit: the regularized Dirac delta of eq. (1), its exact antiderivative, the crease-angle
error of SI section 1, and the alternative profiles δ1, δ2, δ3 of SI section 5.

All lengths are in the rod's nondimensional arclength (a facet of a creased annulus has length 1).

    Δ_C^{(l_b,l_e)}(s) = [tanh((s − l_b)/C) − tanh((s − l_e)/C)] / (2 (l_e − l_b))          (1)

Every function is written in log-cosh form so that it neither overflows nor loses digits far from the
profile: with w = (l_e − l_b)/C and u = (s − l_b)/C, the density is
sinh(w) / (2 w C cosh(u) cosh(u − w)), and the cumulative integral on either side of the profile is a
``log1p`` of an exactly computed small quantity, accurate to a few ulps for |s − l|/C up to 10⁶ and
beyond.

A profile is any object with ``density(s)`` and ``cell_integral(s0, s1)`` (the exact ∫_{s0}^{s1}, computed
without cancellation); the rest-curvature code integrates κ over Voronoi cells through that method only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

LOG2 = math.log(2.0)


def logcosh(u: ArrayLike) -> NDArray[np.float64]:
    """log(cosh(u)) without overflow, exact to rounding for all finite u."""
    a = np.abs(np.asarray(u, dtype=np.float64))
    return a + np.log1p(np.exp(-2.0 * a)) - LOG2


def logsinh(w: ArrayLike) -> NDArray[np.float64]:
    """log(sinh(w)) for w > 0, without overflow."""
    w = np.asarray(w, dtype=np.float64)
    return w + np.log1p(-np.exp(-2.0 * w)) - LOG2


def _sinhc(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """sinh(w)/w with its limit 1 at w = 0 (used only for w small enough not to overflow)."""
    out = np.ones_like(w)
    nz = w != 0.0
    out[nz] = np.sinh(w[nz]) / w[nz]
    return out


def delta(s: ArrayLike, l_b: float, l_e: float, C: float) -> NDArray[np.float64]:
    """Δ_C^{(l_b,l_e)}(s) of eq. (1); l_e = l_b gives the spike limit 1/(2C cosh²((s − l_b)/C))."""
    _check_profile(l_b, l_e, C)
    s = np.asarray(s, dtype=np.float64)
    w = (l_e - l_b) / C
    u_b = (s - l_b) / C
    u_e = u_b - w
    if w < 20.0:
        amp = np.log(_sinhc(np.atleast_1d(np.float64(w))))[0]
    else:
        amp = float(logsinh(w)) - math.log(w)
    return np.exp(amp - logcosh(u_b) - logcosh(u_e)) / (2.0 * C)


def _left_mass(u_b: NDArray[np.float64], w: float) -> NDArray[np.float64]:
    """∫_{-∞}^{s} Δ ds for s ≤ l_b (u_b = (s − l_b)/C ≤ 0), accurate relative to its own size.

    Equals log1p(e^{2u_b}(1 − e^{−2w}) / (1 + e^{2(u_b − w)})) / (2w); every factor is at most 1.
    """
    x_b = np.exp(2.0 * u_b)
    x_e = np.exp(2.0 * (u_b - w))
    if w == 0.0:
        return x_b / (1.0 + x_b)
    return np.log1p(-x_b * math.expm1(-2.0 * w) / (1.0 + x_e)) / (2.0 * w)


def _cdf_below(s: NDArray[np.float64], l_b: float, l_e: float, C: float) -> NDArray[np.float64]:
    """∫_{-∞}^{s} Δ ds for s at or left of the centre, accurate relative to its own size."""
    w = (l_e - l_b) / C
    u_b = (s - l_b) / C
    u_e = u_b - w
    if w == 0.0:
        return _left_mass(u_b, 0.0)
    inside = s > l_b
    out = _left_mass(np.minimum(u_b, 0.0), w)
    return np.where(inside, 0.5 + (logcosh(u_b) - logcosh(u_e)) / (2.0 * w), out)


def _tail_above(s: NDArray[np.float64], l_b: float, l_e: float, C: float) -> NDArray[np.float64]:
    """∫_{s}^{∞} Δ ds for s at or right of the centre: the mirror image of ``_cdf_below``."""
    return _cdf_below(l_b + l_e - s, l_b, l_e, C)


def delta_antiderivative(s: ArrayLike, l_b: float, l_e: float, C: float) -> NDArray[np.float64]:
    """The cumulative integral ∫_{-∞}^{s} Δ ds of SI eq. (S2), rising from 0 to 1.

    Left of the centre it is a log1p of an exactly computed small quantity; right of it, one minus the
    equally exact right tail.
    """
    _check_profile(l_b, l_e, C)
    s = np.asarray(s, dtype=np.float64)
    centre = 0.5 * (l_b + l_e)
    below = _cdf_below(np.minimum(s, centre), l_b, l_e, C)
    above = 1.0 - _tail_above(np.maximum(s, centre), l_b, l_e, C)
    return np.where(s <= centre, below, above)


def delta_cell_integral(s0: ArrayLike, s1: ArrayLike, l_b: float, l_e: float, C: float
                        ) -> NDArray[np.float64]:
    """∫_{s0}^{s1} Δ ds (s0 ≤ s1) without cancellation.

    The interval is split at the centre; the left part is a difference of left masses, the right part
    a difference of right tails, so a cell far out in either tail keeps full relative accuracy.
    """
    _check_profile(l_b, l_e, C)
    s0, s1 = np.broadcast_arrays(np.asarray(s0, dtype=np.float64), np.asarray(s1, dtype=np.float64))
    centre = 0.5 * (l_b + l_e)
    lo_left = np.minimum(s0, centre)
    hi_left = np.minimum(s1, centre)
    left = _cdf_below(hi_left, l_b, l_e, C) - _cdf_below(lo_left, l_b, l_e, C)
    lo_right = np.maximum(s0, centre)
    hi_right = np.maximum(s1, centre)
    right = _tail_above(lo_right, l_b, l_e, C) - _tail_above(hi_right, l_b, l_e, C)
    return left + right


def crease_angle_error(beta: ArrayLike, ratio: ArrayLike) -> NDArray[np.float64]:
    """E_r of SI eq. (S3): the part of ∫Δ lying outside [l_b − βC, l_e + βC], with ratio = (l_e − l_b)/C.

    E_r = 1 − ln(cosh(ratio + β)/cosh β)/ratio, whose maximum over ratio (at ratio → 0) is 1 − tanh β.
    """
    beta = np.asarray(beta, dtype=np.float64)
    r = np.asarray(ratio, dtype=np.float64)
    r, beta = np.broadcast_arrays(r, beta)
    out = np.empty(r.shape)
    small = r < 1e-8
    out[small] = 1.0 - np.tanh(beta[small]) - 0.5 * r[small] / np.cosh(beta[small]) ** 2
    big = ~small
    out[big] = 1.0 - (logcosh(r[big] + beta[big]) - logcosh(beta[big])) / r[big]
    return out


def _check_profile(l_b: float, l_e: float, C: float) -> None:
    if not (C > 0.0 and math.isfinite(C)):
        raise ValueError(f"Δ profile: C = {C!r} must be a positive finite width")
    if not (l_e >= l_b):
        raise ValueError(f"Δ profile: l_e = {l_e!r} must be ≥ l_b = {l_b!r}")


class Profile(Protocol):
    """A unit-mass rest-curvature profile on the arclength axis."""

    def density(self, s: ArrayLike) -> NDArray[np.float64]: ...

    def cell_integral(self, s0: ArrayLike, s1: ArrayLike) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class DeltaProfile:
    """Δ_C^{(l_b,l_e)} of eq. (1). ``plateau`` is l_e − l_b; the profile is centred at ``centre``."""

    centre: float
    C: float
    plateau: float

    @property
    def l_b(self) -> float:
        return self.centre - 0.5 * self.plateau

    @property
    def l_e(self) -> float:
        return self.centre + 0.5 * self.plateau

    def density(self, s: ArrayLike) -> NDArray[np.float64]:
        return delta(s, self.l_b, self.l_e, self.C)

    def cell_integral(self, s0: ArrayLike, s1: ArrayLike) -> NDArray[np.float64]:
        return delta_cell_integral(s0, s1, self.l_b, self.l_e, self.C)

    @property
    def support_halfwidth(self) -> float:
        """Distance from the centre beyond which the remaining mass is below 1e-17."""
        return 0.5 * self.plateau + 20.0 * self.C


@dataclass(frozen=True)
class LorentzProfile:
    """δ1 of SI eq. (S9): C1/(π((s − c)² + C1²))."""

    centre: float
    C: float

    def density(self, s: ArrayLike) -> NDArray[np.float64]:
        x = np.asarray(s, dtype=np.float64) - self.centre
        return self.C / (math.pi * (x * x + self.C * self.C))

    def cell_integral(self, s0: ArrayLike, s1: ArrayLike) -> NDArray[np.float64]:
        a = (np.asarray(s0, dtype=np.float64) - self.centre) / self.C
        b = (np.asarray(s1, dtype=np.float64) - self.centre) / self.C
        # atan(b) − atan(a) = atan((b − a)/(1 + ab)) when ab > −1, exact for far tails.
        same_side = a * b > 0.0
        diff = np.where(same_side, np.arctan((b - a) / (1.0 + a * b)), np.arctan(b) - np.arctan(a))
        return diff / math.pi

    @property
    def support_halfwidth(self) -> float:
        return math.inf


@dataclass(frozen=True)
class Power6Profile:
    """δ2 of SI eq. (S9): (1 + ((s − c)/C2)⁶)^(−7/6) / (2 C2), antiderivative ½ x (1 + x⁶)^(−1/6)."""

    centre: float
    C: float

    def density(self, s: ArrayLike) -> NDArray[np.float64]:
        x = (np.asarray(s, dtype=np.float64) - self.centre) / self.C
        return 1.0 / (2.0 * self.C) * np.exp(-7.0 / 6.0 * np.log1p(np.minimum(x, 1e50) ** 6))

    @staticmethod
    def _half_cdf(x: NDArray[np.float64]) -> NDArray[np.float64]:
        """½ x (1 + x⁶)^(−1/6), odd, tending to ±½."""
        ax = np.abs(x)
        inner = np.where(ax <= 1.0, ax * (1.0 + ax ** 6) ** (-1.0 / 6.0),
                         (1.0 + np.minimum(ax, 1e50) ** -6.0) ** (-1.0 / 6.0))
        return 0.5 * np.sign(x) * inner

    @staticmethod
    def _tail(x: NDArray[np.float64]) -> NDArray[np.float64]:
        """∫_{|x|}^{∞} of the unit density in x: ½ (1 − (1 + x⁻⁶)^(−1/6)), without cancellation."""
        ax = np.maximum(np.abs(x), 1e-300)
        t = ax ** -6.0
        return -0.5 * np.expm1(-np.log1p(t) / 6.0)

    def cell_integral(self, s0: ArrayLike, s1: ArrayLike) -> NDArray[np.float64]:
        a = (np.asarray(s0, dtype=np.float64) - self.centre) / self.C
        b = (np.asarray(s1, dtype=np.float64) - self.centre) / self.C
        a, b = np.broadcast_arrays(a, b)
        direct = self._half_cdf(b) - self._half_cdf(a)
        right = (a >= 1.0)
        left = (b <= -1.0)
        out = np.where(right, self._tail(a) - self._tail(b), direct)
        return np.where(left, self._tail(b) - self._tail(a), out)

    @property
    def support_halfwidth(self) -> float:
        return 1e4 * self.C


@dataclass(frozen=True)
class MixedProfile:
    """δ3 of SI eq. (S9): the mean of δ1 and δ2, each with the same width C3."""

    centre: float
    C: float

    def density(self, s: ArrayLike) -> NDArray[np.float64]:
        return 0.5 * (LorentzProfile(self.centre, self.C).density(s)
                      + Power6Profile(self.centre, self.C).density(s))

    def cell_integral(self, s0: ArrayLike, s1: ArrayLike) -> NDArray[np.float64]:
        return 0.5 * (LorentzProfile(self.centre, self.C).cell_integral(s0, s1)
                      + Power6Profile(self.centre, self.C).cell_integral(s0, s1))

    @property
    def support_halfwidth(self) -> float:
        return math.inf


PROFILE_KINDS = ("delta", "delta1", "delta2", "delta3")


def nominal_fraction(C: float, plateau: float) -> tuple[float, float]:
    """Half-width of Δ's nominal crease region [l_b − 2C, l_e + 2C] and the fraction of ∫Δ inside it."""
    half = 2.0 * C + 0.5 * plateau
    return half, 1.0 - float(crease_angle_error(2.0, plateau / C))


def matched_width(kind: str, C: float, plateau: float) -> float:
    """The width C_i of δ1, δ2 or δ3 holding the same fraction of the crease inside Δ's nominal region.

    SI section 5: ∫ over [c − h, c + h] of δ_i equals ∫ of Δ over its nominal region (96.4 % for
    C = 0.002, l_e − l_b = 2×10⁻⁴ C, h = 0.004).
    """
    half, fraction = nominal_fraction(C, plateau)
    if kind == "delta":
        return C
    if kind == "delta1":
        return half / math.tan(0.5 * math.pi * fraction)
    if kind == "delta2":
        x = (fraction ** 6 / (1.0 - fraction ** 6)) ** (1.0 / 6.0)
        return half / x
    if kind == "delta3":
        from scipy.optimize import brentq

        def mass_inside(width: float) -> float:
            return float(MixedProfile(0.0, width).cell_integral(-half, half)) - fraction

        return brentq(mass_inside, half * 1e-6, half * 1e3, xtol=1e-16 * half, rtol=1e-14)
    raise ValueError(f"profile kind {kind!r} is not one of {PROFILE_KINDS}")


def make_profile(kind: str, centre: float, C: float, plateau: float) -> Profile:
    """A unit-mass profile of the given kind at ``centre``; δ1–δ3 take the width matched to Δ(C, plateau)."""
    if kind == "delta":
        return DeltaProfile(centre, C, plateau)
    width = matched_width(kind, C, plateau)
    if kind == "delta1":
        return LorentzProfile(centre, width)
    if kind == "delta2":
        return Power6Profile(centre, width)
    if kind == "delta3":
        return MixedProfile(centre, width)
    raise ValueError(f"profile kind {kind!r} is not one of {PROFILE_KINDS}")


def periodic_cell_integral(profile: Profile, s0: ArrayLike, s1: ArrayLike, period: float
                           ) -> NDArray[np.float64]:
    """∫_{s0}^{s1} of the profile wrapped onto a ring of the given period (images at ±period, ±2 period).

    Δ and δ2 have negligible mass beyond one period; δ1 and δ3 have algebraic tails, for which five
    images leave an error of order C/(5π period), stated in docs/scenes.md.
    """
    total = np.zeros(np.broadcast(np.asarray(s0), np.asarray(s1)).shape)
    for k in (-2, -1, 0, 1, 2):
        total = total + profile.cell_integral(np.asarray(s0) - k * period, np.asarray(s1) - k * period)
    return total
