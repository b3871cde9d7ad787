"""SI §6's clamped–clamped ribbon with reduced-width creases in the dynamics and in the statics: the
force–displacement curve P(δ) of a slow, damped end shortening (library scene ``ribbon_reduced_width``)
against the planar elastica's buckled branch (``statics.elastica``), and the buckling load P_b of each.

Units: the scene's (GJ = 1, length 1 between the clamps); P is the compressive end force, δ the end
shortening. The statics' B is normalized to 1 at full width, so its loads are in units of the full-width
bending stiffness: P_dynamics = b · P_statics with b the scene's section.b.

P_b from a curve is the intercept at δ = 0 of a polynomial fit of P(δ) over ``FIT_WINDOW`` on the
buckled branch: the branch leaves the straight one at P_b, and P is analytic in δ there (δ ∝ amplitude²
at a supercritical pitchfork). The same fit applied to the statics' own branch measures what the fit
itself costs (``fit_bias``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dersim.simulation import Simulation
from scenarios.loader import load_scene
from scenarios.spec import Scene
from statics.elastica import ElasticaSpec, elastica_spec, euler_load

SCENE = "ribbon_reduced_width"
FIT_WINDOW = (0.01, 0.05)
"""δ range of the fit for P_b (the dynamics' start-up transient is over by δ = 0.01)."""
FIT_DEGREE = 3


@dataclass(frozen=True)
class Curve:
    """A force–displacement curve: δ (end shortening) and P (compressive end force), and its P_b."""

    delta: NDArray[np.float64]
    force: NDArray[np.float64]
    buckling_load: float


def fitted_buckling_load(delta: NDArray[np.float64], force: NDArray[np.float64],
                         window: tuple[float, float] = FIT_WINDOW, degree: int = FIT_DEGREE) -> float:
    """P at δ = 0 of the degree-``degree`` least-squares polynomial through the points in ``window``."""
    inside = (delta >= window[0]) & (delta <= window[1])
    if inside.sum() <= degree:
        raise ValueError(f"only {int(inside.sum())} points with δ in {window}: need more than {degree}")
    return float(np.polynomial.polynomial.polyfit(delta[inside], force[inside], degree)[0])


def statics_curve(spec: ElasticaSpec, delta_max: float = 0.06, ds: float = 0.02,
                  h_max: float = 1.0 / 32.0) -> Curve:
    """The elastica's buckled branch from its first branch point in load control, up to δ_max, with
    continuation steps ``ds`` on the collocation mesh of largest interval ``h_max``: (δ, P) in units
    of the full-width stiffness, and the located branch point P_b."""
    P_b, (cont, bp, col, _) = euler_load(spec, h_max=h_max)
    start = cont.branch_start(bp, 1.0)
    delta, force = [0.0], [P_b]
    cur = start
    while delta[-1] < delta_max:
        br = cont.run(cur, "buckled", "P", ds=ds, max_steps=8, locate=False)
        for pt in br.points[1:]:
            y, _, _ = col.split(pt.X)
            delta.append(1.0 - y[-1, 4])
            force.append(pt.lam)
        if len(br.points) < 2:
            raise RuntimeError(f"the buckled branch of w_c/w = {spec.wc_ratio} stopped at δ = {delta[-1]:.4g}")
        cur = br.points[-1]
    return Curve(np.array(delta), np.array(force), P_b)


def refined(k: int) -> tuple[str, ...]:
    """Overrides for the ribbon at k times the library's resolution: h = 0.005/k (200k + 2 vertices),
    the rod 1 + h long and the plateaus shifted by h/2, so every crease boundary stays a cell boundary."""
    h = 0.005 / k
    plateaus = ((0.01, 0.495), (0.505, 0.99))
    out = [f"rod.vertices={200 * k + 2}", f"rod.length={round(1.0 + h, 12)!r}"]
    for i, (begin, end) in enumerate(plateaus):
        out += [f"bending.segment[{i}].begin={round(begin + 0.5 * h, 12)!r}",
                f"bending.segment[{i}].end={round(end + 0.5 * h, 12)!r}"]
    return tuple(out)


def ribbon_scene(wc_ratio: float, overrides: tuple[str, ...] = ()) -> Scene:
    """The library ribbon with creases of width ratio ``wc_ratio`` (and further overrides)."""
    return load_scene(SCENE, (f"bending.base={wc_ratio!r}", *overrides))


def dynamics_curve(scene: Scene, n_frames: int = 120) -> Curve:
    """Run the scene and read (δ, P) at ``n_frames`` equally spaced times: δ from the end vertices'
    approach, P = −∂E/∂x summed over the two vertices the moving clamp holds (the force the rod exerts
    on it; inertia and damping of the held vertices do not enter)."""
    sim = Simulation(scene)
    model = sim.model
    n = model.n_vertices
    held = [4 * (n - 1), 4 * (n - 2)]
    x0 = model.positions(sim.q).copy()
    span0 = x0[-1, 0] - x0[0, 0]
    delta, force = [], []
    for t in np.linspace(0.0, scene.time.duration, n_frames + 1)[1:]:
        sim.run(until=float(t))
        x = model.positions(sim.q)
        g = sim.system.evaluate(sim.q, False).gradient
        delta.append(span0 - (x[-1, 0] - x[0, 0]))
        force.append(-(g[held[0]] + g[held[1]]))
    d, f = np.array(delta), np.array(force)
    return Curve(d, f, fitted_buckling_load(d, f))


TANH_LAW = ('bending.law="tanh"', "bending.kappa_y=5.0", "bending.alpha=0.05",
            'bending.components=["kappa2"]')
"""The tanh law of the comparison (κ_y = 5, α = 0.05) on the ribbon's soft bending κ2; the statics read it
from the scene (``statics.elastica.elastica_spec``)."""


def compare(wc_ratio: float, overrides: tuple[str, ...] = (), law: str = "linear"
            ) -> dict[str, float | list[float]]:
    """Dynamics against statics for one w_c/w and moment law ("linear" or "tanh", :data:`TANH_LAW`):
    both P_b (the statics' located branch point and the dynamics' fit, in units of 4π² b), the fit's
    own bias on the statics' branch, the largest relative difference of the curves in the fit window,
    and the curves."""
    scene = ribbon_scene(wc_ratio, (*(TANH_LAW if law == "tanh" else ()), *overrides))
    b = scene.section.b
    dyn = dynamics_curve(scene)
    stat = statics_curve(elastica_spec(scene), float(dyn.delta.max()))
    euler = 4.0 * math.pi ** 2
    fit_on_statics = fitted_buckling_load(stat.delta, stat.force)
    stat_at_dyn = np.interp(dyn.delta, stat.delta, stat.force) * b
    window = (dyn.delta >= FIT_WINDOW[0]) & (dyn.delta <= FIT_WINDOW[1])
    return {
        "wc_ratio": wc_ratio,
        "law": law,
        "vertices": scene.rod.vertices,
        "P_b_statics": stat.buckling_load / euler,
        "P_b_dynamics": dyn.buckling_load / (b * euler),
        "relative_error": dyn.buckling_load / (b * stat.buckling_load) - 1.0,
        "fit_bias": fit_on_statics / stat.buckling_load - 1.0,
        "curve_error_max": float(np.max(np.abs(dyn.force[window] / stat_at_dyn[window] - 1.0))),
        "delta_dynamics": dyn.delta.tolist(),
        "P_dynamics": (dyn.force / (b * euler)).tolist(),
        "delta_statics": stat.delta.tolist(),
        "P_statics": (stat.force / euler).tolist(),
    }
