"""Symmetry classes of the critical modes at a double branch point of an n-fold symmetric annulus.

An annulus with n equal creases, equally spaced and of one sign, without actuation, is symmetric under
the dihedral group D_n. The clamp of ``statics.rod`` sits at s = 0, the middle of a facet (the creases at
(j + ½) l/n), and in the body-frame forces and moments F = (N1, N2, N3, M1, M2, M3) the group acts by

    T F(s) = F(s + l/n)                (one facet on: a rotation by 2π/n about the axis),
    R F(s) = σ F(−s),  σ = (−1, −1, 1, 1, 1, −1)   (s → −s with a mirror of space),

σ from the arclength reversal (d̃1 = −d1, d̃2 = d2, d̃3 = −d3: N1, M2 flip) composed with the mirror
that keeps κ1 (N1, M2, M3 flip): κ1 and κ2 are kept, the twist changes sign, so the rest curvature
(κ10, κ20(s) even about every facet middle and every crease) and the equations (S4) are invariant.
Body-frame components do not see the rigid motion that the clamp fixes, so a kernel vector's fields
are acted on without re-clamping. The reflections are S_j = R T^j: s → j l/n − s, about the facet
middle s = j l/(2n) for even j and about the crease there for odd j.

At a double branch point the kernel of G_X (the two modes) carries a two-dimensional representation;
in an orthonormal basis where R = diag(1, −1), T is the rotation by β = ±2πk/n, k the wave number of the
modes (their fields vary as cos kθ, sin kθ from facet to facet). For 0 < k < n/2 it is irreducible and
the bifurcating branches leave along the lines fixed by the reflections (the equivariant branching
lemma): S_j fixes the half-lines at angles −jβ/2 and −jβ/2 + π. The half-lines fall into orbits
under the group; each orbit is one bifurcating branch up to symmetry, the rest of the orbit its copies.
The group acts on the kernel through D_m, m = n/gcd(n, k). For m even (k = 1 for n = 6) the lines fall
into two classes, through facet middles and through creases, and a line's two halves are copies of each
other (T^{m/2} = −1 on the kernel: a pitchfork). For m odd (k = 2 for n = 6, every k for n = 5) all
lines are conjugate, each fixed by a facet reflection and a crease reflection at once (for odd n every
axis runs through a facet middle and the opposite crease), and a line's two halves are not: two
different states. For m = 3 (k = 2 for n = 6) the quadratic equivariant z̄² makes the point
transcritical, one branch curve through it whose two sides are the two halves; for m ≥ 5 (n = 5) the
first term that sees the angle is z̄^(m−1), so both halves leave on the same side, pitchfork-like, with
energies equal to leading order (measured on the n_c = 5 folded branch: docs/statics.md).
For k = 0 or n/2 the representation splits into two one-dimensional ones (a degeneracy that symmetry
does not force) and the classes are R's two eigenvectors.

The representation is measured, not assumed: the fields are sampled on a grid that T (a roll) and R (a
reversal) map onto itself, the 2×2 matrices are the projections onto the kernel, and their distance
from an exact dihedral action is reported: round-off on the default, D_n-symmetric collocation mesh
(``statics.collocation.dihedral_mesh``), of the order of the mesh's asymmetry on any other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.sparse.linalg import splu

SIGMA = np.array([-1.0, -1.0, 1.0, 1.0, 1.0, -1.0])
"""The reflection's signs on (N1, N2, N3, M1, M2, M3)."""

SAMPLES_PER_FACET = 400
MIN_GAP = 3.0
"""σ_3/σ_2 of G_X below which ``classify`` refuses a point: not even two singular values stand apart
(the n_c = 6 folded double point has 9, the ring's 9×10⁷, a point recorded unlocated 0.7). A weak
guard: a regular point of the ring, whose modes are pairs, has 8.7; that the point was located is the
real one."""


def dihedral_order(scene) -> int:
    """n when ``scene`` (a creased annulus) is D_n-symmetric about the clamp at s = 0 as described
    above: n ≥ 2 equal creases (angle, C, plateau, sign) centred at (j + ½) l/n, no actuation; else 0."""
    n = crease_symmetry(scene)
    return n if n >= 2 else 0


def crease_symmetry(scene) -> int:
    """n when ``scene`` is a closed annulus with n ≥ 1 equal creases (angle, C, plateau, sign) centred at
    (j + ½) l/n and no actuation, so that D_n (for n = 1 the mirror about the crease) maps it onto
    itself; else 0. The scenes that ``statics.collocation.dihedral_mesh`` meshes."""
    creases = scene.rest.creases
    n = len(creases)
    if n < 1 or scene.actuation or not scene.rod.closed:
        return 0
    l = scene.rod.length
    first = creases[0]
    same = all(math.isclose(c.angle, first.angle) and math.isclose(c.C, first.C)
               and math.isclose(c.plateau, first.plateau) and c.sign == first.sign for c in creases)
    spaced = all(math.isclose(c.centre, (j + 0.5) * l / n, abs_tol=1e-12 * l)
                 for j, c in enumerate(sorted(creases, key=lambda c: c.centre)))
    return n if same and spaced else 0


def _fields(col, X: NDArray, n: int) -> NDArray:
    """Body forces and moments (n S, 6) at s_i = (i + ½) l/(n S), a grid mapped onto itself by T and R."""
    l = float(col.mesh.t[-1])
    total = n * SAMPLES_PER_FACET
    s = (np.arange(total) + 0.5) * l / total
    return col.evaluate(X, s)[:, :6]


def _shift(F: NDArray) -> NDArray:
    """T F on the grid of ``_fields`` (F (..., n S, 6) or (n S, 6, k))."""
    return np.roll(F, -SAMPLES_PER_FACET, axis=0)


def _reflect(F: NDArray) -> NDArray:
    """R F on the grid of ``_fields``: s_i → l − s_i is i → n S − 1 − i."""
    sig = SIGMA if F.ndim == 2 else SIGMA[:, None]
    return sig * F[::-1]


def state_asymmetry(col, X: NDArray, n: int) -> tuple[float, float]:
    """Relative distances |T F − F|, |R F − F| (max norm over the grid, per unit max |F|) of a state."""
    F = _fields(col, X, n)
    scale = float(np.max(np.abs(F)))
    return (float(np.max(np.abs(_shift(F) - F))) / scale, float(np.max(np.abs(_reflect(F) - F))) / scale)


def state_isotropy(col, X: NDArray, n: int, tol: float = 1e-2) -> list[tuple[str, float]]:
    """The elements of D_n that leave the state X invariant (relative max-norm distance of the fields
    below ``tol``): ("rotation", facets) for T^j, j = 1 … n − 1, and ("facet" | "crease", s of the axis)
    for the reflections S_j."""
    F = _fields(col, X, n)
    scale = float(np.max(np.abs(F)))
    l = float(col.mesh.t[-1])
    out = []
    TjF = F
    for j in range(n):
        if j and float(np.max(np.abs(TjF - F))) < tol * scale:
            out.append(("rotation", float(j)))
        if float(np.max(np.abs(_reflect(TjF) - F))) < tol * scale:
            out.append(("facet" if j % 2 == 0 else "crease", round(j * l / (2.0 * n), 9)))
        TjF = _shift(TjF)
    return out


@dataclass
class ModeClass:
    """One bifurcating branch up to symmetry: ``direction`` (X with λ, unit, ⟨φ, t⟩ = 0) the start of
    ``Continuer.branch_start(bp, 1.0, direction=…)``; ``axes`` the reflections fixing it, as
    ("facet" | "crease", s of the axis in [0, l/2)); ``copies`` the size of its orbit (itself included);
    ``sign`` "+" when its δM2 at the first axis (at s = 0 for a class fixed by no reflection) is ≥ 0;
    ``name`` a short label, e.g. "k=2 facet 0, crease 1.5 +"; ``opposite`` the index of the class of
    −direction (its own index when the two halves of its line are copies)."""

    direction: NDArray
    axes: list[tuple[str, float]]
    copies: int
    sign: str
    name: str
    opposite: int


@dataclass
class KernelSymmetry:
    """The representation of D_n on a double point's kernel: ``n``, ``k`` (T rotates it by 2πk/n;
    0 or n/2: reducible), ``beta`` the measured rotation angle (radians), ``defect`` the distance of the
    measured 2×2 matrices of T and R from an exact orthogonal action (max entry), ``leak`` the part of
    T and R applied to the kernel's fields that falls outside it (relative), ``gap`` the kernel's
    separation from the next mode (``kernel_modes``), ``state_asymmetry`` that of the branch point
    itself, and the branch classes (one per orbit of fixed half-lines)."""

    n: int
    k: int
    beta: float
    defect: float
    leak: float
    gap: float
    state_asymmetry: tuple[float, float]
    classes: list[ModeClass] = field(default_factory=list)

    def starts(self) -> list[tuple[int, float, int]]:
        """(line, sign, class) of every half-branch to start: both halves of each distinct fixed line,
        ``classes[line].direction`` times sign, which belongs to ``classes[class]``."""
        out = []
        for i, c in enumerate(self.classes):
            if c.opposite >= i:
                out += [(i, 1.0, i), (i, -1.0, c.opposite)]
        return out

    def summary(self) -> dict:
        """Plain-JSON description (for special_points.json)."""
        return {"group": f"D{self.n}", "k": self.k, "defect": self.defect, "leak": self.leak, "gap": self.gap,
                "classes": [{"name": c.name, "axes": [list(a) for a in c.axes], "copies": c.copies,
                             "sign": c.sign} for c in self.classes]}


def kernel_modes(col, X: NDArray, p: NDArray, iterations: int = 6, seed: int = 0) -> tuple[NDArray, float]:
    """The two-dimensional kernel of G_X at a double branch point (X, p): block inverse iteration with
    the sparse LU of the collocation Jacobian on three vectors; returns the first two (columns,
    orthonormal) and the gap σ_3/σ_2 of the estimated singular values (large: a well-separated
    two-dimensional kernel)."""
    lu = splu(col.jacobian(X, p).tocsc())
    Z = np.linalg.qr(np.random.default_rng(seed).standard_normal((col.size, 3)))[0]
    for _ in range(iterations):
        Z, R = np.linalg.qr(lu.solve(Z))
    d = np.abs(np.diag(R))
    return Z[:, :2], float(min(d[0], d[1]) / max(d[2], 1e-300))


def classify(cont, bp, n: int | None = None) -> KernelSymmetry:
    """The symmetry classes of the two critical modes at the double branch point ``bp`` of ``cont``'s
    branch (its problem a ClosedRod of a D_n-symmetric scene; n from ``dihedral_order`` unless given).
    ValueError when the scene is not symmetric or the point is not double."""
    col = cont.col
    n = n or dihedral_order(col.problem.scene)
    if n < 2:
        raise ValueError("symmetry classes: the scene is not D_n-symmetric (equal, equally spaced creases "
                         "of one sign, no actuation)")
    if int(bp.info.get("multiplicity", 1)) != 2:
        raise ValueError(f"symmetry classes: the point at λ = {bp.lam} has multiplicity "
                         f"{bp.info.get('multiplicity', 1)}, not 2")
    if not bp.info.get("located", True):
        raise ValueError(f"symmetry classes: the double point near λ = {bp.lam} was not located")
    V, gap = kernel_modes(col, bp.X, cont.params(bp.lam))
    if gap < MIN_GAP:
        raise ValueError(f"symmetry classes: at λ = {bp.lam} the two smallest singular values of G_X are "
                         f"only {gap:.3g} times below the next (a two-dimensional kernel needs {MIN_GAP})")
    l = float(col.mesh.t[-1])
    B = np.stack([_fields(col, V[:, j], n) for j in range(2)], axis=-1)  # (nS, 6, 2)
    flat = B.reshape(-1, 2)
    Q, Rq = np.linalg.qr(flat)
    TQ = _shift(Q.reshape(B.shape)).reshape(-1, 2)
    RQ = _reflect(Q.reshape(B.shape)).reshape(-1, 2)
    AT, AR = Q.T @ TQ, Q.T @ RQ
    leak = float(max(np.linalg.norm(TQ - Q @ AT), np.linalg.norm(RQ - Q @ AR)) / math.sqrt(2.0))
    # the basis where R = diag(1, −1): its eigenvectors (R is symmetric up to the defect)
    _, E = np.linalg.eigh(0.5 * (AR + AR.T))
    E = E[:, ::-1]  # +1 first
    ARi, ATi = E.T @ AR @ E, E.T @ AT @ E
    beta = math.atan2(ATi[1, 0] - ATi[0, 1], ATi[0, 0] + ATi[1, 1])
    k = int(round(abs(beta) * n / (2.0 * math.pi)))
    ideal_T = _rotation(math.copysign(2.0 * math.pi * k / n, beta))
    defect = float(max(np.max(np.abs(ARi - np.diag([1.0, -1.0]))), np.max(np.abs(ATi - ideal_T))))
    kernel_basis = V @ np.linalg.solve(Rq, E)  # X-space vectors whose fields are Q E
    ks = KernelSymmetry(n, k, beta, defect, leak, gap, state_asymmetry(col, bp.X, n))
    for angle, axes, copies, opposite in _half_line_classes(n, k, math.copysign(2.0 * math.pi * k / n, beta)):
        phi = np.append(kernel_basis @ np.array([math.cos(angle), math.sin(angle)]), 0.0)
        phi = cont.normalize(phi - cont.dot(phi, bp.t) * bp.t)
        axes_s = [(kind, round(float(frac * l), 9)) for kind, frac in axes]
        at = axes_s[0][1] if axes_s else 0.0
        sign = "+" if float(col.evaluate(phi[:-1], np.array([at]))[0, 4]) >= 0.0 else "-"
        where = ", ".join(f"{kind} {s:.6g}" for kind, s in axes_s) or "no reflection"
        ks.classes.append(ModeClass(phi, axes_s, copies, sign, f"k={k} {where} {sign}", opposite))
    _orient(ks.classes)
    return ks


def _orient(classes: list[ModeClass]) -> None:
    """Make the "+" half (δM2 ≥ 0 at the axis) of every line the one ``starts`` takes with sign +1: a
    line whose halves are copies has its direction flipped, one whose halves are two consecutive
    classes has them swapped."""
    for i, c in enumerate(classes):
        if c.sign == "+":
            continue
        if c.opposite == i:
            c.direction = -c.direction
            c.sign = "+"
            c.name = c.name[:-1] + "+"
        elif c.opposite == i + 1:
            classes[i], classes[i + 1] = classes[i + 1], c
            classes[i].opposite, c.opposite = i + 1, i


def _rotation(a: float) -> NDArray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def _half_line_classes(n: int, k: int, beta: float) -> list[tuple[float, list[tuple[str, float]], int, int]]:
    """(angle, axes, orbit size, opposite) of one half-line per orbit of the half-lines that carry
    branches, in the basis where R = diag(1, −1) and T = rotation by beta = ±2πk/n; axes as (kind, s/l)
    with s/l in [0, ½); opposite the index of the orbit of the half-line's negative. The half-lines are
    tried line by line (both halves of S_0's line first), so a line whose halves are two orbits gives
    them consecutively."""
    group = [(_rotation(j * beta), j, False) for j in range(n)]
    group += [(np.diag([1.0, -1.0]) @ _rotation(j * beta), j, True) for j in range(n)]
    if k == 0 or 2 * k == n:
        candidates = [0.0, math.pi, 0.5 * math.pi, 1.5 * math.pi]
    else:
        candidates = [(-0.5 * j * beta + h * math.pi) % (2.0 * math.pi) for j in range(n) for h in (0, 1)]
    seen: list[set] = []
    out = []
    for a in candidates:
        v = np.array([math.cos(a), math.sin(a)])
        orbit = {_angle_key(g @ v) for g, _, _ in group}
        if any(orbit == o for o in seen):
            continue
        seen.append(orbit)
        axes = sorted({(("facet" if j % 2 == 0 else "crease"), round((j / (2.0 * n)) % 0.5, 12))
                       for g, j, refl in group if refl and np.allclose(g @ v, v, atol=1e-9)},
                      key=lambda ax: ax[1])
        out.append((a, list(axes), len(orbit)))
    opposite = [next(i for i, o in enumerate(seen) if _angle_key(-np.array([math.cos(a), math.sin(a)])) in o)
                for a, _, _ in out]
    return [(a, axes, size, opp) for (a, axes, size), opp in zip(out, opposite)]


def _angle_key(v: NDArray) -> tuple[float, float]:
    """A unit vector rounded, as a set key (+0.0 for −0.0)."""
    return (round(float(v[0]), 8) + 0.0, round(float(v[1]), 8) + 0.0)
