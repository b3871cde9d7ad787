"""Following one half-branch of the atlas in short runs, cut where it starts to repeat a computed curve.

A half-branch is continued (``statics.continuation.Continuer.run``, in one run); every ``PROBE_POINTS``
points its last point and the point ``CONFIRM_BACK`` before it are compared with every curve
computed so far (the atlas's branches, the other half of the same branch, and the half's own earlier
points). A point *lies on* a curve when the curve's own state at exactly that O_c (Newton at fixed O_c
from the curve's nearest point on every segment that crosses it) has the same ε (relative
``MATCH.energy_tolerance``), the same centreline modulo rigid motion, reflection and the cyclic
relabelling of equal creases (``MATCH.distance_tolerance``, ``discovery.shape_distance``) and the same
vocabulary label. When both compared points lie on computed curves the half is cut at the earlier of
the two: from there on it is a copy (possibly a symmetric image) of what is known.

Two guards keep the cut honest, both in the same measure with twice the tolerances (``separated``):

* a point is compared only once it is *separated* from the half's start, so that a branch switched at
  a branch point is not mistaken for its parent while it is still within the tolerance of the point
  where the two meet;
* a point lies on the half's *own* earlier points only at an earlier point j from which the half has
  since moved away (some point between j and it is separated from it): a closed curve that has come
  round, or the symmetric image of an earlier stretch after a symmetric point (the n_c = 3 loop3 branch
  passes a pitchfork at O_c = 3.1879 and then runs back over the mirror image of its first stretch),
  not the half's neighbouring points.

``Followed.novel`` records whether any compared point lay on no computed curve: a switched half cut
before that has computed nothing new.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from numpy.typing import NDArray

from statics.continuation import Branch, Continuer, Point
from statics.route import RodStatics
from studies.discovery import DiscoverySettings, same_state

PROBE_POINTS = 6  # points per run between two comparisons
CONFIRM_BACK = 2  # the second compared point: this many points before the last
MATCH = DiscoverySettings(energy_tolerance=1e-6, distance_tolerance=1e-4)
"""Two continuum states on the same mesh are the same state: both are solutions to the Newton tolerance,
and the symmetries map the D_n-symmetric mesh and the uniform samples onto themselves."""
DEDUP = DiscoverySettings(energy_tolerance=5e-3, distance_tolerance=5e-2)
"""The discovery's tolerances (a discovered state on a computed branch; and twice these, ``SEPARATE``,
for a point that has moved away)."""
SEPARATE = DiscoverySettings(energy_tolerance=2 * DEDUP.energy_tolerance,
                             distance_tolerance=2 * DEDUP.distance_tolerance)


@dataclass
class Curve:
    """Computed points of one curve in (X, O_c) and the continuum problem they solve."""

    name: str
    rs: RodStatics
    points: list[Point]


@dataclass
class Followed:
    """A half-branch as followed: ``repeats`` names the curve it was cut on (None: not cut), ``novel``
    whether a compared point lay on no computed curve, ``checks`` the number of comparisons."""

    branch: Branch
    repeats: str | None
    novel: bool
    checks: int


class Coverage:
    """Whether a state lies on a computed curve, for one crease count (centrelines sampled at P uniform
    arclengths s_uniform over l = n_c)."""

    def __init__(self, n_c: int, s_uniform: NDArray):
        self.n_c, self.s_uniform = n_c, s_uniform
        self._c: dict[int, NDArray] = {}

    def centreline(self, rs: RodStatics, X: NDArray) -> NDArray:
        return rs.state_arrays(X, self.s_uniform)[1]

    def _point_centreline(self, rs: RodStatics, p: Point) -> NDArray:
        if id(p) not in self._c:
            self._c[id(p)] = self.centreline(rs, p.X)
        return self._c[id(p)]

    def same(self, e1: float, c1: NDArray, e2: float, c2: NDArray, cfg: DiscoverySettings = MATCH) -> bool:
        return same_state(e1, c1, e2, c2, self.n_c, float(self.n_c), cfg)

    def states_at(self, curve: Curve, lam: float, upto: int | None = None) -> list[tuple[int, NDArray, float]]:
        """(segment index i, X, ε) of the curve's own states at O_c = lam, one per segment
        points[i] → points[i + 1] (i + 1 < upto) that crosses it: Newton at fixed O_c from the nearer
        end (the interpolated ε and the nearer end's X where Newton fails). Every crossing segment is
        solved: ε(O_c) may have its minimum inside a segment (the n_c = 2 loop3 near O_c = 3, ε ≈ 2×10⁻⁴
        between ends of larger ε), so the ends' ε cannot rule a segment out."""
        pts = curve.points[:upto] if upto is not None else curve.points
        out = []
        for i in range(len(pts) - 1):
            a, b = pts[i], pts[i + 1]
            if (a.lam - lam) * (b.lam - lam) > 0 or a.lam == b.lam:
                continue
            ea, eb = a.info["energy"], b.info["energy"]
            w = (lam - a.lam) / (b.lam - a.lam)
            near = a if w < 0.5 else b
            p = curve.rs.rod.scene_params()
            p[0] = lam
            Xb, ok, _ = curve.rs.col.newton(near.X, p)
            out.append((i, Xb, curve.rs.energy(Xb)) if ok else (i, near.X, (1 - w) * ea + w * eb))
        return out

    def lies_on(self, rs: RodStatics, X: NDArray, lam: float, energy: float, curve: Curve,
                label: str | None = None, upto: int | None = None, cfg: DiscoverySettings = MATCH) -> int | None:
        """The segment of ``curve`` (among its first ``upto`` points) whose state at O_c = lam is the
        state (X, ε) modulo the symmetries (tolerances ``cfg``), with the same label when ``label`` is
        given; None if none."""
        c = self.centreline(rs, X)
        for i, Xb, e in self.states_at(curve, lam, upto):
            if not self.same(energy, c, e, self.centreline(curve.rs, Xb), cfg):
                continue
            if label is None or curve.rs.label(Xb) == label:
                return i
        return None

    def separated(self, rs: RodStatics, a: Point, b: Point) -> bool:
        """Whether two points differ by more than twice the matching tolerances (ε or shape)."""
        return not self.same(a.info["energy"], self._point_centreline(rs, a), b.info["energy"],
                             self._point_centreline(rs, b), SEPARATE)

    def on_any(self, rs: RodStatics, pts: list[Point], k: int, curves: list[Curve]) -> str | None:
        """The name of a computed curve (or "itself") that point k of the half ``pts`` lies on."""
        p = pts[k]
        label = rs.label(p.X)
        for curve in curves:
            if self.lies_on(rs, p.X, p.lam, p.info["energy"], curve, label) is not None:
                return curve.name
        # the earliest matching segment of its own: if the half has not moved away since that one, it
        # has not since any later one either
        j = self.lies_on(rs, p.X, p.lam, p.info["energy"], Curve("itself", rs, pts), label, k - CONFIRM_BACK)
        if j is not None and any(self.separated(rs, pts[i], p) for i in range(j + 1, k)):
            return "itself"
        return None


def truncated(br: Branch, k: int, reason: str) -> Branch:
    """The half-branch up to and including point k, with the special points located before it."""
    return Branch(br.name, br.param, br.points[:k + 1], [sp for sp in br.specials if sp.index <= k], reason)


def follow(cont: Continuer, rs: RodStatics, start: Point, name: str, lam_bounds: tuple[float, float],
           max_steps: int, coverage: Coverage, curves: list[Curve],
           log: Callable[[str], None] | None = None) -> Followed:
    """Continue from ``start`` within ``lam_bounds`` (O_c) for at most ``max_steps`` points, compared
    every ``PROBE_POINTS`` points and cut where it repeats one of ``curves`` or itself (module
    docstring). One unbroken ``Continuer.run``: the comparisons are its ``stop`` hook."""
    state = {"novel": False, "checks": 0, "hit": None}

    def repeats(br: Branch) -> bool:
        k = len(br.points) - 1
        if k % PROBE_POINTS:
            return False
        compared = [i for i in (k - CONFIRM_BACK, k) if i > 0 and coverage.separated(rs, br.points[i], start)]
        if len(compared) < 2:
            return False
        state["checks"] += 1
        for i in compared:
            hit = coverage.on_any(rs, br.points, i, curves)
            if hit is None:
                state["novel"] = True
                return False
        state["hit"] = hit
        return True

    br = cont.run(start, name, "overcurvature", to=None, lam_bounds=lam_bounds, max_steps=max_steps, stop=repeats)
    if br.stop_reason != "stopped":
        return Followed(br, None, state["novel"], state["checks"])
    k = len(br.points) - 1
    if log:
        log(f"{name}: points {k - CONFIRM_BACK} and {k} (O_c = {br.points[k].lam:.5g}) lie on {state['hit']}: "
            f"cut at point {k - CONFIRM_BACK}")
    return Followed(truncated(br, k - CONFIRM_BACK, f"repeats {state['hit']}"), state["hit"], state["novel"],
                    state["checks"])


__all__ = ["CONFIRM_BACK", "Coverage", "Curve", "Followed", "PROBE_POINTS", "follow", "truncated"]
