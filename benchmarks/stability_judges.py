"""The folded branches of the n_c-crease annulus (γ = 90°, O_c from 0.45 to 1.6) with both static judges
side by side, for docs/statics.md ("Discrete bridge"): the conjugate-point index of the continuum at every
point and, at every third point (and the last), the index of the converged discrete Hessian; where the
folded branch first loses stability (O_c, multiplicity); and at every double branch point the symmetry
classes of its modes (``statics.symmetry``) and the branch started along each (both halves of every
fixed line, 12 steps: O_c, continuum index, energy, shape label, isotropy at its last point).

    python benchmarks/stability_judges.py [n_c ...]        (default 4 5 6)

Scene ``annulus_2crease`` with rest.count = rod.length = n_c and rest.overcurvature = 0.45; the discrete
rod has 200 vertices per facet (150 for n_c = 6, to keep the dense eigensolve small). Writes
benchmarks/results/stability_judges.json: per n_c the special points (kind, O_c, multiplicity, and the
symmetry classes with their branches at a double point), "loses_stability" and the compared points
(``studies.discrete_stability.judge_branch``: O_c, both indices, converged, near a special point,
agree, lowest discrete eigenvalues).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from scenarios.loader import load_scene
from statics.cache import static_solution
from statics.symmetry import classify, state_isotropy
from studies.discrete_stability import judge_branch

ROOT = Path(__file__).resolve().parents[1]
VERTICES_PER_FACET = {6: 150}


def judges(nc: int, every: int = 3) -> dict:
    """Special points and the side-by-side indices of the n_c folded branch."""
    scene = load_scene("annulus_2crease", [f"rest.count={nc}", f"rod.length={nc}", "rest.overcurvature=0.45"])
    rs, X, p = static_solution(scene, "folded")
    cont = rs.continuer("overcurvature", p)
    br = cont.run(cont.start_point(X, p[0], 1.0), "folded", "overcurvature", lam_bounds=(p[0] - 1e-9, 1.6),
                  to=1.6)
    vertices = VERTICES_PER_FACET.get(nc, 200) * nc
    specials = [_special(rs, cont, s, nc) for s in br.specials]
    loss = next(({"kind": s.kind, "O_c": float(s.point.lam), "multiplicity": int(s.multiplicity),
                  "index_after": int(br.points[s.index].info["index"])}
                 for s in br.specials if br.points[s.index - 1].info["index"] == 0 < br.points[s.index].info["index"]),
                None)
    return {"vertices": vertices, "specials": specials, "loses_stability": loss,
            "points": judge_branch(rs, cont, br, vertices, every=every, near=1e-3)}


def _special(rs, cont, sp, nc: int) -> dict:
    """A special point as plain JSON; at a double point its symmetry classes and their branches."""
    out = {"kind": sp.kind, "O_c": float(sp.point.lam), "multiplicity": int(sp.point.info.get("multiplicity", 1))}
    if out["multiplicity"] != 2:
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


def main(argv: list[str]) -> None:
    out = {str(nc): judges(nc) for nc in ([int(a) for a in argv] or [4, 5, 6])}
    path = ROOT / "benchmarks" / "results" / "stability_judges.json"
    path.write_text(json.dumps(out, indent=1))
    for nc, r in out.items():
        print(nc, "loses stability:", r["loses_stability"])
        for sp in r["specials"]:
            print("  ", {k: v for k, v in sp.items() if k != "branches"})
            for b in sp.get("branches", []):
                print("     ", b["class"], b["label"], b["specials"], b["points"][:: 3])
        for row in r["points"]:
            print(f"  {row['lam']:.5f} continuum {row['continuum_index']} discrete {row['discrete_index']}"
                  f"{'' if row['converged'] else ' (not converged)'}{'' if row['agree'] else ' DISAGREE'}")


if __name__ == "__main__":
    main(sys.argv[1:])
