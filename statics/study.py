"""The O_c study of docs/statics.md: every fold and branch point of the folded and inverted branches of an
n_c-crease annulus in O_c, on the default mesh and on the doubled mesh, with wall times.

    python -m statics.study --nc 2 --gamma 90 --lo 0.05 --hi 3.0 [--json out.json]

The states are reached by the paper's route at O_c = ``start`` (on the conical side) on the default
mesh; each is continued down to ``lo`` and up to ``hi``; the doubled-mesh run starts from the same state
interpolated onto the doubled mesh and Newton-corrected, so both runs follow the same branch.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time


from statics.collocation import transfer
from statics.continuation import Settings, stderr_progress
from statics.route import MeshSettings, RodStatics, paper_route
from statics.scenes import annulus_scene


def trace_overcurvature(rs: RodStatics, X, p, lo: float, hi: float, max_steps: int = 400) -> dict:
    """Both directions from (X, p); returns {"down": Branch, "up": Branch, "wall_s": float}."""
    out = {}
    t0 = time.perf_counter()
    for key, direction in (("down", -1.0), ("up", 1.0)):
        cont = rs.continuer("overcurvature", p)
        start = cont.start_point(X, p[0], direction)
        out[key] = cont.run(start, key, "overcurvature", lam_bounds=(lo, hi), max_steps=max_steps)
    out["wall_s"] = time.perf_counter() - t0
    out["switched"] = []
    for key in ("down", "up"):
        for sp in out[key].specials:
            if sp.kind != "branch" or not sp.point.info.get("located", True):
                continue
            for sgn in (1.0, -1.0):
                cont = rs.continuer("overcurvature", p)
                b2 = cont.run(cont.branch_start(sp.point, sgn), f"{key}@{sp.point.lam:.6f}{sgn:+.0f}",
                              "overcurvature", lam_bounds=(lo, hi), max_steps=150)
                out["switched"].append(b2)
    out["wall_s_switch"] = time.perf_counter() - t0 - out["wall_s"]
    return out


def specials_of(traced: dict) -> list[dict]:
    rows = []
    for br, key in [(traced["down"], "down"), (traced["up"], "up")] + \
            [(b, "switched " + b.name) for b in traced.get("switched", [])]:
        for sp in br.specials:
            before = br.points[sp.index - 1].info
            after = br.points[sp.index].info if sp.index < len(br.points) else {}
            rows.append({"direction": key, "type": sp.kind, "Oc": sp.point.lam,
                         "energy": sp.point.info["energy"], "mu": sp.point.info["mu"],
                         "stable_before": before["stable"], "stable_after": after.get("stable"),
                         "located": sp.point.info.get("located", True),
                         "branch": br.name})
    return rows


def overcurvature_study(n_c: int, gamma_deg: float = 90.0, C: float = 0.002, start: float = 0.5,
                        lo: float = 0.05, hi: float = 3.0, progress=None) -> dict:
    scene = annulus_scene(n_c, start, gamma_deg, C=C)
    base = RodStatics(scene, MeshSettings(), Settings(), progress=progress)
    t0 = time.perf_counter()
    route = paper_route(base)
    result = {"n_c": n_c, "gamma_deg": gamma_deg, "C": C, "start_Oc": start, "range": [lo, hi],
              "route_wall_s": time.perf_counter() - t0, "states": {}}
    fine = RodStatics(scene, MeshSettings(refine=1), Settings(), progress=progress)
    for name in ("folded", "inverted"):
        X, p = route.states[name]
        entry = {"mesh_intervals": [base.mesh.N, fine.mesh.N]}
        coarse = trace_overcurvature(base, X, p, lo, hi)
        Xf, ok, _ = fine.col.newton(transfer(base.col, X, fine.col), p)
        finer = trace_overcurvature(fine, Xf, p, lo, hi)
        entry["specials"] = specials_of(coarse)
        entry["specials_doubled"] = specials_of(finer)
        entry["wall_s"] = [coarse["wall_s"], finer["wall_s"]]
        entry["wall_s_switch"] = [coarse["wall_s_switch"], finer["wall_s_switch"]]
        entry["switched"] = [[b.name, len(b.points), b.stop_reason, b.points[-1].lam,
                              b.points[-1].info["energy"]] for b in coarse["switched"]]
        entry["points"] = [len(coarse["down"].points) + len(coarse["up"].points),
                           len(finer["down"].points) + len(finer["up"].points)]
        entry["max_mu"] = max(abs(q.info["mu"]) for tr in (coarse, finer) for k in ("down", "up")
                              for q in tr[k].points)
        entry["start_energy"] = coarse["up"].points[0].info["energy"]
        entry["stop"] = [coarse["down"].stop_reason, coarse["up"].stop_reason]
        a, b = entry["specials"], entry["specials_doubled"]
        if len(a) == len(b):
            entry["doubling_dOc"] = [abs(x["Oc"] - y["Oc"]) for x, y in zip(a, b)]
        entry["curve"] = [[q.lam, q.info["energy"], bool(q.info["stable"])]
                          for q in reversed(coarse["down"].points)] + \
                         [[q.lam, q.info["energy"], bool(q.info["stable"])] for q in coarse["up"].points[1:]]
        result["states"][name] = entry
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nc", type=int, default=2)
    ap.add_argument("--gamma", type=float, default=90.0)
    ap.add_argument("--C", type=float, default=0.002)
    ap.add_argument("--start", type=float, default=0.5)
    ap.add_argument("--lo", type=float, default=0.05)
    ap.add_argument("--hi", type=float, default=3.0)
    ap.add_argument("--json", default="")
    args = ap.parse_args(argv)
    res = overcurvature_study(args.nc, args.gamma, args.C, args.start, args.lo, args.hi, stderr_progress)
    text = json.dumps(res, indent=1)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text)
    for name, e in res["states"].items():
        print(f"{name}: wall {e['wall_s'][0]:.1f} s / {e['wall_s'][1]:.1f} s, max |mu| {e['max_mu']:.1e}")
        for i, s in enumerate(e["specials"]):
            d = e.get("doubling_dOc", [math.nan] * len(e["specials"]))[i]
            sides = f"{'S' if s['stable_before'] else 'u'}→{'S' if s['stable_after'] else 'u'}"
            print(f"  {s['direction']:28s} {s['type']:6s} Oc = {s['Oc']:.6f}  eps = {s['energy']:.6f}  "
                  f"{sides}  dOc(2h) = {d:.1e}  located={s['located']}")
        for sw in e["switched"]:
            print(f"  switched {sw[0]}: {sw[1]} points, {sw[2]}, ends at Oc = {sw[3]:.4f}, eps = {sw[4]:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
