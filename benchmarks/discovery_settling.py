"""Cost of discovery's settling runs at two local error tolerances, and whether they reach the same state.

    python benchmarks/discovery_settling.py [--creases 3] [--overcurvature 1.5] [--repeats 1]

Each start of ``studies.discovery.dynamic_starts`` (the circle perturbed, tilted ±0.6 rad, pulsed
κ20a = ±6 on one gap) is settled (damped implicit Euler, 20 time units) at error_tolerance 10⁻³ (the
engine's default) and 10⁻² (discovery's), the two alternating start by start so that the machine's load
falls on both alike. Records per start and tolerance the wall time, the label and ε of the settled state;
the summary is the ratio of the total wall times and whether every start reached the same state (label
equal, ε within the deduplication tolerance 2×10⁻³). Writes benchmarks/results/discovery_settling.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from dataclasses import replace
from pathlib import Path

from studies.discovery import DiscoverySettings, _settle, dynamic_starts

TOLERANCES = (1e-3, 1e-2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--creases", type=int, default=3)
    ap.add_argument("--overcurvature", type=float, default=1.5)
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    base = DiscoverySettings(seeds=(1,), amplitudes=(0.05,), pulse_gaps="one")
    rows = []
    for rep in range(args.repeats):
        names = [n for n, _ in dynamic_starts(args.creases, 90.0, args.overcurvature, base)]
        for i, name in enumerate(names):
            order = TOLERANCES if (i + rep) % 2 == 0 else TOLERANCES[::-1]
            for tol in order:
                cfg = replace(base, error_tolerance=tol)
                make = dict(dynamic_starts(args.creases, 90.0, args.overcurvature, cfg))[name]
                load = os.getloadavg()[0]
                t = time.perf_counter()
                st = _settle(make(), name)
                rows.append({"repeat": rep, "start": name, "error_tolerance": tol, "wall_s": time.perf_counter() - t,
                             "label": st.label, "energy": st.energy, "load_1min": load})
                print(f"{name} tol {tol:g}: {st.label} ε = {st.energy:.6g} {rows[-1]['wall_s']:.1f} s", flush=True)
    total = {tol: sum(r["wall_s"] for r in rows if r["error_tolerance"] == tol) for tol in TOLERANCES}
    same = all(
        a["label"] == b["label"] and abs(a["energy"] - b["energy"]) <= 2e-3 * max(abs(a["energy"]), abs(b["energy"]))
        for a in rows if a["error_tolerance"] == TOLERANCES[0]
        for b in rows if b["error_tolerance"] == TOLERANCES[1] and b["start"] == a["start"] and b["repeat"] == a["repeat"])
    doc = {"creases": args.creases, "overcurvature": args.overcurvature, "machine": platform.node(),
           "cpus": os.cpu_count(), "rows": rows, "total_wall_s": {str(k): v for k, v in total.items()},
           "speedup": total[TOLERANCES[0]] / total[TOLERANCES[1]], "same_states": same}
    out = Path(__file__).resolve().parent / "results" / "discovery_settling.json"
    out.write_text(json.dumps(doc, indent=1))
    print(f"speed-up {doc['speedup']:.2f}×, same states: {same} → {out}")


if __name__ == "__main__":
    main()
