"""The two fold-curve figures of docs/statics.md ("Two-parameter continuation"), with their timings.

    python benchmarks/fold_curve_figures.py

Scene annulus_1crease_switch (n_c = 1, γ = 90°, C = 0.002, O_c = 0.7, default mesh), its inverted state:

* ``gamma_oc``: the fold of the inverted branch in O_c (at γ = 90°) followed in γ down to 60° and up to
  120° → docs/images/fold_curve_gamma_oc.png;
* ``oc_kappa20a``: the first fold of the inverted branch in κ20a (at O_c = 0.7) followed in O_c down to
  0.6 and up to 0.9 → docs/images/fold_curve_oc_kappa20a.png; the branch point that precedes it on
  the κ20a branch is marked at O_c = 0.7.

Writes benchmarks/results/fold_curves.json: per curve the number of points, wall seconds (this machine,
one run) and the end values.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from scenarios.loader import load_scene
from statics.cache import static_solution
from statics.fold_curves import follow_fold

ROOT = Path(__file__).resolve().parents[1]


def first(br, kind):
    return next(s for s in br.specials if s.kind == kind)


def two_ways(rs, fold, q, lam, mu, lo, hi):
    """The fold curve from q[mu] down to ``lo`` and up to ``hi``, joined in increasing μ."""
    out, info = [], []
    for to in (lo, hi):
        fc = follow_fold(rs, fold, q, lam, mu, to)
        info.append({"to": to, "points": len(fc.points), "wall_s": fc.wall_s, "stop": fc.stop_reason,
                     "lam_end": fc.points[-1].lam, "mu_end": fc.points[-1].mu})
        pts = [(pt.mu, pt.lam) for pt in fc.points]
        out = pts[::-1] + out[1:] if to == lo else out + pts[1:]
    return np.array(out), info


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rs, X, p = static_solution(load_scene("annulus_1crease_switch"), "inverted")
    results = {"scene": "annulus_1crease_switch", "state": "inverted", "intervals": rs.col.N}
    # (γ, O_c)
    t0 = time.perf_counter()
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "inverted", "overcurvature", to=1.2,
                  lam_bounds=(p[0], 1.2), stop_after=1)
    fold = first(br, "fold").point
    one = time.perf_counter() - t0
    q = p.copy()
    q[0] = fold.lam
    curve, info = two_ways(rs, fold, q, "overcurvature", "crease_angle", math.radians(60), math.radians(120))
    results["gamma_oc"] = {"fold_Oc_at_90deg": fold.lam, "one_parameter_s": one, "curves": info}
    fig, ax = plt.subplots(figsize=(5.6, 4.2))
    ax.plot(np.degrees(curve[:, 0]), curve[:, 1], "k-", lw=1.8)
    ax.plot([90.0], [fold.lam], "o", color="0.4", ms=6, label=f"one-parameter fold, $O_c$ = {fold.lam:.6f}")
    ax.fill_between(np.degrees(curve[:, 0]), curve[:, 1], curve[:, 1].min() - 0.02, color="0.9")
    ax.set_xlabel(r"$\gamma$ (deg)")
    ax.set_ylabel(r"$O_c$")
    ax.set_title("n$_c$ = 1: fold of the inverted branch (inverted state exists below)", fontsize=9)
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(ROOT / "docs/images/fold_curve_gamma_oc.png", dpi=130)
    plt.close(fig)
    # (O_c, κ20a)
    t0 = time.perf_counter()
    cont = rs.continuer("kappa20a", p)
    br = cont.run(cont.start_point(X, p[2], 1.0), "inverted", "kappa20a", to=30.0, lam_bounds=(-1.0, 30.0),
                  stop_after=2)
    fold, bp = first(br, "fold").point, first(br, "branch").point
    one = time.perf_counter() - t0
    curve, info = two_ways(rs, fold, p, "kappa20a", "overcurvature", 0.6, 0.9)
    results["oc_kappa20a"] = {"fold_kappa20a_at_0.7": fold.lam, "branch_kappa20a_at_0.7": bp.lam,
                              "one_parameter_s": one, "curves": info}
    fig, ax = plt.subplots(figsize=(5.6, 4.2))
    ax.plot(curve[:, 0], curve[:, 1], "k-", lw=1.8, label="fold of the inverted branch")
    ax.plot([0.7], [fold.lam], "o", color="0.4", ms=6, label=rf"one-parameter fold, $\kappa_{{20a}}$ = {fold.lam:.4f}")
    ax.plot([0.7], [bp.lam], "kx", ms=7, label=rf"branch point before it, $\kappa_{{20a}}$ = {bp.lam:.4f}")
    ax.set_xlabel(r"$O_c$")
    ax.set_ylabel(r"$\kappa_{20a}$")
    ax.set_title("one-crease switch: switching threshold of the inverted state", fontsize=9)
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(ROOT / "docs/images/fold_curve_oc_kappa20a.png", dpi=130)
    plt.close(fig)
    out = ROOT / "benchmarks/results/fold_curves.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
