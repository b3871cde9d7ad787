"""The Δ toolkit: the regularized Dirac delta of eq. (1), its exact antiderivative, the crease-angle
error of SI section 1, and the alternative profiles δ1, δ2, δ3 of SI section 5.

All lengths are in the rod's nondimensional arclength (a facet of a creased annulus has length 1).

    Δ_C^{(l_b,l_e)}(s) = [tanh((s − l_b)/C) − tanh((s − l_e)/C)] / (2 (l_e − l_b))          (1)

Every function is written so that it neither overflows nor loses digits, near or far from the
profile. With w = (l_e − l_b)/C and the distance v ≤ 0 (in units of C) from s to the nearer edge of the
plateau, the density outside the plateau is t g(w) / (C (1 + t)(1 + t e^{−2w})) with t = e^{2v} and
g(w) = (1 − e^{−2w})/w, and inside it is (tanh u_b + tanh(−u_e)) / (2wC), sums of positive terms. The mass
beyond s on the near side is a ``log1p`` of an exactly computed small quantity, measured from the
nearer edge itself (never from a rounded centre), so both tails keep full relative accuracy for
|s − l|/C up to 10⁶ and beyond (until the value underflows).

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


def _g(w: float) -> float:
    """(1 − e^{−2w})/w with its limit 2 at w = 0."""
    return -math.expm1(-2.0 * w) / w if w > 0.0 else 2.0


def delta(s: ArrayLike, l_b: float, l_e: float, C: float) -> NDArray[np.float64]:
    """Δ_C^{(l_b,l_e)}(s) of eq. (1); l_e = l_b gives the spike limit 1/(2C cosh²((s − l_b)/C))."""
    _check_profile(l_b, l_e, C)
    s = np.asarray(s, dtype=np.float64)
    w = (l_e - l_b) / C
    u_b = (s - l_b) / C
    u_e = (s - l_e) / C
    v = np.minimum(np.minimum(u_b, -u_e), 0.0)  # ≤ 0: distance outside the plateau, nearer edge
    t = np.exp(2.0 * v)
    out = t * (_g(w) / C) / ((1.0 + t) * (1.0 + t * math.exp(-2.0 * w)))
    if w > 0.0:
        inside = (u_b > 0.0) & (u_e < 0.0)
        plateau = (np.tanh(np.maximum(u_b, 0.0)) + np.tanh(np.maximum(-u_e, 0.0))) / (2.0 * w * C)
        out = np.where(inside, plateau, out)
    return out


def _mass_below(u: NDArray[np.float64], w: float) -> NDArray[np.float64]:
    """The mass of Δ beyond a point at distance u·C inside the near edge (u ≤ w; u < 0 outside).

    Outside (u ≤ 0) it is log1p(e^{2u}(1 − e^{−2w}) / (1 + e^{2(u − w)})) / (2w), every factor positive;
    inside the plateau 0.5 + log(cosh u / cosh(u − w)) / (2w) (a log1p form for w ≤ 1).
    """
    u_out = np.minimum(u, 0.0)
    x_b = np.exp(2.0 * u_out)
    if w == 0.0:
        return x_b / (1.0 + x_b)
    x_e = np.exp(2.0 * (u_out - w))
    outside = np.log1p(x_b * (w * _g(w)) / (1.0 + x_e)) / (2.0 * w)
    u_in = np.clip(u, 0.0, w)
    if w <= 1.0:
        # log(cosh u / cosh(u − w)) = log1p(2 sinh²(w/2) + tanh(u − w) sinh w), no cancellation
        ratio = np.log1p(2.0 * math.sinh(0.5 * w) ** 2 + np.tanh(u_in - w) * math.sinh(w))
    else:
        ratio = logcosh(u_in) - logcosh(u_in - w)
    return np.where(u > 0.0, 0.5 + ratio / (2.0 * w), outside)


def _cdf_below(s: NDArray[np.float64], l_b: float, l_e: float, C: float) -> NDArray[np.float64]:
    """∫_{-∞}^{s} Δ ds for s at or left of the centre, accurate relative to its own size."""
    return _mass_below((s - l_b) / C, (l_e - l_b) / C)


def _tail_above(s: NDArray[np.float64], l_b: float, l_e: float, C: float) -> NDArray[np.float64]:
    """∫_{s}^{∞} Δ ds for s at or right of the centre, measured from l_e: the mirror of ``_cdf_below``."""
    return _mass_below((l_e - s) / C, (l_e - l_b) / C)


def delta_antiderivative(s: ArrayLike, l_b: float, l_e: float, C: float) -> NDArray[np.float64]:
    """The cumulative integral ∫_{-∞}^{s} Δ ds of SI eq. (S2), rising from 0 to 1.

    Left of the centre it is a log1p of an exactly computed small quantity; right of it, one minus the
    equally exact right tail (use ``delta_cell_integral(s, inf, ...)`` for that tail itself).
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
    """E_r of SI eq. (S3): the part of ∫Δ lying outside [l_b − βC, l_e + βC], with ratio = (l_e − l_b)/C
    ≥ 0 and β ≥ 0.

    E_r = 1 − ln(cosh(ratio + β)/cosh β)/ratio, whose maximum over ratio (at ratio → 0) is 1 − tanh β.
    Evaluated as E_r = log1p(x)/ratio with x = e^{−2β}(1 − e^{−2 ratio})/(1 + e^{−2(β + ratio)}), the same
    quantity without the cancellation of the log-cosh difference, to full relative accuracy.
    """
    beta, r = np.broadcast_arrays(np.asarray(beta, dtype=np.float64), np.asarray(ratio, dtype=np.float64))
    q = np.exp(-2.0 * beta)
    positive = r > 0.0
    g = np.where(positive, -np.expm1(-2.0 * r) / np.where(positive, r, 1.0), 2.0)  # (1 − e^{−2r})/r
    y = q * g / (1.0 + q * np.exp(-2.0 * r))  # x / r
    x = y * r
    h = np.where(x > 0.0, np.log1p(x) / np.where(x > 0.0, x, 1.0), 1.0)  # log1p(x)/x
    return y * h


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
        x = np.minimum(np.abs(np.asarray(s, dtype=np.float64) - self.centre), 1e150)
        return self.C / (math.pi * (x * x + self.C * self.C))

    def cell_integral(self, s0: ArrayLike, s1: ArrayLike) -> NDArray[np.float64]:
        # |x| is capped at 1e150 (the mass beyond is below 1e-150) so that ±inf limits stay finite.
        a = np.clip((np.asarray(s0, dtype=np.float64) - self.centre) / self.C, -1e150, 1e150)
        b = np.clip((np.asarray(s1, dtype=np.float64) - self.centre) / self.C, -1e150, 1e150)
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
        return 1.0 / (2.0 * self.C) * np.exp(-7.0 / 6.0 * np.log1p(np.minimum(np.abs(x), 1e50) ** 6))

    @staticmethod
    def _half_cdf(x: NDArray[np.float64]) -> NDArray[np.float64]:
        """½ x (1 + x⁶)^(−1/6), odd, tending to ±½."""
        ax = np.abs(x)
        near, far = np.minimum(ax, 1.0), np.clip(ax, 1.0, 1e50)
        inner = np.where(ax <= 1.0, near * (1.0 + near ** 6) ** (-1.0 / 6.0),
                         (1.0 + far ** -6.0) ** (-1.0 / 6.0))
        return 0.5 * np.sign(x) * inner

    @staticmethod
    def _tail(x: NDArray[np.float64]) -> NDArray[np.float64]:
        """∫_{|x|}^{∞} of the unit density in x for |x| ≥ 1: ½ (1 − (1 + x⁻⁶)^(−1/6)), without
        cancellation."""
        t = np.maximum(np.abs(x), 1.0) ** -6.0  # used only for |x| ≥ 1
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
