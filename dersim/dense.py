"""Dense output across one accepted step: Hermite interpolation of q, v and the scheme's accelerations.

On a step from (t0, q0, v0) to (t1 = t0 + h, q1, v1), with s = (t − t0)/h ∈ [0, 1] and the cubic
Hermite basis H00 = 2s³ − 3s² + 1, H10 = s³ − 2s² + s, H01 = −2s³ + 3s², H11 = s³ − s²:

* **With accelerations** (what ``Simulation`` builds for every integrator): a0, a1 are the scheme's
  accelerations and ta0, ta1 the times at which they are second-order approximations of q̈ —
  generalized-α's algorithmic a_n, a_{n+1} at t_n + α_m h (Chung & Hulbert 1993: the velocity update
  v_{n+1} − v_n = h((1 − γ) a_n + γ a_{n+1}) is second order exactly when a_n ≈ q̈(t_n + (½ − γ) h),
  ½ − γ = α_m ≤ 0 with the force at the step's end), for the other schemes the mean accelerations
  (v_{n+1} − v_n)/h at the steps' midpoints. The line through (ta0, a0), (ta1, a1) gives q̈ at t0 and
  t1, ã0 and ã1, and

      q(t) = H00 q0 + h H10 v0 + H01 q1 + h H11 v1 + s²(1 − s)²(A + B s)   (quintic: q̈ = ã0, ã1 at the ends),
      v(t) = H00 v0 + h H10 ã0 + H01 v1 + h H11 ã1                            (cubic Hermite of v, q̈).

  With a second-order scheme's data (q, v and the shifted a all O(h²) off, smoothly in t) q(t), v(t)
  and dv/dt are all second order, so K(t) = ½ vᵀMv and its slope vᵀM dv/dt converge at the scheme's
  order, and so do a kinetic-energy maximum's time and height; under implicit Euler they are first
  order, like its trajectory. For exact data q(t) is fourth order (error O(h⁴)), v(t) third.
* **Without** (q, v only): the cubic q(t) = H00 q0 + h H10 v0 + H01 q1 + h H11 v1 and v = dq/dt.
  Its dv/dt is only O(h) accurate with a second-order scheme's data (the O(h²) inconsistency between
  the scheme's q and v is divided by h²): located with it, the kinetic peak of the oscillator
  q̈ = −4q under generalized-α (ρ∞ = 0.8) stays on a step node, 4×10⁻⁴ from the true peak at h = 0.005
  and at 0.0025, while the interpolant above puts it 8.8×10⁻⁶ and 2.2×10⁻⁶ away (order 2).

Why not the nodes' own accelerations: generalized-α's a_n is only first order at t_n (the same
oscillator: a_n − q̈(t_n) = 9.7×10⁻³ at h = 0.01, halving with h; a_n − q̈(t_n + α_m h) = 8.9×10⁻⁴,
quartering). Why not the quintic with q̈ = a0 at ta0 and a1 at ta1 themselves: that Hermite–Birkhoff
problem is singular for some shifts (α_m = −0.171 and −0.756, i.e. ρ∞ ≈ 0.71 and 0.14).
Units: those of q (length, radians), of v (per time) and of a (per time²).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class HermiteStep:
    """One step's interpolant; ``q0, v0, q1, v1`` (n_dof,) (and ``a0, a1``) are not copied, so pass
    arrays that the caller does not modify afterwards. With ``a0`` and ``a1``, the scheme's
    accelerations at the times ``ta0`` and ``ta1`` (≠ ``ta0``), the interpolant is the quintic of the
    module docstring; without, the cubic."""

    t0: float
    h: float
    q0: NDArray[np.float64]
    v0: NDArray[np.float64]
    q1: NDArray[np.float64]
    v1: NDArray[np.float64]
    a0: NDArray[np.float64] | None = None
    a1: NDArray[np.float64] | None = None
    ta0: float = 0.0
    ta1: float = 0.0

    @property
    def t1(self) -> float:
        return self.t0 + self.h

    @property
    def quintic(self) -> bool:
        return self.a0 is not None and self.a1 is not None

    def _s(self, t: float) -> float:
        return min(1.0, max(0.0, (t - self.t0) / self.h))

    def _cubic_second(self, s: float) -> NDArray[np.float64]:
        """d²/ds² of the cubic part at s."""
        h = self.h
        return ((12.0 * s - 6.0) * (self.q0 - self.q1) + (h * (6.0 * s - 4.0)) * self.v0
                + (h * (6.0 * s - 2.0)) * self.v1)

    @cached_property
    def _node_accelerations(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """q̈ at t0 and t1 from the line through (ta0, a0) and (ta1, a1) (module docstring)."""
        span = self.ta1 - self.ta0
        x0, x1 = (self.t0 - self.ta0) / span, (self.t1 - self.ta0) / span
        return (1.0 - x0) * self.a0 + x0 * self.a1, (1.0 - x1) * self.a0 + x1 * self.a1

    @cached_property
    def _correction(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(A, B) of the quintic's correction s²(1 − s)²(A + B s)."""
        h2 = self.h * self.h
        a_start, a_end = self._node_accelerations
        r0 = h2 * a_start - self._cubic_second(0.0)
        r1 = h2 * a_end - self._cubic_second(1.0)
        return 0.5 * r0, 0.5 * (r1 - r0)

    def q(self, t: float) -> NDArray[np.float64]:
        """Interpolated configuration at t ∈ [t0, t1] (clipped to the step)."""
        s, h = self._s(t), self.h
        s2, s3 = s * s, s * s * s
        out = ((2 * s3 - 3 * s2 + 1) * self.q0 + (h * (s3 - 2 * s2 + s)) * self.v0
               + (3 * s2 - 2 * s3) * self.q1 + (h * (s3 - s2)) * self.v1)
        if self.quintic:
            a, b = self._correction
            bump = s2 * (1.0 - s) ** 2
            out = out + bump * a + (bump * s) * b
        return out

    def v(self, t: float) -> NDArray[np.float64]:
        """Interpolated velocity at t ∈ [t0, t1] (clipped to the step): dq/dt of the cubic, or, with
        accelerations, the cubic Hermite interpolant of (v, q̈) at both ends."""
        s, h = self._s(t), self.h
        s2 = s * s
        if self.quintic:
            a_start, a_end = self._node_accelerations
            s3 = s2 * s
            return ((2 * s3 - 3 * s2 + 1) * self.v0 + (h * (s3 - 2 * s2 + s)) * a_start
                    + (3 * s2 - 2 * s3) * self.v1 + (h * (s3 - s2)) * a_end)
        return ((6 * s2 - 6 * s) / h * (self.q0 - self.q1) + (3 * s2 - 4 * s + 1) * self.v0
                + (3 * s2 - 2 * s) * self.v1)
