"""The paper's route to the bistable states (SI section 4) and continuation of a Scene's annulus.

Planar circle (S8) at O_c = 1, γ = π → decrease O_c to the branch point O_c* = 1 − b/a → switch onto the
two conical branches → continue each to the route overcurvature → continue the crease angle from π down
to the scene's γ → the folded and the inverted state → continue in O_c (and κ20a) to the scene's values.

"folded" is the state reached from the cone whose out-of-plane curvature κ2 has the sign of the creases'
turning sign·(π − γ) (the creases bend the strip the way the cone already does: a pyramid frustum);
"inverted" the one from the opposite cone.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from scenarios import vocabulary
from scenarios.spec import Scene
from statics.collocation import Collocation, Mesh, dihedral_mesh, graded_mesh
from statics.continuation import Branch, Continuer, Point, Settings
from statics.rod import PARAMS, ClosedRod, body_state, frames
from statics.scene_key import KeyedRod, SceneKey
from statics.stability import conjugate_point_test, jacobi_frames, no_end_crossing
from statics.symmetry import crease_symmetry



@dataclass(frozen=True)
class MeshSettings:
    """Crease-refined mesh: spacing h_min within ``core`` of a crease centre (and of an actuation
    boundary), growing by ``ratio`` per interval to h_max; degree m; ``refine`` halvings on top.
    ``symmetric``: a scene with n equal, equally spaced creases and no actuation gets the D_n-symmetric
    mesh (``statics.collocation.dihedral_mesh``: every facet meshed alike, mirror-symmetric about its
    crease); False keeps the mesh graded from s = 0, which is symmetric only to about 3×10⁻⁴."""

    h_max: float = 1.0 / 24.0
    h_min_over_C: float = 0.5
    core_over_C: float = 4.0
    ratio: float = 1.2
    m: int = 4
    refine: int = 0
    symmetric: bool = True


def mesh_symmetry(scene: Scene, ms: MeshSettings) -> int:
    """n when ``scene_mesh`` gives the scene the D_n-symmetric mesh, else 0."""
    return crease_symmetry(scene) if ms.symmetric else 0


def scene_mesh(scene: Scene, ms: MeshSettings = MeshSettings()) -> Mesh:
    n = mesh_symmetry(scene, ms)
    if n:
        c = scene.rest.creases[0]
        mesh = dihedral_mesh(scene.rod.length, n, ms.h_max, ms.h_min_over_C * c.C, ms.ratio,
                             core=ms.core_over_C * c.C + 0.5 * c.plateau, m=ms.m)
    else:
        feats, widths = [], []
        for c in scene.rest.creases:
            feats.append(c.centre)
            widths.append(c.C)
        for a in scene.actuation:
            for s in (a.begin, a.end):
                feats.append(math.fmod(s, scene.rod.length))
                widths.append(a.C)
        C = min(widths) if widths else 0.05
        mesh = graded_mesh(scene.rod.length, feats, ms.h_max, ms.h_min_over_C * C, ms.ratio,
                           core=ms.core_over_C * C + 0.5 * max([c.plateau for c in scene.rest.creases] + [0.0]),
                           m=ms.m)
    for _ in range(ms.refine):
        mesh = mesh.doubled()
    return mesh


STATES_ONLY_STEPS = 4.0  # longer steps where only a branch's end is kept (the route to a static start)


@dataclass
class RodStatics:
    """The continuum problem of one Scene on one mesh, with the analysis attached to every point."""

    scene: Scene
    mesh_settings: MeshSettings = field(default_factory=MeshSettings)
    settings: Settings = field(default_factory=Settings)
    progress: Callable[[str], None] | None = None
    key: SceneKey | None = None

    def __post_init__(self) -> None:
        if self.key is None:
            self.rod = ClosedRod(self.scene)
        else:
            self.rod = KeyedRod(self.scene, self.key)
        self.mesh = scene_mesh(self.scene, self.mesh_settings)
        self.col = Collocation(self.rod, self.mesh)
        a = self.rod.a
        self.scales = np.array([a] * 6 + [1.0] * 4 + [self.rod.l] * 3)

    def continuer(self, param: str, p: NDArray, states_only: bool = False) -> Continuer:
        """A continuer in ``param`` about p whose points carry ``analyse``; with ``states_only`` (a caller
        that keeps only where a branch ends) they carry ``shape_info`` alone, without the conjugate-point
        test, and the steps are ``STATES_ONLY_STEPS`` times longer (the first, ds_max and dlam_max)."""
        if not states_only:
            return Continuer(self.col, p, self.rod.param_names.index(param), self.scales, self.settings,
                             analyse=self.analyse, progress=self.progress, analyse_after=self.analyse_after)
        k = STATES_ONLY_STEPS
        st = replace(self.settings, ds=k * self.settings.ds, ds_max=k * self.settings.ds_max,
                     dlam_max=k * self.settings.dlam_max)
        return Continuer(self.col, p, self.rod.param_names.index(param), self.scales, st,
                         analyse=self.shape_info, progress=self.progress)

    def energy(self, X: NDArray, p: NDArray | None = None) -> float:
        """ε of the collocation solution X: Gauss quadrature of ½[M1²/a + M2²/b + M3²] (a, b at the
        parameters p where they depend on them: continuation in a scene key)."""
        _, Y, _ = self.col.split(X)
        rod = self.rod if p is None else self.rod.at(p)
        return self.col.quadrature(rod.energy_density(Y.reshape(-1, self.rod.n)).reshape(self.col.N, self.col.m))

    def shape_info(self, cont: Continuer, X: NDArray, lam: float) -> dict:
        """ε, μ, the mean κ2 and max |z| of the point (no stability)."""
        p = cont.params(lam)
        y, Y, z = self.col.split(X)
        Yf = Y.reshape(-1, self.rod.n)
        return {"energy": self.energy(X, p), "mu": float(z[0]),
                "kappa2_mean": float(np.mean(Yf[:, 4]) / self.rod.at(p).b),
                "z_max": float(np.max(np.abs(y[:, 12])))}

    def analyse(self, cont: Continuer, X: NDArray, lam: float) -> dict:
        """``shape_info`` and the conjugate-point test: stable, index, det P(l), ς(l)."""
        p = cont.params(lam)
        test = conjugate_point_test(self.col, X, self._body_state(p))
        return {**self.shape_info(cont, X, lam), "stable": test.stable, "index": test.index,
                "logdetP_end": float(test.logdet[-1]), "sigma_end": test.sigma[-1].copy(),
                "backward": test.backward}

    def analyse_after(self, cont: Continuer, X: NDArray, lam: float, prev: dict) -> dict:
        """``analyse`` of a point one regular step (no fold, no det A sign change) from a point with the
        info ``prev``. The index changes only where a conjugate point passes s = l, that is where a ς(l)
        crosses zero (none enters at s = 0, where all ς leave zero upwards, and none crosses
        downwards). So where the ς(l) of the two points show no crossing (``no_end_crossing``: same
        signs, each moved by less than ``END_STEP``) and ``prev`` had no backward crossing, the point
        keeps ``prev``'s index and label, and only its Jacobi frames are computed (ς(l) and det P(l),
        the same numbers as the full test's); anywhere else it gets the full test, from the same
        frames."""
        p = cont.params(lam)
        frames = jacobi_frames(self.col, X, self._body_state(p))
        if prev.get("backward") == 0 and "index" in prev and "sigma_end" in prev:
            sigma_end, logdet_end = frames.end()
            if no_end_crossing(np.asarray(prev["sigma_end"]), sigma_end):
                return {**self.shape_info(cont, X, lam), "stable": prev["stable"], "index": prev["index"],
                        "logdetP_end": logdet_end, "sigma_end": sigma_end, "backward": 0}
        test = conjugate_point_test(self.col, X, self._body_state(p), frames=frames)
        return {**self.shape_info(cont, X, lam), "stable": test.stable, "index": test.index,
                "logdetP_end": float(test.logdet[-1]), "sigma_end": test.sigma[-1].copy(),
                "backward": test.backward}

    def _body_state(self, p: NDArray) -> Callable:
        return lambda s, YY: body_state(self.rod, YY, p, self.col.aux)

    def circle_X(self, overcurvature: float) -> NDArray:
        p = np.array([overcurvature, math.pi, 0.0])
        return self.col.from_function(lambda s: self.rod.circle(s, p), np.zeros(1))

    def label(self, X: NDArray, samples: int = 2000) -> str:
        """The state's name in the vocabulary both engines share (``scenarios.vocabulary``)."""
        s = np.linspace(0.0, self.rod.l, samples, endpoint=False)
        _, x, _, d2 = self.state_arrays(X, s)
        return vocabulary.label(s, x, d2, self.rod.l, vocabulary.scene_creases(self.scene))

    def state_arrays(self, X: NDArray, s: NDArray | None = None) -> tuple[NDArray, ...]:
        """(s, positions, d1, d2) on the mesh points (or at the given s)."""
        s = self.mesh.t if s is None else np.asarray(s, dtype=float)
        Y = self.col.evaluate(X, s)
        r, d1, d2, _ = frames(Y)
        return s, r, d1, d2


@dataclass
class RouteResult:
    """Branches computed along the route and the end states by name ("folded", "inverted",
    "cone_plus", "cone_minus", "circle"), each as (X, p)."""

    branches: list[Branch]
    states: dict[str, tuple[NDArray, NDArray]]
    wall: dict[str, float]


ROUTE_OVERCURVATURES = (0.9, 0.7, 0.5, 0.3)


def route_overcurvatures(rs: RodStatics, target: float) -> list[float]:
    """Overcurvatures at which the crease angle is added, tried in turn: the target itself when it is on
    the conical side (below O_c* − 0.01), then 0.9, 0.7, 0.5, 0.3 (an inverted state folds back in γ
    on shallow cones: for n_c = 2 at O_c = 0.9 the γ-continuation turns at γ ≈ 131°)."""
    first = [target] if target < rs.rod.cone_branch_point() - 0.01 else []
    return first + [o for o in ROUTE_OVERCURVATURES if o not in first]


def paper_route(rs: RodStatics, targets: dict[str, float] | None = None, states_only: bool = False
                ) -> RouteResult:
    """Run the route to the scene's parameters (or ``targets``: overcurvature, crease_angle, kappa20a).

    With ``states_only`` (a caller that wants only the end states: the static start) the route's points
    carry no conjugate-point test (``RodStatics.shape_info``) and take longer steps: the route itself
    needs only the planar branch point (det A), the cones' κ2 and the folds in γ (t_λ), and every end
    state is a Newton solution at its target. What it gives up is what the test adds to a branch: the
    stability labels and the halving of steps where the index changes by more than det A and t_λ
    explain, which keeps special points apart for locating them. It locates no special point: it
    switches onto the cones from the circle just above their known branch point
    (``circle_switch_point``), and follows and locates the planar branch only where that fails."""
    tgt = dict(zip(PARAMS, rs.rod.scene_params()))
    tgt.update(targets or {})
    ocs = rs.rod.cone_branch_point()
    branches, states, wall = [], {}, {}
    t0 = time.perf_counter()
    base = np.array([1.0, math.pi, 0.0])
    cont = rs.continuer("overcurvature", base, states_only)
    start = cont.start_point(rs.circle_X(1.0), 1.0, direction=-1.0)
    states["circle"] = (start.X, base.copy())
    bp = circle_switch_point(rs, cont, ocs) if states_only else None
    if bp is None:
        planar = cont.run(start, "planar", "overcurvature", to=ocs - 0.003)
        branches.append(planar)
        bps = [sp for sp in planar.specials if sp.kind == "branch"]
        if not bps:
            raise RuntimeError("no branch point found on the planar circle")
        bp = bps[0].point
    wall["planar"] = time.perf_counter() - t0
    crease_sign = rs.rod.signs[0] if len(rs.rod.signs) else 1.0
    for sgn in (1.0, -1.0):
        t1 = time.perf_counter()
        c_o = rs.continuer("overcurvature", base, states_only)
        cur = c_o.branch_start(bp, sgn)
        p = base.copy()
        state = None
        for o_route in route_overcurvatures(rs, tgt["overcurvature"]):
            cone = c_o.run(cur, "cone", "overcurvature", to=o_route)
            end = cone.points[-1]
            cur = end
            k2 = end.info["kappa2_mean"]
            cone.name = "cone_plus" if k2 > 0 else "cone_minus"
            branches.append(cone)
            p[0] = end.lam
            states.setdefault(cone.name, (end.X, p.copy()))
            turning = crease_sign * (math.pi - tgt["crease_angle"]) if len(rs.rod.signs) else 0.0
            if turning == 0.0:
                state = cone.name
            else:
                state = "folded" if k2 * turning > 0 else "inverted"
            X = end.X
            if len(rs.rod.signs) and abs(tgt["crease_angle"] - math.pi) > 0:
                try:
                    X, p, br = _continue_to(rs, "crease_angle", X, p, tgt["crease_angle"],
                                            f"{state}:gamma", (0.05, math.pi + 1e-6), states_only)
                except RuntimeError as err:
                    if rs.progress:
                        rs.progress(f"{state}: crease angle not reached at O_c = {o_route}: {err}")
                    continue
                branches.append(br)
            break
        else:
            raise RuntimeError(f"{state}: the crease angle {tgt['crease_angle']} was not reached from any "
                               f"route overcurvature")
        if abs(tgt["overcurvature"] - p[0]) > 0:
            X, p, br = _continue_to(rs, "overcurvature", X, p, tgt["overcurvature"], f"{state}:Oc",
                                    (0.01, 10.0), states_only)
            branches.append(br)
        if abs(tgt["kappa20a"] - p[2]) > 0:
            X, p, br = _continue_to(rs, "kappa20a", X, p, tgt["kappa20a"], f"{state}:kappa20a",
                                    states_only=states_only)
            branches.append(br)
        states[state] = (X, p.copy())
        wall[state] = time.perf_counter() - t1
    return RouteResult(branches, states, wall)


CIRCLE_OFFSET = 1e-10  # how far above O_c* the states-only route switches from the circle onto the cones


def circle_switch_point(rs: RodStatics, cont: Continuer, ocs: float) -> Point | None:
    """Where the states-only route leaves the planar circle for the cones. The cones leave it at the
    known O_c* = 1 − b/a (``ClosedRod.cone_branch_point``; the planar branch's located branch point lies
    within 10⁻¹⁵ of it), so instead of following the planar branch down and locating the point (about 20
    factorizations) the switch starts from the circle ``CIRCLE_OFFSET`` above it: Newton at fixed O_c
    from the exact circle, then the same inverse iteration for the switching direction as at a located
    point (``Continuer.branch_start``). So close to O_c* the cones' direction dominates that iteration
    (at 10⁻⁷ above it, on ``annulus_1crease_switch``, it did not); the point is kept only where the first
    corrector step along it converges, as the cone's first step does, else None (the caller locates the
    branch point instead). The cones, and every end state, are the same branches as from the located
    point (end states within 4·10⁻¹⁴ on four scenes)."""
    o = ocs + CIRCLE_OFFSET
    e = np.zeros(rs.col.size + 1)
    e[-1] = -1.0
    pt = cont.fixed_point(np.concatenate([rs.circle_X(o), [o]]), e)
    if pt is None:
        return None
    first = cont.branch_start(pt, 1.0)
    u0 = np.concatenate([first.X, [first.lam]])
    ds = cont.set.ds
    u, ok, _ = cont.correct(u0, first.t, ds, strict=False)
    d = u - (u0 + ds * first.t)
    return pt if ok and math.sqrt(cont.dot(d, d)) < cont.set.max_correction * ds else None


def _continue_to(rs: RodStatics, param: str, X: NDArray, p: NDArray, to: float, name: str,
                 bounds: tuple[float, float] = (-math.inf, math.inf), states_only: bool = False
                 ) -> tuple[NDArray, NDArray, Branch]:
    k = PARAMS.index(param)
    cont = rs.continuer(param, p, states_only)
    start = cont.start_point(X, p[k], direction=np.sign(to - p[k]))
    br = cont.run(start, name, param, to=to, lam_bounds=bounds)
    if br.stop_reason != "target":
        raise RuntimeError(f"{name}: continuation in {param} to {to} stopped ({br.stop_reason}) at "
                           f"{br.points[-1].lam}")
    end = br.points[-1]
    q = p.copy()
    q[k] = end.lam
    return end.X, q, br
