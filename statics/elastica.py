"""The planar elastica of SI section 6 (eqs. S12–S14): a clamped–clamped ribbon of unit length with a
stiffness B(s) that drops to w_c/w at three creases and a nonlinear moment law M = B(s) f(κ).

    N2′ = N3 κ,  N3′ = −N2 κ,  κ′ = (N2 − B′ f)/(B f_κ),  θ′ = κ,  x′ = cos θ,  y′ = sin θ      (S13)

with y = (N2, N3, κ, θ, x, y). B(s) (S12) is built from Δ with C = l_c/100 and B′ is the exact Δ′:

    B = w_c/w + (1 − w_c/w)[(l_e1 − l_b1) Δ^{(l_b1,l_e1)} + (l_e2 − l_b2) Δ^{(l_b2,l_e2)}],
    l_b1 = l_c, l_e1 = l_c + (1 − 3l_c)/2, l_b2 = 2l_c + (1 − 3l_c)/2, l_e2 = 1 − l_c.

Boundary conditions (S14): x(0) = y(0) = θ(0) = 0, y(1) = θ(1) = 0 and either x(1) = 1 − δ
(displacement control, parameter "delta") or the end load N3(0) = −P (load control, parameter "P", the
only way to follow the straight branch of an inextensible rod, on which δ ≡ 0). The compressive load of
a displacement-controlled state is P = −(N3 cos θ + N2 sin θ) at s = 0 (d2 = (sin θ, −cos θ), d3 = (cos θ,
sin θ), so the internal force n = N2 d2 + N3 d3 is constant).

f(κ) is linear (``law="linear"``) or the elastic–plastic-like κ_y tanh(κ/κ_y) + α κ (``law="tanh"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from scenarios.delta import delta
from scenarios.spec import Scene
from statics.collocation import Collocation, Mesh, graded_mesh
from statics.continuation import Continuer, Settings
from statics.rest import delta_prime

PARAMS = ("P", "delta", "wc_ratio")


@dataclass(frozen=True)
class ElasticaSpec:
    """w_c/w (``wc_ratio``), crease length l_c, Δ width C = l_c/100 unless given, moment law."""

    wc_ratio: float = 1.0
    l_c: float = 0.01
    C: float = 0.0
    law: str = "linear"
    kappa_y: float = 5.0
    alpha: float = 0.05

    @property
    def width(self) -> float:
        return self.C if self.C > 0 else self.l_c / 100.0

    def plateaus(self) -> tuple[tuple[float, float], tuple[float, float]]:
        lc = self.l_c
        return ((lc, lc + 0.5 * (1 - 3 * lc)), (2 * lc + 0.5 * (1 - 3 * lc), 1 - lc))

    def features(self) -> list[float]:
        (b1, e1), (b2, e2) = self.plateaus()
        return [b1, e1, b2, e2]


def elastica_spec(scene: Scene) -> ElasticaSpec:
    """The elastica of an open-rod scene: w_c/w, l_c, C and the moment law from its ``[bending]``.

    B ≡ 1 (no profile) gives w_c/w = 1. A profile must be eq. S12's: ``bending.base`` = w_c/w and two
    ``[[bending.segment]]`` plateaus of value 1 and one width C, laid out as S12 lays them on a unit
    elastica that starts at an offset o of the rod's arclength (a discrete clamp holds its end edge, so
    a library ribbon is 1 + h long with o = h/2; ``scenarios/library/ribbon_reduced_width.toml``). The
    tanh law must act on κ2, the bending the ribbon buckles in. Raises ValueError naming the key, its
    value and what the statics accept.
    """
    b = scene.bending
    if b.law == "tanh" and "kappa2" not in b.components:
        raise ValueError(f"bending.components = {list(b.components)!r}: the elastica bends in κ2; the "
                         "tanh law must include 'kappa2'")
    law = {"law": b.law, "kappa_y": b.kappa_y, "alpha": b.alpha} if b.law == "tanh" else {}
    if b.uniform:
        return ElasticaSpec(**law)
    if b.table_s:
        raise ValueError("bending.s: the open-rod statics (SI §6) take B(s) as eq. S12's two full-width "
                         "plateaus ([[bending.segment]]), not as a table")
    segs = sorted(b.segments, key=lambda g: g.begin)
    if len(segs) != 2 or any(g.value != 1.0 or g.C != segs[0].C for g in segs):
        raise ValueError(f"bending.segment = {[(g.begin, g.end, g.value, g.C) for g in segs]!r}: the statics "
                         "take eq. S12's two plateaus of value 1 and one width C")
    offset = 0.5 * (segs[0].begin + segs[1].end - 1.0)
    spec = ElasticaSpec(wc_ratio=b.base, l_c=segs[0].begin - offset, C=segs[0].C, **law)
    laid = [x + offset for x in spec.features()]
    given = [segs[0].begin, segs[0].end, segs[1].begin, segs[1].end]
    if spec.l_c <= 0.0 or not np.allclose(laid, given, rtol=0.0, atol=1e-9):
        raise ValueError(f"bending.segment = {given!r}: not eq. S12's layout of a unit elastica (plateaus "
                         f"[l_c, l_c + (1 − 3l_c)/2], [2l_c + (1 − 3l_c)/2, 1 − l_c] shifted by one offset)")
    return spec


class Elastica:
    """The BVP (S13, S14) in load ("load") or displacement ("displacement") control."""

    n_z = 0
    n = 6
    param_names = PARAMS

    def __init__(self, spec: ElasticaSpec = ElasticaSpec(), control: str = "load"):
        if control not in ("load", "displacement"):
            raise ValueError(f"control = {control!r} must be 'load' or 'displacement'")
        self.spec = spec
        self.control = control

    def prepare(self, s: NDArray) -> tuple[NDArray, NDArray]:
        """Unit plateau terms (l_e − l_b)Δ and their derivatives; B = r + (1 − r) Σ."""
        C = self.spec.width
        prof = sum((e - b) * delta(s, b, e, C) for b, e in self.spec.plateaus())
        dprof = sum((e - b) * delta_prime(s, b, e, C) for b, e in self.spec.plateaus())
        return prof, dprof

    def stiffness(self, p: NDArray, aux) -> tuple[NDArray, NDArray]:
        r = p[2]
        return r + (1 - r) * aux[0], (1 - r) * aux[1]

    def law(self, k: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """f, f_κ, f_κκ."""
        if self.spec.law == "linear":
            return k, np.ones_like(k), np.zeros_like(k)
        ky, al = self.spec.kappa_y, self.spec.alpha
        th = np.tanh(k / ky)
        sech2 = 1.0 - th * th
        return ky * th + al * k, sech2 + al, -2.0 * th * sech2 / ky

    def rhs(self, s, Y, z, p, aux) -> NDArray:
        N2, N3, k, th = Y[:, 0], Y[:, 1], Y[:, 2], Y[:, 3]
        B, dB = self.stiffness(p, aux)
        f, fk, _ = self.law(k)
        out = np.empty_like(Y)
        out[:, 0] = N3 * k
        out[:, 1] = -N2 * k
        out[:, 2] = (N2 - dB * f) / (B * fk)
        out[:, 3] = k
        out[:, 4] = np.cos(th)
        out[:, 5] = np.sin(th)
        return out

    def rhs_jac(self, s, Y, z, p, aux):
        N2, N3, k, th = Y[:, 0], Y[:, 1], Y[:, 2], Y[:, 3]
        B, dB = self.stiffness(p, aux)
        f, fk, fkk = self.law(k)
        J = np.zeros((Y.shape[0], 6, 6))
        J[:, 0, 1] = k
        J[:, 0, 2] = N3
        J[:, 1, 0] = -k
        J[:, 1, 2] = -N2
        J[:, 2, 0] = 1.0 / (B * fk)
        J[:, 2, 2] = -dB / B - (N2 - dB * f) * fkk / (B * fk * fk)
        J[:, 3, 2] = 1.0
        J[:, 4, 3] = -np.sin(th)
        J[:, 5, 3] = np.cos(th)
        return J, np.zeros((Y.shape[0], 6, 0))

    def bc(self, ya, yb, z, p) -> NDArray:
        end = ya[1] + p[0] if self.control == "load" else yb[4] - (1.0 - p[1])
        return np.array([ya[4], ya[5], ya[3], end, yb[5], yb[3]])

    def bc_jac(self, ya, yb, z, p):
        Ba = np.zeros((6, 6))
        Bb = np.zeros((6, 6))
        Ba[0, 4] = Ba[1, 5] = Ba[2, 3] = 1.0
        if self.control == "load":
            Ba[3, 1] = 1.0
        else:
            Bb[3, 4] = 1.0
        Bb[4, 5] = Bb[5, 3] = 1.0
        return Ba, Bb, np.zeros((6, 0))

    def straight(self, s: NDArray, P: float) -> NDArray:
        Y = np.zeros((s.size, 6))
        Y[:, 1] = -P
        Y[:, 4] = s
        return Y

    @staticmethod
    def load(y0: NDArray) -> float:
        """Compressive end load P = −(N3 cos θ + N2 sin θ) from the state at s = 0."""
        return float(-(y0[1] * math.cos(y0[3]) + y0[0] * math.sin(y0[3])))


def elastica_mesh(spec: ElasticaSpec, h_max: float = 1.0 / 32.0, m: int = 4) -> Mesh:
    if spec.wc_ratio == 1.0:
        return Mesh(np.linspace(0.0, 1.0, int(round(1.0 / h_max)) + 1), m)
    C = spec.width
    return graded_mesh(1.0, spec.features(), h_max, 0.5 * C, 1.2, core=4.0 * C, m=m, periodic=False)


def euler_load(spec: ElasticaSpec = ElasticaSpec(), h_max: float = 1.0 / 32.0, P_max: float = 60.0,
               progress=None) -> tuple[float, object]:
    """The first branch point on the straight branch in load control, P_b (4π² for w_c/w = 1), and the
    Continuer at it (for switching onto the buckled branch)."""
    prob = Elastica(spec, "load")
    col = Collocation(prob, elastica_mesh(spec, h_max))
    p = np.array([1.0, 0.0, spec.wc_ratio])
    cont = Continuer(col, p, 0, np.ones(6), Settings(ds=2.0, ds_max=4.0, dlam_max=4.0), progress=progress)
    X = col.from_function(lambda s: prob.straight(s, 1.0), np.zeros(0))
    start = cont.start_point(X, 1.0, 1.0)
    br = cont.run(start, "straight", "P", to=P_max)
    bps = [sp for sp in br.specials if sp.kind == "branch"]
    if not bps:
        raise RuntimeError("no branch point on the straight branch below P_max")
    return bps[0].point.lam, (cont, bps[0].point, col, prob)
