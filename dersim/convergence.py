"""Richardson extrapolation of a quantity computed at a ladder of step sizes h, h/r, h/r², …

If Q(h) = Q₀ + C hᵖ + o(hᵖ), three values at h, h/r, h/r² give the observed order
p = log(|Q(h) − Q(h/r)| / |Q(h/r) − Q(h/r²)|) / log r, and two values at h, h/r give the extrapolated
Q₀ ≈ Q(h/r) + (Q(h/r) − Q(h)) / (rᵖ − 1), whose error is of higher order than hᵖ. Units: those of Q.
"""

from __future__ import annotations

import math


def observed_order(coarse: float, middle: float, fine: float, ratio: float = 2.0) -> float:
    """p from Q(h), Q(h/ratio), Q(h/ratio²); NaN when the two differences are not both non-zero."""
    d1, d2 = abs(coarse - middle), abs(middle - fine)
    if d1 == 0.0 or d2 == 0.0:
        return math.nan
    return math.log(d1 / d2) / math.log(ratio)


def extrapolate(coarse: float, fine: float, order: float, ratio: float = 2.0) -> float:
    """Q₀ from Q(h) = ``coarse`` and Q(h/ratio) = ``fine`` for a quantity converging at ``order``."""
    if order <= 0.0 or ratio <= 1.0:
        raise ValueError(f"order = {order!r} must be positive and ratio = {ratio!r} above 1")
    return fine + (fine - coarse) / (ratio ** order - 1.0)
