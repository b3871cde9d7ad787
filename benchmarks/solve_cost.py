"""The Newton solve alone: LAPACK's band Cholesky (``BandedSolver``) against the compiled block Cholesky
(``BlockCholeskySolver``) on the same matrices, alternating call by call.

    python benchmarks/solve_cost.py [--sizes N ...] [--calls C]

Matrices: the Newton matrix K + M/h² (h = 10⁻³) of the step-cost benchmark's closed creased annulus
(n_c = 2, O_c = 0.7, γ = 90°), settled for 0.2 time units as there (benchmarks/step_cost.py), and of an
open strip at rest, clamped at one end (stretch, bend, twist; the clamped DoFs as identity rows, as
the stepper eliminates them), at N vertices. Each solve is one ``solve_pd`` call as the stepper makes it
(values → factor → both sweeps → solution). The two solvers alternate, C calls each per size; the
figures are medians and minima (on a loaded machine a call of a few ms is often preempted, so the
slower solver's median inflates more; the minima are the least disturbed calls), and the solutions
are compared (their difference relative to the band solution's largest entry, and each one's backward
error ‖A x − b‖∞ / (‖A‖∞ ‖x‖∞)). Writes benchmarks/results/solve_cost.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or ROOT / "benchmarks" / "results")


def newton_matrix(scene, settle: float, h: float = 1e-3):
    """(system, CSR values of K + M/h², a random right-hand side) after running the scene to t = settle,
    with the fixed DoFs as identity rows (their right-hand side 0)."""
    from dersim.simulation import Simulation

    sim = Simulation(scene)
    if settle > 0.0:
        sim.run(until=settle)
    system, model = sim.system, sim.model
    ev = system.evaluate(sim.q, True)
    data = ev.hessian_data.copy()
    data[system.diagonal_index] += model.mass_diagonal / (h * h)
    fixed = np.zeros(model.n_dof, dtype=bool)
    fixed[model.fixed_dofs] = True
    rows = np.repeat(np.arange(model.n_dof), np.diff(system.indptr))
    data[fixed[rows] | fixed[system.indices]] = 0.0
    data[system.diagonal_index[fixed]] = 1.0
    rhs = np.random.default_rng(0).standard_normal(model.n_dof)
    rhs[fixed] = 0.0
    return system, data, rhs


def scenes(n: int) -> dict:
    """name → (scene, settle): the step-cost annulus settled as there (the crease formed), the strip
    at rest."""
    from scenarios.annulus import creased_annulus
    from scenarios.build import scene_from_dict

    annulus = creased_annulus(2, 0.7, 90.0, vertices=n,
                              effects={"enabled": ["stretch", "bend", "twist", "damping"], "damping_mass": 5.0},
                              time={"dt": 1e-2, "duration": 0.2, "integrator": "implicit_euler"},
                              output={"logs": []})
    strip = scene_from_dict({"rod": {"closed": False, "length": 1.0, "vertices": n},
                             "section": {"a": 50.0, "b": 1.0, "stretch_stiffness": 1e4},
                             "boundary": {"clamp": [{"end": "start"}]},
                             "effects": {"enabled": ["stretch", "bend", "twist"]},
                             "output": {"logs": []}})
    return {"closed annulus": (annulus, 0.2), "open strip": (strip, 0.0)}


def measure(system, data, rhs, calls: int) -> dict:
    from dersim.block_cholesky import BlockCholeskySolver

    block = system._solver
    if not isinstance(block, BlockCholeskySolver):
        raise RuntimeError(f"the system chose {type(block).__name__}, not the block Cholesky")
    band = block.fallback
    times = {"band": [], "block": []}
    solvers = {"band": band, "block": block}
    order = list(solvers)
    for c in range(calls):
        for name in order[c % 2:] + order[:c % 2]:
            t0 = time.perf_counter()
            solvers[name].solve_pd(data, rhs)
            times[name].append(time.perf_counter() - t0)
    A = sp.csr_matrix((data, system.indices, system.indptr), shape=(rhs.size, rhs.size))
    norm = float(abs(A).sum(axis=1).max())
    x = {name: s.solve_pd(data, rhs) for name, s in solvers.items()}
    backward = {name: float(np.max(np.abs(A @ v - rhs)) / (norm * np.max(np.abs(v)))) for name, v in x.items()}
    ms = {k: 1e3 * statistics.median(v) for k, v in times.items()}
    low = {k: 1e3 * min(v) for k, v in times.items()}
    return {"dofs": int(rhs.size), "band_ms": ms["band"], "block_ms": ms["block"],
            "ratio_band_over_block": ms["band"] / ms["block"], "band_min_ms": low["band"],
            "block_min_ms": low["block"], "ratio_of_minima": low["band"] / low["block"],
            "band_bandwidth": band.bandwidth,
            "backward_error_band": backward["band"], "backward_error_block": backward["block"],
            "solution_difference": float(np.max(np.abs(x["block"] - x["band"])) / np.max(np.abs(x["band"])))}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000, 3000], help="vertex counts")
    parser.add_argument("--calls", type=int, default=300, help="solves per solver and size")
    args = parser.parse_args(argv)
    load = [os.getloadavg()[0]]
    rows = []
    for n in args.sizes:
        for name, (scene, settle) in scenes(n).items():
            row = {"scene": name, "vertices": n, **measure(*newton_matrix(scene, settle), args.calls)}
            load.append(os.getloadavg()[0])
            rows.append(row)
            print(json.dumps({k: round(v, 4) if isinstance(v, float) and ("ms" in k or "ratio" in k) else v
                              for k, v in row.items()}))
    payload = {"benchmark": "solve_cost", "machine": platform.platform(), "cpus": os.cpu_count(),
               "python": platform.python_version(), "numpy": np.__version__, "calls": args.calls,
               "load_average_1min": {"min": min(load), "median": statistics.median(load), "max": max(load)},
               "rows": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "solve_cost.json").write_text(json.dumps(payload, indent=2) + "\n")
    print(f"load average {payload['load_average_1min']}; wrote {RESULTS / 'solve_cost.json'}")
    return payload


if __name__ == "__main__":
    main()
