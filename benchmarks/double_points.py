"""Where the folded branches' double branch points lie, and how well: n_c = 5 and 6 (γ = 90°) on the
D_n-symmetric collocation mesh, with every interval halved, and on the mesh graded from s = 0, for
docs/statics.md ("Stability with multiplicity").

    python benchmarks/double_points.py [n_c ...] [--switch]        (default 5 6; 4 for its simple point)

Scene ``annulus_2crease`` with rest.count = rod.length = n_c and rest.overcurvature = 0.45: the cached
folded state (the paper's route) is continued without the conjugate-point test to O_c = START[n_c],
carried onto each mesh (collocation polynomials, then Newton) and continued with the test across the
double point to START + 0.06. Writes benchmarks/results/double_points.json: per n_c and mesh the
intervals, the points, the wall time and every special point (kind, O_c, multiplicity, located,
bracket, split). With ``--switch``, on the default (symmetric) mesh only: at each located double point the
symmetry classes of its kernel (``statics.symmetry.classify``: k, defect, leak, gap, the branch point's
own asymmetry) and both halves of every fixed line followed 12 steps (O_c, index, energy at every point,
the vocabulary label and the isotropy of the last), under "switch".
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from scenarios.loader import load_scene
from statics.cache import static_solution
from statics.collocation import transfer
from statics.route import MeshSettings, RodStatics
from statics.symmetry import classify, state_isotropy

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "double_points.json"
START = {4: 1.24, 5: 1.22, 6: 1.13}
SPAN = 0.06
MESHES = {"symmetric": MeshSettings(), "symmetric, halved": MeshSettings(refine=1),
          "graded from 0": MeshSettings(symmetric=False)}


def double_points(nc: int, switch: bool = False) -> dict:
    """The special points of the n_c folded branch over [START, START + SPAN] on each of MESHES (with
    ``switch``: on the default mesh, with the branches switched onto at its double points)."""
    scene = load_scene("annulus_2crease", [f"rest.count={nc}", f"rod.length={nc}", "rest.overcurvature=0.45"])
    lo, hi = START[nc], START[nc] + SPAN
    out = {}
    for name, ms in (list(MESHES.items())[:1] if switch else MESHES.items()):
        base, X, p = static_solution(scene, "folded", MeshSettings(symmetric=ms.symmetric))
        fast = base.continuer("overcurvature", p, states_only=True)
        near = fast.run(fast.start_point(X, p[0], 1.0), "folded", "overcurvature", lam_bounds=(p[0] - 1e-9, lo),
                        to=lo).points[-1]
        t0 = time.perf_counter()
        rs = RodStatics(scene, ms)
        q = fast.params(near.lam)
        Xr, ok, _ = rs.col.newton(transfer(base.col, near.X, rs.col), q)
        if not ok:
            raise RuntimeError(f"n_c = {nc}, {name}: Newton failed on the carried state at O_c = {lo}")
        cont = rs.continuer("overcurvature", q)
        br = cont.run(cont.start_point(Xr, lo, 1.0), "folded", "overcurvature", lam_bounds=(lo - 1e-9, hi), to=hi)
        out[name] = {"intervals": rs.mesh.N, "points": len(br.points), "wall_s": time.perf_counter() - t0,
                     "index": [(float(pt.lam), int(pt.info["index"])) for pt in br.points],
                     "specials": [{"kind": s.kind, "O_c": float(s.point.lam), "multiplicity": int(s.multiplicity),
                                   "located": bool(s.point.info.get("located", False)),
                                   **{k: float(s.point.info[k]) for k in ("bracket", "split")
                                      if k in s.point.info}} for s in br.specials]}
        if switch:
            out["switch"] = [_switch(rs, cont, s.point, nc) for s in br.specials
                             if s.multiplicity == 2 and s.point.info.get("located")]
        print(nc, name, json.dumps(out), flush=True)
    return out


def _switch(rs, cont, bp, nc: int) -> dict:
    """The symmetry classes at the double point bp and both halves of every fixed line, 12 steps each."""
    ks = classify(cont, bp)
    out = {"O_c": float(bp.lam), **ks.summary(), "beta_deg": ks.beta * 180.0 / 3.141592653589793,
           "state_asymmetry": list(ks.state_asymmetry), "branches": []}
    for line, sign, cls in ks.starts():
        b = cont.run(cont.branch_start(bp, sign, direction=ks.classes[line].direction), "switched",
                     "overcurvature", lam_bounds=(bp.lam - 0.2, bp.lam + 0.2), max_steps=12)
        out["branches"].append({"class": ks.classes[cls].name,
                                "specials": [(s.kind, float(s.point.lam)) for s in b.specials],
                                "points": [(float(q.lam), int(q.info["index"]), float(q.info["energy"]))
                                           for q in b.points[1:]],
                                "label": rs.label(b.points[-1].X),
                                "isotropy": state_isotropy(rs.col, b.points[-1].X, nc)})
    return out


def main(argv: list[str]) -> None:
    switch = "--switch" in argv
    for nc in [int(a) for a in argv if a != "--switch"] or [5, 6]:
        res = double_points(nc, switch)
        merged = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
        merged[str(nc)] = {**merged.get(str(nc), {}), **res} if switch else res
        RESULTS.write_text(json.dumps(dict(sorted(merged.items())), indent=1))


if __name__ == "__main__":
    main(sys.argv[1:])
