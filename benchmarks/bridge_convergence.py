"""The discrete bridge (``studies.discrete_stability.discrete_stability_of``) on the atlas' states at the
atlas' coarse mesh and finer ones: whether it converges, by which path, and whether its index equals the
continuum's, for docs/statics.md ("Discrete bridge", results).

    python benchmarks/bridge_convergence.py [--quick]

Cases (γ = 90°, the atlas' scenes ``studies.discovery.annulus_data``): the folded branch of n_c = 1, 3
and 6 from the route's state at O_c = 0.7, continued to 1.5 and 3.0; the loop3 states the atlas found
by discovery (n_c = 3 at 3.0 from perturbation seed 1; n_c = 5 from seed 3 at 0.5, continued to 0.7;
n_c = 6 at 0.7 from the all-gap pulse +6, at 1.5 from the one-gap pulse +6) and the flowers of n_c = 5
and 6 at 1.5 (seed 1). Each state is bridged at 200 vertices (the scene's default,
what the atlas judged with), at 200 rounded up to a multiple of n_c (what ``judge_state`` now uses),
and at 2.5 C (200 per facet). ``--quick``: the folded cases only. Writes
benchmarks/results/bridge_convergence.json: per case the continuum index and energy, and per vertex
count the converged flag, the path (``method``), iterations, index, discrete energy, lowest three
eigenvalues, the reason where it failed, and the wall time.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from scenarios.build import scene_from_dict
from statics.cache import static_solution
from studies.discovery import DiscoverySettings, annulus_data, discover, statics_for
from studies.discrete_stability import discrete_stability_of

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "bridge_convergence.json"

FOLDED = [(1, (0.7, 1.5, 3.0)), (3, (0.7, 1.5, 3.0)), (6, (0.7, 1.5, 3.0))]
SEED_1 = DiscoverySettings(seeds=(1,), tilts=(), pulse_values=(), route=())
DISCOVERED = [(3, 3.0, SEED_1, 3.0, "loop3"),
              (5, 0.5, DiscoverySettings(seeds=(3,), tilts=(), pulse_values=(), route=()), 0.7, "loop3"),
              (6, 0.7, DiscoverySettings(seeds=(1,), tilts=(), pulse_values=(6.0,), pulse_gaps="all", route=()),
               0.7, "loop3"),
              (6, 1.5, DiscoverySettings(seeds=(1,), tilts=(), pulse_values=(6.0,), pulse_gaps="one", route=()),
               1.5, "loop3"),
              (5, 1.5, SEED_1, 1.5, "flower"), (6, 1.5, SEED_1, 1.5, "flower")]


def at(rs, cont, X, lam: float, target: float):
    """The state of the branch through (X, lam) at O_c = target, continued there."""
    if abs(target - lam) < 1e-12:
        return X
    br = cont.run(cont.start_point(X, lam, 1.0 if target > lam else -1.0), "b", "overcurvature",
                  lam_bounds=(min(lam, target) - 0.01, max(lam, target) + 0.01), to=target)
    pt = min(br.points, key=lambda q: abs(q.lam - target))
    u, ok = cont.solve_fixed(np.append(pt.X, target))
    if not ok:
        raise RuntimeError(f"no state at O_c = {target}")
    return u[:-1]


def bridge(rs, cont, X, oc: float, n_c: int) -> dict:
    info = rs.analyse(cont, X, oc)
    out = {"n_c": n_c, "O_c": oc, "label": rs.label(X), "continuum_index": int(info["index"]),
           "continuum_energy": float(info["energy"]), "meshes": []}
    for vertices in sorted({200, -(-200 // n_c) * n_c, 200 * n_c}):
        t = time.perf_counter()
        r = discrete_stability_of(rs, X, cont.params(oc), vertices=vertices)
        out["meshes"].append({"vertices": vertices, "converged": bool(r.converged), "method": r.method,
                              "iterations": int(r.iterations), "index": int(r.index), "energy": float(r.energy),
                              "eigenvalues": [float(e) for e in r.eigenvalues[:3]], "reason": r.reason,
                              "wall_s": time.perf_counter() - t})
        m = out["meshes"][-1]
        print(f"n_c = {n_c} {out['label']} O_c = {oc}: continuum index {out['continuum_index']}, N = {vertices}: "
              f"{'converged (' + m['method'] + ')' if m['converged'] else 'NOT converged'} index {m['index']} "
              f"ε {m['energy']:.5g} / {out['continuum_energy']:.5g} [{m['wall_s']:.1f} s] {m['reason']}",
              flush=True)
    return out


def main(argv: list[str]) -> int:
    cases = []
    for n_c, targets in FOLDED:
        rs, X, p = static_solution(scene_from_dict(annulus_data(n_c, 90.0, 0.7)), "folded")
        cont = rs.continuer("overcurvature", p)
        for oc in targets:
            cases.append(bridge(rs, cont, at(rs, cont, X, float(p[0]), oc), oc, n_c) | {"source": "route folded"})
    if "--quick" not in argv:
        for n_c, oc0, cfg, target, label in DISCOVERED:
            rs = statics_for(n_c, 90.0, oc0)
            found = [f for f in discover(n_c, 90.0, oc0, cfg) if f.label == label]
            if not found:
                print(f"n_c = {n_c}: discovery at O_c = {oc0} found no {label} state", file=sys.stderr)
                continue
            cont = rs.continuer("overcurvature", found[0].p)
            X = at(rs, cont, found[0].X, float(found[0].p[0]), target)
            cases.append(bridge(rs, cont, X, target, n_c) | {"source": f"discovery {found[0].source} at {oc0}"})
    RESULTS.write_text(json.dumps({"cases": cases}, indent=1))
    bad = [c for c in cases for m in c["meshes"] if m["converged"] and m["index"] != c["continuum_index"]]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
