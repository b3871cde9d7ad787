"""The three region figures of docs/statics.md ("Two-parameter continuation"), with their timings.

    python benchmarks/fold_curve_figures.py [nc1 nc2 switch] [--redraw]

(``--redraw``: only the figures, from the curves stored in the results file.)

Each chart continues the scene's states in P (no branch switching), follows every located fold and
simple branch point in Q both ways from the scene's value (``statics.region.follow_specials``) and
shades the bistability region (``statics.region.bistable_band``: from the start P0 to the first loss of
stability of either state):

* ``nc1``: annulus_1crease_bistable at O_c = 0.3 (γ = 90°), P = O_c to 1.3, Q = γ from 60° to 120°
  → docs/images/region_nc1_gamma_oc.png;
* ``nc2``: annulus_2crease at O_c = 0.3 (γ = 90°), P = O_c to 1.0, Q = γ from 60° to 120°
  → docs/images/region_nc2_gamma_oc.png;
* ``switch``: annulus_1crease_switch (O_c = 0.7), P = κ20a from 0 to 10, Q = O_c from 0.6 to 0.9: the
  switching threshold of the inverted → folded snap → docs/images/region_switch_oc_kappa20a.png.

Writes benchmarks/results/fold_curves.json: per chart the one-parameter special points, per curve its
type, points, wall seconds (this machine, one run), stop reasons, end values, the largest |β| and |G|.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from scenarios.loader import load_scene
from statics.cache import static_solution
from statics.continuation import Branch
from statics.region import LABELS, _display, bistable_band, draw_region, follow_specials, polylines

ROOT = Path(__file__).resolve().parents[1]

CHARTS = {
    "nc1": dict(scene="annulus_1crease_bistable", overrides=["rest.overcurvature=0.3"], param="overcurvature",
                to=1.3, curve="crease_angle", targets=(60.0, 120.0), stop_after=2,
                title="n$_c$ = 1: bistability region in ($\\gamma$, $O_c$)", png="region_nc1_gamma_oc.png"),
    "nc2": dict(scene="annulus_2crease", overrides=["rest.overcurvature=0.3"], param="overcurvature", to=1.0,
                curve="crease_angle", targets=(60.0, 120.0), stop_after=1,
                title="n$_c$ = 2: bistability region in ($\\gamma$, $O_c$)", png="region_nc2_gamma_oc.png"),
    "switch": dict(scene="annulus_1crease_switch", overrides=[], param="kappa20a", to=10.0,
                   curve="overcurvature", targets=(0.6, 0.9), stop_after=2,
                   title="one-crease switch: threshold of the inverted → folded snap",
                   png="region_switch_oc_kappa20a.png"),
}


def state_branches(scene, param: str, to: float, stop_after: int | None) -> tuple[list[Branch], list]:
    """The scene's folded and inverted states continued in ``param`` from the scene's value to ``to``
    (the first ``stop_after`` special points at most), and the starts [(name, RodStatics, X, p)]."""
    starts, branches = [], []
    for name in ("folded", "inverted"):
        rs, X, p = static_solution(scene, name)
        k = rs.rod.param_names.index(param)
        lo, hi = sorted((p[k], to))
        t0 = time.perf_counter()
        cont = rs.continuer(param, p)
        br = cont.run(cont.start_point(X, p[k], math.copysign(1.0, to - p[k])), name, param, to=to,
                      lam_bounds=(lo - 1e-9, hi + 1e-9), stop_after=stop_after)
        br.wall_s = time.perf_counter() - t0
        starts.append((name, rs, X, p))
        branches.append(br)
    return branches, starts


def chart(key: str) -> dict:
    """Compute chart ``key``: its results, with the curves' polylines and the band for ``draw``."""
    c = CHARTS[key]
    scene = load_scene(c["scene"], c["overrides"])
    branches, starts = state_branches(scene, c["param"], c["to"], c["stop_after"])
    rs_of = {name: rs for name, rs, _, _ in starts}
    targets = [math.radians(t) if c["curve"] == "crease_angle" else t for t in c["targets"]]
    t0 = time.perf_counter()
    curves = follow_specials(branches, starts, c["param"], c["curve"], targets,
                             progress=lambda m: print(m, file=sys.stderr, flush=True))
    two = time.perf_counter() - t0
    band = bistable_band(curves, {br.name: br for br in branches})
    out = {"scene": c["scene"], "overrides": c["overrides"], "param": c["param"], "to": c["to"],
           "curve": c["curve"], "targets": list(c["targets"]), "intervals": starts[0][1].col.N,
           "one_parameter": [{"branch": br.name, "points": len(br.points), "stop": br.stop_reason,
                              "wall_s": br.wall_s, "stable_at_start": br.points[0].info.get("stable"),
                              "start": _display(br.param, br.points[0].lam),
                              "specials": [{"type": s.kind, "value": _display(br.param, s.point.lam),
                                            "multiplicity": s.multiplicity,
                                            "located": s.point.info.get("located", True)}
                                           for s in br.specials]} for br in branches],
           "two_parameter_s": two, "curves": [], "lines": polylines(curves)}
    for rc in curves:
        fc = rc.curve
        rs = rs_of[rc.state]
        G = [float(np.max(np.abs(rs.col.residual(pt.X, _params(starts, rc.state, fc, pt)))))
             for pt in fc.points]
        out["curves"].append({"curve": fc.curve, "type": fc.kind, "branch": rc.branch, "bounds": rc.bounds,
                              "points": len(fc.points), "wall_s": fc.wall_s, "stop": fc.stop_reason,
                              "origin": list(rc.origin),
                              "ends": [[_display(fc.mu_param, pt.mu), _display(fc.lam_param, pt.lam)]
                                       for pt in (fc.points[0], fc.points[-1])],
                              "max_abs_beta": max(abs(pt.beta) for pt in fc.points), "max_abs_G": max(G)})
    if band is not None:
        q, lo, hi = band
        out["band"] = {"Q": q.tolist(), "P_lo": [None if math.isnan(x) else x for x in lo.tolist()],
                       "P_hi": [None if math.isnan(x) else x for x in hi.tolist()]}
    return out


def draw(key: str, res: dict) -> None:
    """The chart's figure from its results: the whole computed interval, and a zoom on the curves."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = CHARTS[key]
    band = None
    if "band" in res:
        b = res["band"]
        band = tuple(np.array([np.nan if x is None else x for x in b[k]], dtype=float)
                     for k in ("Q", "P_lo", "P_hi"))
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10.5, 4.2))
    draw_region(Path(), res["lines"], c["param"], c["curve"], band=band, ax=ax, title=c["title"])
    bounding = {ln["type"]: ln for ln in res["lines"] if ln["bounds"]}
    if set(bounding) == {"fold", "branch"}:
        # both bound the same state: how far the branch point comes before the fold, against Q
        f, b = bounding["fold"], bounding["branch"]
        order = np.argsort(f["Q"])
        Qb = np.array(b["Q"])
        fold_at = np.interp(Qb, np.array(f["Q"])[order], np.array(f["P"])[order])
        ax2.plot(Qb, 100.0 * (fold_at - np.array(b["P"])) / fold_at, "k-", lw=1.6)
        ax2.axhline(0.0, color="0.6", lw=0.8)
        ax2.set_xlabel(LABELS[c["curve"]])
        ax2.set_ylabel("(fold − branch point) / fold  (%)")
        ax2.set_title("the branch point comes first by", fontsize=9)
    else:
        draw_region(Path(), res["lines"], c["param"], c["curve"], band=band, ax=ax2, legend=False,
                    title="zoom on the curves")
        P = np.concatenate([ln["P"] for ln in res["lines"]])
        pad = 0.08 * (P.max() - P.min())
        ax2.set_ylim(P.min() - pad, P.max() + pad)
    fig.tight_layout()
    fig.savefig(ROOT / "docs/images" / c["png"], dpi=120)
    plt.close(fig)


def _params(starts, state: str, fc, pt) -> np.ndarray:
    rs, p = next((rs, p) for name, rs, _, p in starts if name == state)
    q = p.copy()
    names = rs.rod.param_names
    q[names.index(fc.lam_param)] = pt.lam
    q[names.index(fc.mu_param)] = pt.mu
    return q


def main(keys: list[str], redraw: bool = False) -> None:
    """Compute (or with ``redraw`` only draw, from the results file) the charts ``keys`` (all when
    empty)."""
    path = ROOT / "benchmarks/results/fold_curves.json"
    results = json.loads(path.read_text()) if path.exists() else {}
    results = {k: v for k, v in results.items() if k in CHARTS}
    for key in keys or list(CHARTS):
        if not redraw:
            t0 = time.perf_counter()
            results[key] = chart(key)
            results[key]["total_s"] = time.perf_counter() - t0
            path.write_text(json.dumps(results, indent=1) + "\n")
            print(json.dumps({k: v for k, v in results[key].items() if k not in ("lines", "band")}, indent=1))
        draw(key, results[key])


if __name__ == "__main__":
    args = sys.argv[1:]
    main([a for a in args if a != "--redraw"], redraw="--redraw" in args)
