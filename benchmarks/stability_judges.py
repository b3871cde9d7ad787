"""The folded branches of the n_c-crease annulus (γ = 90°, O_c from 0.45 to 1.6) with both static judges
side by side, for docs/statics.md ("Discrete bridge"): the conjugate-point index of the continuum at every
point and, at every third point (and the last), the index of the converged discrete Hessian.

    python benchmarks/stability_judges.py [n_c ...]        (default 4 5 6)

Scene ``annulus_2crease`` with rest.count = rod.length = n_c and rest.overcurvature = 0.45; the discrete
rod has 200 vertices per facet (150 for n_c = 6, to keep the dense eigensolve small). Writes
benchmarks/results/stability_judges.json: per n_c the special points (kind, O_c, multiplicity) and the
compared points (``studies.discrete_stability.judge_branch``: O_c, both indices, converged, near a
special point, agree, lowest discrete eigenvalues).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from scenarios.loader import load_scene
from statics.cache import static_solution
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
    return {"vertices": vertices,
            "specials": [{"kind": s.kind, "O_c": float(s.point.lam),
                          "multiplicity": int(s.point.info.get("multiplicity", 1))}
                         for s in br.specials],
            "points": judge_branch(rs, cont, br, vertices, every=3, near=1e-3)}


def main(argv: list[str]) -> None:
    out = {str(nc): judges(nc) for nc in ([int(a) for a in argv] or [4, 5, 6])}
    path = ROOT / "benchmarks" / "results" / "stability_judges.json"
    path.write_text(json.dumps(out, indent=1))
    for nc, r in out.items():
        print(nc, r["specials"])
        for row in r["points"]:
            print(f"  {row['lam']:.5f} continuum {row['continuum_index']} discrete {row['discrete_index']}"
                  f"{'' if row['converged'] else ' (not converged)'}{'' if row['agree'] else ' DISAGREE'}")


if __name__ == "__main__":
    main(sys.argv[1:])
