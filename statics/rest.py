"""Rest curvature of a Scene for the continuum problem, from the same Δ code as the dynamics.

κ10 = 2π O_c / l (uniform, on κ1); κ20(s) = Σ_i sign_i (π − γ_i) Δ_{C_i}^{(l_bi,l_ei)}(s) (on κ2) and the
actuation term κ20a Σ_j Δ_{C_j}^{(b_j,e_j)}(s). On a closed rod every profile is wrapped onto the ring
(images at ±l). Δ′ is analytic: writing Δ = sinh(w)/(2wC cosh u_b cosh u_e) (scenarios.delta) gives

    Δ′(s) = −Δ(s) (tanh u_b + tanh u_e) / C,      u_b = (s − l_b)/C, u_e = (s − l_e)/C,

which has no cancellation for any plateau width (the naive sech² difference loses every digit when
l_e − l_b = 2×10⁻⁴ C).

The continuation problem keeps the *unit* profiles on its collocation points and multiplies them by the
current parameters, so continuing in a crease angle or in κ20a never re-evaluates Δ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scenarios.delta import delta
from scenarios.spec import Scene


def delta_prime(s: ArrayLike, l_b: float, l_e: float, C: float) -> NDArray[np.float64]:
    """dΔ/ds of eq. (1), exact and cancellation-free (see the module docstring)."""
    s = np.asarray(s, dtype=np.float64)
    d = delta(s, l_b, l_e, C)
    return -d * (np.tanh((s - l_b) / C) + np.tanh((s - l_e) / C)) / C


def _wrapped(fun, s: NDArray[np.float64], l_b: float, l_e: float, C: float, period: float | None
             ) -> NDArray[np.float64]:
    if period is None:
        return fun(s, l_b, l_e, C)
    return sum(fun(s - k * period, l_b, l_e, C) for k in (-1, 0, 1))


@dataclass(frozen=True)
class RestCurvature:
    """Rest-curvature data of one Scene.

    ``crease_profiles`` and ``actuation_profiles`` hold (l_b, l_e, C) per crease / actuated segment;
    ``turnings`` the scene's signed turning angles sign_i (π − γ_i) (radians); ``signs`` the crease signs;
    ``kappa10`` = 2π O_c / l; ``length`` l; ``closed`` whether profiles wrap onto the ring.
    """

    length: float
    closed: bool
    kappa10: float
    crease_profiles: tuple[tuple[float, float, float], ...]
    signs: tuple[int, ...]
    turnings: tuple[float, ...]
    actuation_profiles: tuple[tuple[float, float, float], ...]
    kappa20a: float

    @property
    def period(self) -> float | None:
        return self.length if self.closed else None

    def crease_unit(self, s: ArrayLike, derivative: bool = False) -> NDArray[np.float64]:
        """(n_creases, len(s)): sign_i Δ_i(s) (or its derivative), the per-unit-turning crease profile."""
        s = np.asarray(s, dtype=np.float64)
        fun = delta_prime if derivative else delta
        rows = [sg * _wrapped(fun, s, lb, le, C, self.period)
                for (lb, le, C), sg in zip(self.crease_profiles, self.signs)]
        return np.array(rows).reshape(len(rows), s.size)

    def actuation_unit(self, s: ArrayLike, derivative: bool = False) -> NDArray[np.float64]:
        """(len(s),): Σ_j Δ_j(s) (or its derivative), the actuation profile per unit κ20a."""
        s = np.asarray(s, dtype=np.float64)
        fun = delta_prime if derivative else delta
        out = np.zeros(s.size)
        for lb, le, C in self.actuation_profiles:
            out += _wrapped(fun, s, lb, le, C, self.period)
        return out

    def kappa20(self, s: ArrayLike, derivative: bool = False) -> NDArray[np.float64]:
        """κ20(s) + κ20a Σ_j Δ_j(s) at the scene's parameters (or its exact s-derivative)."""
        unit = self.crease_unit(s, derivative)
        k = np.asarray(self.turnings) @ unit if len(self.turnings) else np.zeros(np.size(s))
        return k + self.kappa20a * self.actuation_unit(s, derivative)


def rest_curvature(scene: Scene, time: float = 0.0) -> RestCurvature:
    """The rest curvature of ``scene``; the actuation amplitude is its κ20a schedule at ``time``."""
    creases = scene.rest.creases
    if scene.rest.profile != "delta":
        raise ValueError(f"rest.profile = {scene.rest.profile!r}: the statics supports the Δ profile only")
    profiles = tuple((c.centre - 0.5 * c.plateau, c.centre + 0.5 * c.plateau, c.C) for c in creases)
    act = tuple((a.begin, a.end, a.C) for a in scene.actuation)
    k20a = schedule_value(scene.actuation[0].kappa20a, time) if scene.actuation else 0.0
    return RestCurvature(
        length=scene.rod.length, closed=scene.rod.closed, kappa10=scene.kappa10,
        crease_profiles=profiles, signs=tuple(int(c.sign) for c in creases),
        turnings=tuple(c.turning for c in creases), actuation_profiles=act, kappa20a=float(k20a))


def schedule_value(schedule, t: float) -> float:
    """Piecewise-linear value of a ScheduleSpec at time t (constant beyond the ends); smoothstep if smooth."""
    times = np.asarray(schedule.times, dtype=float)
    values = np.asarray(schedule.values, dtype=float)
    if schedule.period and schedule.period > 0:
        t = math.fmod(t, schedule.period)
    if len(times) == 1 or t <= times[0]:
        return float(values[0])
    if t >= times[-1]:
        return float(values[-1])
    i = int(np.searchsorted(times, t, side="right") - 1)
    x = (t - times[i]) / (times[i + 1] - times[i])
    if schedule.smooth:
        x = x * x * (3.0 - 2.0 * x)
    return float(values[i] + x * (values[i + 1] - values[i]))
