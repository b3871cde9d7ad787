"""Cost of discovery's settling runs under two settings, and whether they reach the same states.

    python benchmarks/discovery_settling.py [--compare tolerance|rest|mesh] [--creases 3]
                                            [--overcurvature 1.5] [--repeats 1] [--default-starts]

Each start of ``studies.discovery.dynamic_starts`` (the circle perturbed by seed 1 at amplitude 0.05,
tilted ±0.6 rad, pulsed κ20a = ±6 on one gap; with ``--default-starts`` discovery's own starts) is settled (damped implicit Euler, ``studies.discovery.settle``)
under both settings of the comparison, the two alternating start by start so that the machine's load
falls on both alike:

* ``tolerance``: local error tolerance 10⁻³ (the engine's default) against 10⁻² (discovery's);
* ``rest``: the full 20 time units against the at-rest stop (``rest_kinetic`` 0 against 10⁻⁸);
* ``mesh``: 40 against 20 vertices per unit length.

Records per start and setting the wall time, the final time, the step count, the label and ε of the
settled state; the summary is the ratio of the total wall times (before/after) and whether every start
reached the same state (label equal, ε within the deduplication tolerance 2×10⁻³: ε is compared on the
same mesh only, so ``mesh`` compares the labels and the continuum ε the bridge converges to).
Writes benchmarks/results/discovery_settling[_rest|_mesh][_default].json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from studies.bridge import continuum_from_discrete, discrete_state
from studies.discovery import DiscoverySettings, dynamic_starts, settle, statics_for

COMPARISONS = {"tolerance": ("error_tolerance", (1e-3, 1e-2)), "rest": ("rest_kinetic", (0.0, 1e-8)),
               "mesh": ("vertices_per_length", (40, 20))}


def continuum_energy(rs, st) -> float | None:
    """ε of the continuum state the bridge converges to from a settled state (None where it does not)."""
    sim = st.sim
    d1, d2 = sim.material_frames()
    res = continuum_from_discrete(rs, discrete_state(sim.model, sim.q, d1, d2, np.zeros(len(sim.scene.actuation))))
    return float(rs.energy(res.X)) if res.converged else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compare", choices=sorted(COMPARISONS), default="tolerance")
    ap.add_argument("--creases", type=int, default=3)
    ap.add_argument("--overcurvature", type=float, default=1.5)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--default-starts", action="store_true",
                    help="discovery's own starts (two perturbations, tilts, pulses on one gap and on all)")
    args = ap.parse_args()
    key, values = COMPARISONS[args.compare]
    base = DiscoverySettings() if args.default_starts else DiscoverySettings(seeds=(1,), amplitudes=(0.05,),
                                                                                 pulse_gaps="one")
    rs = statics_for(args.creases, 90.0, args.overcurvature) if args.compare == "mesh" else None
    rows = []
    for rep in range(args.repeats):
        names = [n for n, _ in dynamic_starts(args.creases, 90.0, args.overcurvature, base)]
        for i, name in enumerate(names):
            for value in (values if (i + rep) % 2 == 0 else values[::-1]):
                cfg = replace(base, **{key: value})
                make = dict(dynamic_starts(args.creases, 90.0, args.overcurvature, cfg))[name]
                load = os.getloadavg()[0]
                t = time.perf_counter()
                st = settle(make(), name, cfg)
                rows.append({"repeat": rep, "start": name, key: value, "wall_s": time.perf_counter() - t,
                             "t_end": st.sim.t, "steps": st.sim.stats.steps, "label": st.label,
                             "energy": st.energy, "load_1min": load})
                if rs is not None:
                    rows[-1]["continuum_energy"] = continuum_energy(rs, st)
                print(f"{name} {key} {value:g}: {st.label} ε = {st.energy:.6g} at t = {st.sim.t:.3g}, "
                      f"{st.sim.stats.steps} steps, {rows[-1]['wall_s']:.1f} s", flush=True)
    total = {v: sum(r["wall_s"] for r in rows if r[key] == v) for v in values}
    field = "continuum_energy" if args.compare == "mesh" else "energy"

    def same(a: dict, b: dict) -> bool:
        ea, eb = a[field], b[field]
        return a["label"] == b["label"] and ea is not None and eb is not None and \
            abs(ea - eb) <= 2e-3 * max(abs(ea), abs(eb))

    pairs = [(a, b) for a in rows if a[key] == values[0] for b in rows
             if b[key] == values[1] and b["start"] == a["start"] and b["repeat"] == a["repeat"]]
    doc = {"compare": args.compare, "setting": key, "default_starts": args.default_starts, "before": values[0], "after": values[1],
           "creases": args.creases, "overcurvature": args.overcurvature, "machine": platform.node(),
           "cpus": os.cpu_count(), "rows": rows, "total_wall_s": {str(k): v for k, v in total.items()},
           "speedup": total[values[0]] / total[values[1]], "same_states": all(same(a, b) for a, b in pairs),
           "differing_starts": [a["start"] for a, b in pairs if not same(a, b)]}
    suffix = ("" if args.compare == "tolerance" else f"_{args.compare}") + ("_default" if args.default_starts else "")
    out = Path(__file__).resolve().parent / "results" / f"discovery_settling{suffix}.json"
    out.write_text(json.dumps(doc, indent=1))
    print(f"speed-up {doc['speedup']:.2f}×, same states: {doc['same_states']} "
          f"{doc['differing_starts'] or ''} → {out}")


if __name__ == "__main__":
    main()
