"""The closed anisotropic Kirchhoff rod of SI section 4: equations (S4), clamp conditions (S7), start (S8).

Unknowns along s ∈ [0, l] (physical arclength, so the factor l of S4's s̄ = s/l is absorbed):

    y = (N1, N2, N3, M1, M2, M3, q1, q2, q3, q4, x, y, z),      extra unknown z = (μ,)

with M1 = a(κ1 − κ10), M2 = b(κ2 − κ20 − κ20a Σ_j Δ_j), M3 = τ (GJ = 1). S4's left-hand sides
a(κ1′ − κ10′) and b(κ2′ − κ20′) are exactly M1′ and M2′, so with the moments as unknowns the crease enters
only through κ2 = M2/b + κ20(s) and κ20′ never has to be formed numerically (it is available exactly from
``statics.rest`` for diagnostics). The equations are

    N1′ = τN2 − κ2N3,  N2′ = κ1N3 − τN1,  N3′ = κ2N1 − κ1N2,
    M1′ = τM2 − κ2M3 + N2,  M2′ = κ1M3 − τM1 − N1,  M3′ = κ2M1 − κ1M2,
    q′ = ½ q ⊗ (0, τ, −κ2, κ1) + μ q  (S4's four quaternion equations, Healey–Mehta μ),
    x′ = 2(q1² + q2² − ½),  y′ = 2(q2q3 + q1q4),  z′ = 2(q2q4 − q1q3),

and the clamp (S7): r(0) = r(l) = 0, q(0) = (1, 0, 0, 0), q(l) = (−1, 0, 0, 0) — 14 conditions for 13
equations and μ. The material frame is d1 = R(q) e_z, d2 = −R(q) e_y, d3 = R(q) e_x (d1 = z, d2 = −y,
d3 = x at the clamp). Parameters p = (O_c, γ, κ20a): the overcurvature, the first crease's angle γ
(radians), and the actuation amplitude on every actuated segment. Crease i turns by
sign_i (π − γ) w_i with w_i = (π − γ_i)/(π − γ_0) from the scene's own angles, so at the scene's γ every
crease has its own angle, at γ = π all are flat, and equal creases (w_i = 1) all turn by π − γ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from scenarios.spec import Scene
from statics.rest import RestCurvature, rest_curvature

PARAMS = ("overcurvature", "crease_angle", "kappa20a")
I_N, I_M, I_Q, I_R = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13)


@dataclass
class RodAux:
    """Unit profiles on the collocation points: crease (n_c, P) and actuation (P,)."""

    crease: NDArray
    actuation: NDArray


def crease_weights(scene: Scene) -> NDArray:
    """w_i = (π − γ_i)/(π − γ_0): each crease's turning relative to the first's (all 1 when the creases
    are equal; ValueError when the first crease is flat and another is not)."""
    turns = np.array([math.pi - c.angle for c in scene.rest.creases])
    if not turns.size or not np.any(turns):
        return np.ones(turns.size)
    if turns[0] == 0.0:
        raise ValueError("rest.crease[0].angle_deg = 180 while another crease is creased: the statics "
                         "continue every crease's turning relative to the first's; put a creased one first")
    return turns / turns[0]


def check_bending(scene: Scene) -> None:
    """Raise ValueError unless the scene's bending is the closed-annulus statics' own: B ≡ 1 and
    f(κ) = κ (a ``[bending]`` profile or the tanh law is for the dynamics and the open-rod elastica)."""
    bending = scene.bending
    if not bending.uniform or bending.law != "linear":
        raise ValueError(f"bending = {{law = {bending.law!r}, base = {bending.base:g}, segments = "
                         f"{len(bending.segments)}, table = {len(bending.table_s)} knots}}: the closed-annulus "
                         "statics have B ≡ 1 and f(κ) = κ; a stiffness profile or the tanh law is for the "
                         "dynamics and the open-rod elastica (SI §6)")


class ClosedRod:
    """The BVP (S4, S7) of a closed annulus clamped at s = 0 (the middle of a facet)."""

    n = 13
    n_z = 1
    param_names = PARAMS

    def __init__(self, scene: Scene):
        if not scene.rod.closed:
            raise ValueError("rod.closed = false: the Kirchhoff statics treats closed annuli (S7)")
        check_bending(scene)
        self.scene = scene
        self.rest: RestCurvature = rest_curvature(scene)
        self.l = scene.rod.length
        self.a = scene.section.a
        self.b = scene.section.b
        self.signs = np.array(self.rest.signs, dtype=float)
        self.crease_weights = crease_weights(scene)

    def scene_params(self) -> NDArray:
        """p of the scene itself: (O_c, γ, κ20a); γ is the first crease's angle (π when uncreased)."""
        creases = self.scene.rest.creases
        gamma = creases[0].angle if creases else math.pi
        return np.array([self.scene.rest.overcurvature, gamma, self.rest.kappa20a])

    def at(self, p: NDArray) -> "ClosedRod":
        """The rod whose stiffnesses and rest curvature hold at p (this one; a ``KeyedRod`` rebuilds)."""
        return self

    def prepare(self, s: NDArray) -> RodAux:
        return RodAux(self.rest.crease_unit(s), self.rest.actuation_unit(s))

    def kappa0(self, p: NDArray, aux: RodAux) -> tuple[float, NDArray]:
        """κ10 and the total κ2 rest curvature (creases + actuation) on the prepared points."""
        k10 = 2.0 * math.pi * p[0] / self.l
        k20 = (math.pi - p[1]) * (self.crease_weights @ aux.crease) if len(self.signs) else 0.0
        return k10, k20 + p[2] * aux.actuation

    def strains(self, Y: NDArray, p: NDArray, aux: RodAux) -> tuple[NDArray, NDArray, NDArray]:
        k10, k20 = self.kappa0(p, aux)
        return Y[:, 3] / self.a + k10, Y[:, 4] / self.b + k20, Y[:, 5]

    def rhs(self, s, Y, z, p, aux) -> NDArray:
        N1, N2, N3, M1, M2, M3 = (Y[:, i] for i in range(6))
        q1, q2, q3, q4 = (Y[:, i] for i in range(6, 10))
        k1, k2, t = self.strains(Y, p, aux)
        mu = z[0]
        f = np.empty_like(Y)
        f[:, 0] = t * N2 - k2 * N3
        f[:, 1] = k1 * N3 - t * N1
        f[:, 2] = k2 * N1 - k1 * N2
        f[:, 3] = t * M2 - k2 * M3 + N2
        f[:, 4] = k1 * M3 - t * M1 - N1
        f[:, 5] = k2 * M1 - k1 * M2
        f[:, 6] = 0.5 * (-q2 * t + q3 * k2 - q4 * k1) + mu * q1
        f[:, 7] = 0.5 * (q1 * t + q4 * k2 + q3 * k1) + mu * q2
        f[:, 8] = 0.5 * (q4 * t - q1 * k2 - q2 * k1) + mu * q3
        f[:, 9] = 0.5 * (-q3 * t - q2 * k2 + q1 * k1) + mu * q4
        f[:, 10] = 2.0 * (q1 * q1 + q2 * q2 - 0.5)
        f[:, 11] = 2.0 * (q2 * q3 + q1 * q4)
        f[:, 12] = 2.0 * (q2 * q4 - q1 * q3)
        return f

    def rhs_jac(self, s, Y, z, p, aux):
        P = Y.shape[0]
        N1, N2, N3, M1, M2, M3 = (Y[:, i] for i in range(6))
        q1, q2, q3, q4 = (Y[:, i] for i in range(6, 10))
        k1, k2, t = self.strains(Y, p, aux)
        ia, ib = 1.0 / self.a, 1.0 / self.b
        mu = z[0]
        J = np.zeros((P, 13, 13))
        # dk1/dM1 = 1/a, dk2/dM2 = 1/b, dt/dM3 = 1
        # N1' = t N2 − k2 N3
        J[:, 0, 1] = t; J[:, 0, 2] = -k2; J[:, 0, 4] = -N3 * ib; J[:, 0, 5] = N2
        # N2' = k1 N3 − t N1
        J[:, 1, 0] = -t; J[:, 1, 2] = k1; J[:, 1, 3] = N3 * ia; J[:, 1, 5] = -N1
        # N3' = k2 N1 − k1 N2
        J[:, 2, 0] = k2; J[:, 2, 1] = -k1; J[:, 2, 3] = -N2 * ia; J[:, 2, 4] = N1 * ib
        # M1' = t M2 − k2 M3 + N2
        J[:, 3, 1] = 1.0; J[:, 3, 4] = t - M3 * ib; J[:, 3, 5] = M2 - k2
        # M2' = k1 M3 − t M1 − N1
        J[:, 4, 0] = -1.0; J[:, 4, 3] = M3 * ia - t; J[:, 4, 5] = k1 - M1
        # M3' = k2 M1 − k1 M2
        J[:, 5, 3] = k2 - M2 * ia; J[:, 5, 4] = M1 * ib - k1
        # quaternion rows: q' = ½ Ω(k1, k2, t) q + μ q
        Om = np.zeros((P, 4, 4))
        Om[:, 0, 1] = -t; Om[:, 0, 2] = k2; Om[:, 0, 3] = -k1
        Om[:, 1, 0] = t; Om[:, 1, 2] = k1; Om[:, 1, 3] = k2
        Om[:, 2, 0] = -k2; Om[:, 2, 1] = -k1; Om[:, 2, 3] = t
        Om[:, 3, 0] = k1; Om[:, 3, 1] = -k2; Om[:, 3, 2] = -t
        J[:, 6:10, 6:10] = 0.5 * Om + mu * np.eye(4)[None]
        # d/dM1 (via k1), d/dM2 (via k2), d/dM3 (via t)
        J[:, 6, 3] = -0.5 * q4 * ia; J[:, 7, 3] = 0.5 * q3 * ia; J[:, 8, 3] = -0.5 * q2 * ia
        J[:, 9, 3] = 0.5 * q1 * ia
        J[:, 6, 4] = 0.5 * q3 * ib; J[:, 7, 4] = 0.5 * q4 * ib; J[:, 8, 4] = -0.5 * q1 * ib
        J[:, 9, 4] = -0.5 * q2 * ib
        J[:, 6, 5] = -0.5 * q2; J[:, 7, 5] = 0.5 * q1; J[:, 8, 5] = 0.5 * q4; J[:, 9, 5] = -0.5 * q3
        # positions
        J[:, 10, 6] = 4.0 * q1; J[:, 10, 7] = 4.0 * q2
        J[:, 11, 6] = 2.0 * q4; J[:, 11, 7] = 2.0 * q3; J[:, 11, 8] = 2.0 * q2; J[:, 11, 9] = 2.0 * q1
        J[:, 12, 6] = -2.0 * q3; J[:, 12, 7] = 2.0 * q4; J[:, 12, 8] = -2.0 * q1; J[:, 12, 9] = 2.0 * q2
        Jz = np.zeros((P, 13, 1))
        Jz[:, 6:10, 0] = Y[:, 6:10]
        return J, Jz

    def bc(self, ya, yb, z, p) -> NDArray:
        qa = ya[I_Q] - np.array([1.0, 0.0, 0.0, 0.0])
        qb = yb[I_Q] - np.array([-1.0, 0.0, 0.0, 0.0])
        return np.concatenate([ya[I_R], qa, yb[I_R], qb])

    def bc_jac(self, ya, yb, z, p):
        Ba = np.zeros((14, 13))
        Bb = np.zeros((14, 13))
        Ba[0:3, 10:13] = np.eye(3)
        Ba[3:7, 6:10] = np.eye(4)
        Bb[7:10, 10:13] = np.eye(3)
        Bb[10:14, 6:10] = np.eye(4)
        return Ba, Bb, np.zeros((14, 1))

    # ---- solutions and diagnostics -----------------------------------------------------------
    def circle(self, s: NDArray, p: NDArray) -> NDArray:
        """The planar circle (S8) at overcurvature p[0]: exact for γ = π and κ20a = 0 (M1 = a(2π/l − κ10))."""
        l = self.l
        sb = s / l
        Y = np.zeros((s.size, 13))
        Y[:, 3] = self.a * (2.0 * math.pi / l) * (1.0 - p[0])
        Y[:, 6] = np.cos(math.pi * sb)
        Y[:, 9] = np.sin(math.pi * sb)
        Y[:, 10] = l / (2.0 * math.pi) * np.sin(2.0 * math.pi * sb)
        Y[:, 11] = l / (2.0 * math.pi) * (1.0 - np.cos(2.0 * math.pi * sb))
        return Y

    def cone_branch_point(self) -> float:
        """O_c at which the cones leave the planar circle: κ1 = aκ10/(a − b) = 2π/l, so O_c* = 1 − b/a."""
        return 1.0 - self.b / self.a

    def energy_density(self, Y: NDArray) -> NDArray:
        """½[a(κ1 − κ10)² + b(κ2 − κ20 − actuation)² + τ²] = ½[M1²/a + M2²/b + M3²]."""
        return 0.5 * (Y[:, 3] ** 2 / self.a + Y[:, 4] ** 2 / self.b + Y[:, 5] ** 2)


def frames(Y: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """(positions, d1, d2, d3), each (P, 3), from the quaternion (normalized) and position columns."""
    q = Y[:, I_Q] / np.linalg.norm(Y[:, I_Q], axis=1, keepdims=True)
    q1, q2, q3, q4 = q.T
    ex = np.stack([1 - 2 * (q3 ** 2 + q4 ** 2), 2 * (q2 * q3 + q1 * q4), 2 * (q2 * q4 - q1 * q3)], axis=1)
    ey = np.stack([2 * (q2 * q3 - q1 * q4), 1 - 2 * (q2 ** 2 + q4 ** 2), 2 * (q3 * q4 + q1 * q2)], axis=1)
    ez = np.stack([2 * (q2 * q4 + q1 * q3), 2 * (q3 * q4 - q1 * q2), 1 - 2 * (q2 ** 2 + q3 ** 2)], axis=1)
    return Y[:, I_R].copy(), ez, -ey, ex


def body_state(rod: ClosedRod, Y: NDArray, p: NDArray, aux: RodAux):
    """The conjugate-point test's body-basis (d3, d1, d2) moments, forces, strains and stiffnesses."""
    rod = rod.at(p)
    k1, k2, t = rod.strains(Y, p, aux)
    m = np.stack([Y[:, 5], Y[:, 3], Y[:, 4]], axis=1)
    n = np.stack([Y[:, 2], Y[:, 0], Y[:, 1]], axis=1)
    u = np.stack([t, k1, k2], axis=1)
    return m, n, u, np.array([1.0, rod.a, rod.b])
