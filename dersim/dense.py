"""Dense output across one accepted step: the cubic Hermite interpolant of (q, v).

On a step from (t0, q0, v0) to (t0 + h, q1, v1), with s = (t − t0)/h ∈ [0, 1],

    q(t) = H00(s) q0 + h H10(s) v0 + H01(s) q1 + h H11(s) v1,
    H00 = 2s³ − 3s² + 1, H10 = s³ − 2s² + s, H01 = −2s³ + 3s², H11 = s³ − s²,

and v(t) = dq/dt. It matches positions and velocities at both ends and is third-order accurate in q
(error O(h⁴)) for any scheme of order ≤ 3. Units: those of q and v (length, radians; per time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class HermiteStep:
    """One step's interpolant; ``q0, v0, q1, v1`` (n_dof,) are not copied, so pass arrays that the
    caller does not modify afterwards."""

    t0: float
    h: float
    q0: NDArray[np.float64]
    v0: NDArray[np.float64]
    q1: NDArray[np.float64]
    v1: NDArray[np.float64]

    @property
    def t1(self) -> float:
        return self.t0 + self.h

    def _s(self, t: float) -> float:
        return min(1.0, max(0.0, (t - self.t0) / self.h))

    def q(self, t: float) -> NDArray[np.float64]:
        """Interpolated configuration at t ∈ [t0, t1] (clipped to the step)."""
        s, h = self._s(t), self.h
        s2, s3 = s * s, s * s * s
        return ((2 * s3 - 3 * s2 + 1) * self.q0 + (h * (s3 - 2 * s2 + s)) * self.v0
                + (3 * s2 - 2 * s3) * self.q1 + (h * (s3 - s2)) * self.v1)

    def v(self, t: float) -> NDArray[np.float64]:
        """Interpolated velocity dq/dt at t ∈ [t0, t1] (clipped to the step)."""
        s, h = self._s(t), self.h
        s2 = s * s
        return ((6 * s2 - 6 * s) / h * (self.q0 - self.q1) + (3 * s2 - 4 * s + 1) * self.v0
                + (3 * s2 - 2 * s) * self.v1)
