"""What the atlas's repeat probe saves: one branch and its branch switching, with and without the probe.

    python benchmarks/atlas_probe.py [--creases 3] [--seed-oc 3.0] [--label loop3] [--from 2.5] [--to 3.5]
                                     [--depth 2] [--max-steps 400] [--repeats 1]

The state of label ``--label`` that discovery's perturbation seed 1 reaches at ``--seed-oc`` is continued
both ways over [from, to] and switched at every located branch point to ``--depth`` levels
(``NcAtlas.continue_state`` and ``NcAtlas.switch``), once as the atlas does it (``studies.atlas_follow``:
every ``PROBE_POINTS`` points compared with the computed curves, cut where it repeats one) and once with
the probe off (``PROBE_POINTS`` larger than any branch: every half computed to its end, a switched half
dropped afterwards when its middle point lies on a computed branch, as before the probe), the two
alternating so that the machine's load falls on both alike. Records per setting the wall and CPU time
(this process), the points computed, the branches kept with their special points, and each half's
record (points, what it repeats); the summary is the ratio of the CPU times (off / on) and whether both
kept the same branches (the same special points, type and O_c to 10⁻⁶). Progress (the atlas's log) to
stdout. Writes benchmarks/results/atlas_probe_nc<creases>.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from dataclasses import replace
from pathlib import Path

import studies.atlas_follow as follow_module
from studies.atlas_follow import PROBE_POINTS
from studies.atlas import AtlasConfig, NcAtlas
from studies.discovery import DiscoverySettings, discover


def one(n_c: int, found, oc: float, lo: float, hi: float, depth: int, max_steps: int, probe: bool) -> dict:
    follow_module.PROBE_POINTS = PROBE_POINTS if probe else 10 ** 9
    atlas = NcAtlas(n_c, AtlasConfig(creases=(n_c,), lo=lo, hi=hi, seeds=(oc,), samples=(oc,), switch_depth=depth,
                                     max_steps=max_steps), progress=print)
    t, c = time.perf_counter(), time.process_time()
    br = atlas.continue_state(found, oc)
    atlas.branches.append(br)
    atlas.switch(br, depth)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    return {"probe": probe, "wall_s": wall, "cpu_s": cpu,
            "points": sum(h["points"] for h in atlas.follow_log),
            "branches": [{"name": b.name, "points": len(b.points),
                          "specials": [(s["type"], round(s["value"], 6)) for s in b.specials]}
                         for b in atlas.branches],
            "halves": atlas.follow_log}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--creases", type=int, default=3)
    ap.add_argument("--seed-oc", type=float, default=3.0)
    ap.add_argument("--label", default="loop3")
    ap.add_argument("--from", dest="lo", type=float, default=2.5)
    ap.add_argument("--to", dest="hi", type=float, default=3.5)
    ap.add_argument("--depth", type=int, default=2)
    ap.add_argument("--max-steps", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    cfg = replace(DiscoverySettings(), seeds=(1,), tilts=(), pulse_values=(), route=())
    found = next(f for f in discover(args.creases, 90.0, args.seed_oc, cfg) if f.label == args.label)
    runs = []
    for _ in range(args.repeats):
        for probe in (False, True):
            runs.append(one(args.creases, found, args.seed_oc, args.lo, args.hi, args.depth, args.max_steps, probe))
            r = runs[-1]
            print(f"probe {'on ' if probe else 'off'}: {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} s CPU, "
                  f"{r['points']} points, branches {[(b['name'], b['points']) for b in r['branches']]}", flush=True)
    cpu = {p: sum(r["cpu_s"] for r in runs if r["probe"] == p) for p in (False, True)}
    wall = {p: sum(r["wall_s"] for r in runs if r["probe"] == p) for p in (False, True)}
    points = {p: sum(r["points"] for r in runs if r["probe"] == p) for p in (False, True)}
    specials = {p: sorted({tuple(s) for r in runs if r["probe"] == p for b in r["branches"] for s in b["specials"]})
                for p in (False, True)}
    summary = {"cpu_ratio_off_on": cpu[False] / cpu[True], "wall_ratio_off_on": wall[False] / wall[True],
               "points_off": points[False], "points_on": points[True],
               "same_special_points": specials[False] == specials[True],
               "special_points_off": specials[False], "special_points_on": specials[True]}
    print(json.dumps(summary, indent=1))
    out = Path(__file__).parent / "results" / f"atlas_probe_nc{args.creases}.json"
    out.write_text(json.dumps({"args": vars(args), "machine": {"platform": platform.platform(),
                                                              "cpus": os.cpu_count(), "load": os.getloadavg()},
                               "summary": summary, "runs": runs}, indent=1, default=float))


if __name__ == "__main__":
    main()
