"""Wall time of the EA/GJ = 10⁶ one-crease snap under each integrator, one run, same machine.

The library's ``annulus_1crease_switch`` (150 vertices, EA/GJ = 10⁶, damping α = 2) ramped at
0.5 rad per time unit to κ20a = 8.8 (``dersim.ramps.run_ramp``, settle 5, hold 6), fixed steps
h = 0.01, from the relaxed static inverted state. Implicit Euler and generalized-α alternate
(``--repeat`` rounds) so machine load hits both alike; report ratios within this run.

Writes benchmarks/results/snap_cost.json. Usage: python benchmarks/snap_cost.py [--repeat N] [--rho R]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")


def snap(integrator: str, rho: float, h: float) -> dict:
    import studies.starts  # noqa: F401  (registers the static initial states)
    from dersim.ramps import run_ramp
    from scenarios.loader import load_scene

    scene = load_scene("annulus_1crease_switch", [f'time.integrator="{integrator}"', f"time.dt={h}",
                                                  "time.adaptive=false", f"time.rho_inf={rho}"])
    start = time.perf_counter()
    r = run_ramp(scene, 0.5, 8.8, 6.0)
    return {"integrator": integrator, "rho_inf": rho, "dt": h, "wall_seconds": time.perf_counter() - start,
            "onset_kappa20a": r.onset_kappa20a, "to": r.to_label, "steps": r.steps, "rejected": r.rejected}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="alternating rounds (default 1)")
    parser.add_argument("--rho", type=float, default=0.8, help="generalized-α ρ∞ (default 0.8)")
    args = parser.parse_args(argv)
    rows = []
    for _ in range(args.repeat):
        for integrator in ("implicit_euler", "generalized_alpha"):
            rows.append(snap(integrator, args.rho, 0.01))
            print(json.dumps(rows[-1]))
    walls = {i: min(r["wall_seconds"] for r in rows if r["integrator"] == i)
             for i in ("implicit_euler", "generalized_alpha")}
    result = {"benchmark": "snap_cost", "machine": platform.platform(), "rows": rows,
              "ratio_generalized_alpha_to_implicit_euler": walls["generalized_alpha"] / walls["implicit_euler"]}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "snap_cost.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
