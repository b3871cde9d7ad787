"""The folded branches of the n_c-crease annulus (γ = 90°, O_c from 0.45 to 1.6) with both static judges
side by side, for docs/statics.md ("Discrete bridge"): the conjugate-point index of the continuum at every
point and, at every third point (and the last), the index of the converged discrete Hessian; where the
folded branch first loses stability (O_c, multiplicity); and at every double branch point the symmetry
classes of its modes (``statics.symmetry``) and the branch started along each (both halves of every
fixed line, 12 steps: O_c, continuum index, energy, shape label, isotropy at its last point).

    python benchmarks/stability_judges.py [n_c ...] [--every K] [--dynamics] [--fail-on-disagreement]

(default n_c 4 5 6, K = 3). Scene ``annulus_2crease`` with rest.count = rod.length = n_c and
rest.overcurvature = 0.45, on the default (D_n-symmetric) collocation mesh; the discrete rod has 200
vertices per facet (150 for n_c = 6, to keep the dense eigensolve small). Writes (merges, per n_c, into)
benchmarks/results/stability_judges.json: per n_c the mesh intervals, the folded branch's point count
and wall time, the special points (kind, O_c, multiplicity, located, bracket, split, and the symmetry
classes with their branches at a double point), "loses_stability" and the compared points
(``studies.discrete_stability.judge_branch``: O_c, both indices, converged, near a special point, agree,
lowest discrete eigenvalues). With ``--dynamics``, the third judge on either side of the loss of
stability: the folded state nearest 0.04 below and above it in O_c, pushed 10⁻⁴ along its softest
discrete mode and run 40 time units at damping 0.1 (``studies.dynamic_stability.dynamic_verdict``), which
should stay below and leave above. ``--fail-on-disagreement``: exit status 1 when a compared point's
indices differ away from special points or its discrete Newton did not converge (near a special point
too), or the dynamics
contradict the index (or could not start: no converged discrete state).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from scenarios.loader import load_scene
from statics.cache import static_solution
from statics.symmetry import classify, state_isotropy
from studies.discrete_stability import discrete_stability_of, judge_branch
from studies.dynamic_stability import dynamic_verdict

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "stability_judges.json"
VERTICES_PER_FACET = {6: 150}
DYNAMICS_OFFSET = 0.04  # O_c distance of the dynamics' states from the loss of stability


def judges(nc: int, every: int = 3, dynamics: bool = False) -> dict:
    """Special points and the side-by-side indices of the n_c folded branch."""
    t0 = time.perf_counter()
    scene = load_scene("annulus_2crease", [f"rest.count={nc}", f"rod.length={nc}", "rest.overcurvature=0.45"])
    rs, X, p = static_solution(scene, "folded")
    cont = rs.continuer("overcurvature", p)
    t1 = time.perf_counter()
    br = cont.run(cont.start_point(X, p[0], 1.0), "folded", "overcurvature", lam_bounds=(p[0] - 1e-9, 1.6),
                  to=1.6)
    t2 = time.perf_counter()
    vertices = VERTICES_PER_FACET.get(nc, 200) * nc
    specials = [_special(rs, cont, s, nc) for s in br.specials]
    t3 = time.perf_counter()
    loss_sp = next((s for s in br.specials
                    if br.points[s.index - 1].info["index"] == 0 < br.points[s.index].info["index"]), None)
    loss = None if loss_sp is None else {
        "kind": loss_sp.kind, "O_c": float(loss_sp.point.lam), "multiplicity": int(loss_sp.multiplicity),
        "index_after": int(br.points[loss_sp.index].info["index"])}
    out = {"mesh_intervals": rs.mesh.N, "vertices": vertices, "points": len(br.points), "specials": specials,
           "loses_stability": loss,
           "judged": judge_branch(rs, cont, br, vertices, every=every, near=1e-3)}
    t4 = time.perf_counter()
    out["wall_s"] = {"static_start": t1 - t0, "folded_branch": t2 - t1, "double_points_and_switching": t3 - t2,
                     "discrete_judge": t4 - t3}
    save(nc, out)  # the dynamics take longest: keep the rest if they are cut short
    if dynamics and loss is not None:
        out["dynamics"] = [_dynamics(rs, cont, br, loss["O_c"] + d, vertices) for d in (-DYNAMICS_OFFSET,
                                                                                        DYNAMICS_OFFSET)]
        out["wall_s"]["dynamics"] = time.perf_counter() - t4
        save(nc, out)
    return out


def save(nc: int, result: dict) -> None:
    """Merge one n_c's result into benchmarks/results/stability_judges.json."""
    merged = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    merged[str(nc)] = result
    RESULTS.write_text(json.dumps(dict(sorted(merged.items())), indent=1))


def _special(rs, cont, sp, nc: int) -> dict:
    """A special point as plain JSON; at a double point its symmetry classes and their branches."""
    info = sp.point.info
    out = {"kind": sp.kind, "O_c": float(sp.point.lam), "multiplicity": int(info.get("multiplicity", 1)),
           "located": bool(info.get("located", False)),
           **{k: float(info[k]) for k in ("bracket", "split") if k in info}}
    if out["multiplicity"] != 2 or not out["located"]:
        return out
    ks = classify(cont, sp.point)
    out["symmetry"] = ks.summary()
    out["branches"] = []
    for line, sign, cls in ks.starts():
        b = cont.run(cont.branch_start(sp.point, sign, direction=ks.classes[line].direction), "switched",
                     "overcurvature", lam_bounds=(sp.point.lam - 0.2, 1.6), max_steps=12)
        end = b.points[-1]
        out["branches"].append({"class": ks.classes[cls].name, "specials": [(s.kind, float(s.point.lam))
                                                                           for s in b.specials],
                                "points": [(float(q.lam), int(q.info["index"]), float(q.info["energy"]))
                                           for q in b.points[1:]],
                                "label": rs.label(end.X), "isotropy": state_isotropy(rs.col, end.X, nc)})
    return out


def _dynamics(rs, cont, br, target: float, vertices: int) -> dict:
    """The third judge at the folded point nearest ``target``: pushed along the softest discrete mode."""
    pt = min(br.points, key=lambda q: abs(q.lam - target))
    q = cont.params(pt.lam)
    eq = discrete_stability_of(rs, pt.X, q, vertices=vertices)
    row = {"O_c": float(pt.lam), "continuum_index": int(pt.info["index"]), "discrete_index": eq.index,
           "converged": bool(eq.converged), "eigenvalues": eq.eigenvalues[:3].tolist()}
    if eq.converged:
        v = dynamic_verdict(rs, q, eq, vertices=vertices, damping=0.1, duration=40.0)
        row.update(verdict=v.verdict, growth=v.growth, t_end=float(v.times[-1]),
                   agree=v.verdict == ("stays" if pt.info["index"] == 0 else "leaves"))
    return row


def failures(result: dict) -> list[str]:
    """Disagreements of the judges: compared points away from special points whose indices differ or
    whose discrete Newton did not converge, and dynamics that contradict the continuum index or did not
    run."""
    out = []
    for nc, r in result.items():
        out += [f"n_c = {nc}: O_c = {row['lam']:.6f} continuum index {row['continuum_index']}, discrete "
                f"{row['discrete_index']}{'' if row['converged'] else ' (not converged)'}"
                for row in r["judged"] if not (row["agree"] and row["converged"])]
        out += [f"n_c = {nc}: O_c = {d['O_c']:.6f} index {d['continuum_index']}, dynamics "
                f"{d.get('verdict', 'not run: the discrete Newton did not converge')}"
                for d in r.get("dynamics", []) if not d.get("agree", False)]
    return out


def main(argv: list[str]) -> int:
    every = int(argv[argv.index("--every") + 1]) if "--every" in argv else 3
    args = [a for i, a in enumerate(argv) if not a.startswith("--") and (i == 0 or argv[i - 1] != "--every")]
    out = {str(nc): judges(nc, every, "--dynamics" in argv) for nc in ([int(a) for a in args] or [4, 5, 6])}
    for nc, r in out.items():
        print(nc, "loses stability:", r["loses_stability"], "points", r["points"], "wall", r["wall_s"])
        for sp in r["specials"]:
            print("  ", {k: v for k, v in sp.items() if k != "branches"})
            for b in sp.get("branches", []):
                print("     ", b["class"], b["label"], b["specials"], b["points"][:: 3])
        for row in r["judged"]:
            print(f"  {row['lam']:.5f} continuum {row['continuum_index']} discrete {row['discrete_index']}"
                  f"{'' if row['converged'] else ' (not converged)'}{'' if row['agree'] else ' DISAGREE'}")
        for d in r.get("dynamics", []):
            print("   dynamics", d)
    bad = failures(out)
    for line in bad:
        print("disagreement:", line, file=sys.stderr)
    return 1 if bad and "--fail-on-disagreement" in argv else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
